"""The post-session verdict on clean fake sessions: none may be told to retake. Per condition,
the share judged usable, the camera-belt r beside its threshold (smallest and median), the
belt's breathing swing and the share of the session on the cue, for participants who follow
the cue (the default fake rig) and participants who depart from it (rigs/fake-off-cue.toml),
at 20 s and 90 s (docs/study-day.md).

.venv/bin/python bench/bench_verdict.py [--participants 5] [--lengths 20,90]
"""

from __future__ import annotations

import argparse
import itertools
import statistics
import tempfile
import time
from pathlib import Path

from fake_sessions import record  # beside this script

from ommdb_collect.log.layout import list_sessions, session_files
from ommdb_collect.log.reader import SessionLog
from ommdb_collect.log.vocabulary import CONDITIONS
from ommdb_collect.verdict import BREATHING_SWING_N, CAMERA_R

ROOT = Path(__file__).resolve().parents[1]
KINDS = {"follows": ("fake", 501), "off-cue": (str(ROOT / "rigs" / "fake-off-cue.toml"), 551)}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--participants", type=int, default=5, help="of each kind")
    parser.add_argument("--lengths", default="20,90", help="the sessions' seconds")
    args = parser.parse_args()
    lengths = [int(s) for s in args.lengths.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        started = time.monotonic()
        verdicts = []
        for (kind, (rig, first)), seconds in itertools.product(KINDS.items(), lengths):
            data = Path(tmp) / f"{kind}-{seconds}"
            people = [str(first + i) for i in range(args.participants)]
            record(
                data,
                ((p, c, "4444") for p in people for c in CONDITIONS),
                rig,
                at_once=1,  # at 50x, a second session on a 2-core host is what a retake shows
                extra=("--duration", str(seconds)),
            )
            verdicts += [(kind, seconds, *_verdict(data, s)) for s in list_sessions(data)]
        took = time.monotonic() - started
    print(f"verdict: {len(verdicts)} clean sessions recorded and judged in {took:.0f} s")
    print(
        f"verdict: camera-belt r threshold {CAMERA_R}, belt swing threshold {BREATHING_SWING_N} N"
    )
    print(
        f"{'condition':20s} {'kind':8s} {'s':>3s} {'usable':>7s} {'r min':>6s} {'r median':>8s} "
        f"{'swing min':>9s} {'on cue':>10s}  not judged"
    )
    for condition, (kind, _), seconds in itertools.product(CONDITIONS, KINDS.items(), lengths):
        rows = [v for v in verdicts if v[:3] == (kind, seconds, condition)]
        if not rows:
            continue
        judged = [v[3] for v in rows]
        r = [j["measures"]["camera_belt_r"] for j in judged if "camera_belt_r" in j["measures"]]
        share = [j["measures"].get("on_cue_share", float("nan")) for j in judged]
        swing = [j["measures"].get("belt_breathing_n", float("nan")) for j in judged]
        print(
            f"{condition:20s} {kind:8s} {seconds:3d} "
            f"{sum(j['usable'] for j in judged):3d}/{len(judged):<3d} "
            f"{min(r) if r else float('nan'):6.2f} "
            f"{statistics.median(r) if r else float('nan'):8.2f} {min(swing):9.2f} "
            f"{min(share):4.2f}-{max(share):4.2f}  "
            f"{sum(bool(j['not_judged']) for j in judged)}"
        )
    retakes = [(v[2], v[3]["reasons"]) for v in verdicts if not v[3]["usable"]]
    print(f"false retakes: {len(retakes)}", *retakes, sep="\n  " if retakes else "")


def _verdict(data: Path, session) -> tuple[str, dict]:
    with SessionLog(session_files(data, session)[0]) as log:
        return session.condition, log.metadata.verdict


if __name__ == "__main__":
    main()
