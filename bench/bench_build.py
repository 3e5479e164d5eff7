"""The release build at study scale: 16, 32 and 64 sessions with --jobs 1 and 2, a line fitted
to each, extrapolated to the paper's 280 sessions. Each build is `label build --no-cache` in a
fresh process, as a user runs it, so its imports and its verify are counted.

Sessions are hard links of four recorded 90 s fake sessions (one per condition, 4444), under
new participant ids, each labeled with its fake participant's truth; three in four
participants consent to video. `--rig` picks the fake scene: `fake` (light, memoised frames)
or `rigs/fake-real-weight.toml` (frames as heavy as the Pi camera's, issue 26). `--profile`
prints where one 16-session build spends its time, in this process.

First, alignment's camera signal on one session beside the previous way of computing it
(Pillow's draft decode and a shift search per frame, with round 28's triangle through the
peak), which must give the same values; it reads the middle half only, where today's
signal reads the room too, so the ratio is its least.

.venv/bin/python bench/bench_build.py [--profile] [--sizes 16,32,64] [--jobs 1,2] [--rig R]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import pstats
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from fake_sessions import record  # beside this script
from PIL import Image

from ommdb_collect.log.alignment import FRAMES_EVERY
from ommdb_collect.log.layout import SessionId
from ommdb_collect.log.session import load_session
from ommdb_collect.log.signals import MAX_SHIFT, SCALE, picture_motion
from ommdb_label.cleaning import Cleaned
from ommdb_label.label_store import write_labels
from ommdb_label.phases import DEVIANCE
from ommdb_label.release.build import build_release
from ommdb_label.truth import true_regions

CONDITIONS = ("breathing-lap", "breathing-table", "not-breathing-lap", "not-breathing-table")
KEY = b"k" * 40
TOML = """title = "bench"\nversion_note = "b"\nauthors = ["A"]\nlicense = "CC-BY-4.0"
ethics_approval = "none"\ncitation = "c"\ncontact = "c@example.org"\n"""


def record_base(folder: Path, rig: str = "fake") -> None:
    """The four sessions every prepared study is linked from. Those already in `folder` are
    kept: in simulated time a session is the same every run, so benches may share a folder
    (`--base`, as bench/quick does)."""
    sessions = [("300", c, "4444") for c in CONDITIONS]
    record(folder, [s for s in sessions if not base_log(folder, s[1]).exists()], rig=rig)


def base_log(folder: Path, condition: str) -> Path:
    return folder / "raw" / "300" / f"300_{condition}_4444.mcap"


def base_folder(shared: Path | None, temporary: Path, rig: str) -> Path:
    """Where the rig's base sessions are: in the `--base` folder when one is given."""
    return (shared or temporary) / Path(rig).stem


BASE_HELP = "a folder to keep the recorded base sessions in, shared with the other benches"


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
        # a link, not a copy: 280 real-weight logs would be 31 GB on disk
        os.link(base_log(base, condition), folder / f"{session}.mcap")
        write_labels(data, session, "a@lab", 1, truth[condition])
        if participant not in people:
            people.append(participant)
    rows = [f"{p}\t{20 + k % 8}\tf\t{'no' if k % 4 == 3 else 'yes'}" for k, p in enumerate(people)]
    (data / "participants.tsv").write_text(
        "participant\tage\tgender\tvideo_consent\n" + "\n".join(rows) + "\n"
    )
    (data / "release.toml").write_text(TOML)


