"""The release build at study scale: 16, 32 and 64 sessions with --jobs 1 and 2, a line fitted
to each, extrapolated to the paper's 280 sessions; verify included, as `label build` runs it.

Sessions are copies of four recorded 90 s fake sessions (one per condition, 4444), under new
participant ids, each labeled with its fake participant's truth; three in four participants
consent to video. `--profile` prints where one 16-session build spends its time.

.venv/bin/python bench/bench_build.py [--profile] [--sizes 16,32,64]
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
from fake_sessions import record  # beside this script

from ommdb_collect.log.layout import SessionId
from ommdb_collect.log.session import load_session
from ommdb_label.cleaning import Cleaned
from ommdb_label.label_store import write_labels
from ommdb_label.phases import DEVIANCE
from ommdb_label.release.build import build_release
from ommdb_label.truth import true_regions

CONDITIONS = ("breathing-lap", "breathing-table", "not-breathing-lap", "not-breathing-table")
KEY = b"k" * 40
TOML = """title = "bench"\nversion_note = "b"\nauthors = ["A"]\nlicense = "CC-BY-4.0"
ethics_approval = "none"\ncitation = "c"\ncontact = "c@example.org"\n"""


def record_base(folder: Path) -> None:
    record(folder, [("300", c, "4444") for c in CONDITIONS])


def prepare(base: Path, data: Path, sessions: int) -> None:
    truth = {}
    for c in CONDITIONS:
        regions = true_regions(load_session(base, SessionId.parse(f"300_{c}_4444")))
        truth[c] = Cleaned([r for r in regions if r.label != DEVIANCE])
    people = []
    for i in range(sessions):
        participant, condition = str(400 + i // 4), CONDITIONS[i % 4]
        folder = data / "raw" / participant
        folder.mkdir(parents=True, exist_ok=True)
        session = f"{participant}_{condition}_4444"
        shutil.copy(base / "raw" / "300" / f"300_{condition}_4444.mcap", folder / f"{session}.mcap")
        write_labels(data, session, "a@lab", 1, truth[condition])
        if participant not in people:
            people.append(participant)
    rows = [f"{p}\t{20 + k % 8}\tf\t{'no' if k % 4 == 3 else 'yes'}" for k, p in enumerate(people)]
    (data / "participants.tsv").write_text(
        "participant\tage\tgender\tvideo_consent\n" + "\n".join(rows) + "\n"
    )
    (data / "release.toml").write_text(TOML)


def timed_build(data: Path, out: Path, jobs: int) -> float:
    start = time.perf_counter()
    report = build_release(data, out, "1.0.0", KEY, jobs=jobs)
    elapsed = time.perf_counter() - start
    assert not report.problems, report.problems[:3]
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--profile", action="store_true")
    parser.add_argument("--sizes", default="16,32,64")
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        record_base(root / "base")
        if args.profile:
            prepare(root / "base", root / "p", 16)
            profiler = cProfile.Profile()
            profiler.runcall(build_release, root / "p", root / "pout", "1.0.0", KEY, 1)
            pstats.Stats(profiler).sort_stats("cumulative").print_stats(30)
            return
        figures: dict[int, list[tuple[int, float]]] = {1: [], 2: []}
        for n in sizes:
            data = root / f"d{n}"
            prepare(root / "base", data, n)
            for jobs in (1, 2):
                seconds = timed_build(data, root / f"out{n}-{jobs}", jobs)
                figures[jobs].append((n, seconds))
                print(f"build: {n:3d} sessions, --jobs {jobs}: {seconds:6.1f} s")
        for jobs, points in figures.items():
            n, s = np.array(points).T
            slope, fixed = np.polyfit(n, s, 1)
            print(
                f"build: --jobs {jobs}: {slope:.3f} s per session + {fixed:.1f} s fixed; "
                f"280 sessions: {slope * 280 + fixed:.0f} s"
            )
        for (n, one), (_, two) in zip(figures[1], figures[2], strict=True):
            print(f"build: {n} sessions: --jobs 2 is {one / two:.2f}x faster than --jobs 1")
    print(f"machine: {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
