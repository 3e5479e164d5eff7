"""Pre-annotations against the truth on the harder fake belt, for participants who follow the
cue (rigs/fake-hard-belt.toml) and for participants who depart from it (the same belt with
`follows_cue = 0`: each draws one or two of the styles of docs/fake-rig.md), beside the
guesses that read no person (ommdb_label/baselines.py): the cue as played, cue + lag (the lag
fitted on the other participants), the cue shifted by each session's own best lag (an oracle),
and the body motor's slope where the body breathes.

Goals (docs/labeling-guide.md): on the off-cue frames (where the truth differs from the cue
at the participant's own lag) the segmenter beats cue + lag by at least 10 points; on the
participants who follow, it beats the oracle on every cadence.

Each participant does the 12 sessions of the study (4 conditions x 3 cadences); participants
711 onwards follow the cue, 811 onwards do not. The decoder was tuned on 701-702 and 801-803,
so none of these.

.venv/bin/python bench/bench_segmenter.py [--participants 4] [--off-cue 5] [--duration 90]
"""

from __future__ import annotations

import argparse
import itertools
import math
import statistics
import tempfile
import time
from pathlib import Path

from fake_sessions import record  # beside this script

from ommdb_collect.log.layout import list_sessions
from ommdb_collect.log.session import load_session
from ommdb_collect.log.vocabulary import CADENCES, CONDITIONS
from ommdb_label.segmenter_score import SegmenterScore, score_study, session_codes

ROOT = Path(__file__).resolve().parents[1]
HARD_BELT = ROOT / "rigs" / "fake-hard-belt.toml"
COLUMNS = ("cue", "cue_lag", "best_shifted_cue", "motor_slope", "segmenter")
OFF_COLUMNS = ("cue_lag_off", "motor_slope_off", "segmenter_off")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--participants", type=int, default=4, help="who follow the cue")
    parser.add_argument("--off-cue", type=int, default=5, help="who depart from it")
    parser.add_argument("--duration", type=float, default=90.0, help="each session's seconds")
    args = parser.parse_args()
    following = [str(711 + i) for i in range(args.participants)]
    departing = [str(811 + i) for i in range(args.off_cue)]
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "data"
        off_rig = Path(tmp) / "fake-hard-off-cue.toml"
        off_rig.write_text(
            'name = "fake-hard-off-cue"\n[fake]\nhard_belt = true\nfollows_cue = 0.0\n'
        )
        started = time.monotonic()
        extra = ("--duration", str(args.duration))
        record(data, itertools.product(following, CONDITIONS, CADENCES), str(HARD_BELT), 2, extra)
        record(data, itertools.product(departing, CONDITIONS, CADENCES), str(off_rig), 2, extra)
        recorded = time.monotonic() - started
        started = time.monotonic()
        sessions = [load_session(data, s) for s in list_sessions(data)]
        scores = score_study([session_codes(s) for s in sessions])
        late = [(c.actual_start_ns - c.planned_start_ns) / 1e9 for s in sessions for c in s.cues]
        scored = time.monotonic() - started
    print(
        f"segmenter: {len(scores)} sessions on the harder fake belt, recorded in {recorded:.0f} s,"
    )
    print(f"segmenter: scored in {scored:.1f} s (agreement with the truth, share of samples)")
    print(f"segmenter: cues played late by {statistics.quantiles(late, n=20)[-1]:.2f} s (p95)")
    obedient = [s for s in scores if not s.styles]
    off = [s for s in scores if s.styles]
    print("\nwho follow the cue, per cadence (all samples)")
    _table([(c, [s for s in obedient if s.cadence == c]) for c in CADENCES], COLUMNS)
    print("\nwho depart from it, per style (all samples)")
    styles = sorted({style for s in off for style in s.styles})
    groups = [("all", off)] + [(y, [s for s in off if y in s.styles]) for y in styles]
    _table(groups, COLUMNS)
    print("\nwho depart from it, on the off-cue samples alone")
    _table(groups, OFF_COLUMNS)
    if off:
        margin = _mean(off, "segmenter_off") - _mean(off, "cue_lag_off")
        print(f"\noff-cue margin over cue + lag: {margin:+.3f} (goal +0.100)")
    if obedient:
        margins = [s.segmenter - s.best_shifted_cue for s in obedient]
        print(
            f"who follow: segmenter - oracle {statistics.mean(margins):+.3f} "
            f"(min {min(margins):+.3f}); segmenter - cue + lag "
            f"{_mean(obedient, 'segmenter') - _mean(obedient, 'cue_lag'):+.3f}"
        )


def _table(groups: list[tuple[str, list[SegmenterScore]]], columns: tuple[str, ...]) -> None:
    print(
        f"{'group':14s} {'sessions':>8s} {'off cue':>8s} " + " ".join(f"{c:>16s}" for c in columns)
    )
    for name, scores in groups:
        if not scores:
            continue
        values = " ".join(f"{_mean(scores, c):16.3f}" for c in columns)
        print(f"{name:14s} {len(scores):8d} {_mean(scores, 'off_cue_share'):8.2f} {values}")


def _mean(scores: list[SegmenterScore], field: str) -> float:
    values = [getattr(s, field) for s in scores if not math.isnan(getattr(s, field))]
    return statistics.mean(values) if values else math.nan


if __name__ == "__main__":
    main()