def pillow_motion(frames: list[bytes | None], every: int) -> np.ndarray:
    """The signal as the previous round computed it: the baseline."""

    def profile(jpeg: bytes) -> np.ndarray:
        image = Image.open(io.BytesIO(jpeg))
        image.draft("L", (image.width // SCALE, image.height // SCALE))
        pixels = np.asarray(image.convert("L"), dtype=float)
        width = pixels.shape[1]
        gradient = np.diff(pixels[:, width // 4 : 3 * width // 4].mean(axis=1))
        return gradient - gradient.mean()

    def shift(reference: np.ndarray, other: np.ndarray) -> float:
        n = len(reference)
        scores = [
            np.dot(reference[max(0, -k) : n - max(0, k)], other[max(0, k) : n - max(0, -k)])
            for k in range(-MAX_SHIFT, MAX_SHIFT + 1)
        ]
        best = int(np.argmax(scores))
        offset = 0.0
        if 0 < best < len(scores) - 1:  # a triangle through the peak and its neighbours
            a, b, c = scores[best - 1 : best + 2]
            offset = (c - a) / (2 * (b - min(a, c))) if b > min(a, c) else 0.0
        return best - MAX_SHIFT + offset

    reference = profile(frames[0])
    used = [i for i in range(0, len(frames), every) if frames[i] is not None]
    return -np.array([shift(reference, profile(frames[i])) for i in used]) * SCALE


def signal_side_by_side(base: Path) -> None:
    session = load_session(base, SessionId.parse("300_breathing-lap_4444"), frames=True)
    start = time.process_time()
    _, person, room = picture_motion(session.frames, FRAMES_EVERY)
    motion = person - room  # the middle half's own motion, which the baseline computes
    now = time.process_time() - start
    start = time.process_time()
    previous = pillow_motion(session.frames, FRAMES_EVERY)
    before = time.process_time() - start
    assert np.allclose(motion, previous, rtol=0, atol=1e-9), "the signal changed"
    print(
        f"signal: {len(motion)} frames, simplejpeg and array shifts (the middle and the room) "
        f"{now * 1e3:.0f} ms; "
        f"Pillow draft and a shift per frame (baseline) {before * 1e3:.0f} ms; "
        f"{before / now:.2f}x, values identical"
    )


def cpu_seconds() -> float:
    """This process's CPU and its ended workers'."""
    own, workers = (resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))
    return own.ru_utime + own.ru_stime + workers.ru_utime + workers.ru_stime


def label(command: str, *args: str) -> str:
    """`label COMMAND ARGS` in a fresh process, as a user runs it; its last line."""
    env = {**os.environ, "OMMDB_PSEUDONYM_KEY": KEY.decode()}
    run = [sys.executable, "-m", "ommdb_label", command, *args]
    done = subprocess.run(run, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"label {command} failed: {(done.stderr or done.stdout).strip()[-500:]}")
    return done.stdout.strip().splitlines()[-1]


def label_build(data: Path, out: Path, jobs: int, *options: str) -> str:
    """`label build` of version 1.0.0; its last line (the count of sessions, verified)."""
    args = ["--data", str(data), "--out", str(out), "--version", "1.0.0", "--jobs", str(jobs)]
    return label("build", *args, *options)


def timed_build(data: Path, out: Path, jobs: int, *options: str) -> tuple[float, float]:
    """(wall seconds, CPU seconds of the process and its workers) of one `label build`."""
    start, cpu = time.perf_counter(), cpu_seconds()
    label_build(data, out, jobs, "--no-cache", *options)
    return time.perf_counter() - start, cpu_seconds() - cpu


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--profile", action="store_true")
    parser.add_argument("--sizes", default="16,32,64")
    parser.add_argument("--jobs", default="1,2", help="the --jobs of each build")
    parser.add_argument("--rig", default="fake", help="the rig whose scene is recorded")
    parser.add_argument("--base", type=Path, help=BASE_HELP)
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    jobs_list = [int(j) for j in args.jobs.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        base = base_folder(args.base, root, args.rig)
        record_base(base, args.rig)
        signal_side_by_side(base)
        if args.profile:
            prepare(base, root / "p", 16)
            profiler = cProfile.Profile()
            profiler.runcall(build_release, root / "p", root / "pout", "1.0.0", KEY, 1)
            pstats.Stats(profiler).sort_stats("cumulative").print_stats(30)
            return
        figures: dict[int, list[tuple[int, float]]] = {j: [] for j in jobs_list}
        print(f"rig: {args.rig}")
        for n in sizes:
            data = root / f"d{n}"
            prepare(base, data, n)
            for jobs in jobs_list:
                seconds, cpu = timed_build(data, root / f"out{n}-{jobs}", jobs)
                figures[jobs].append((n, seconds))
                print(f"build: {n:3d} sessions, --jobs {jobs}: {seconds:6.1f} s ({cpu:.1f} s CPU)")
                shutil.rmtree(root / f"out{n}-{jobs}")
        for jobs, points in figures.items():
            if len(points) < 2:  # one size was measured, not fitted
                continue
            n, s = np.array(points).T
            slope, fixed = np.polyfit(n, s, 1)
            print(
                f"build: --jobs {jobs}: {slope:.3f} s per session + {fixed:.1f} s fixed; "
                f"280 sessions: {slope * 280 + fixed:.0f} s"
            )
        for (n, one), (_, two) in zip(figures.get(1, []), figures.get(2, []), strict=False):
            print(f"build: {n} sessions: --jobs 2 is {one / two:.2f}x faster than --jobs 1")
    print(f"machine: {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
