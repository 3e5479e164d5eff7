"""Pre-annotations against the truth on the harder fake belt (rigs/fake-hard-belt.toml), per
cadence, beside the two guesses that need no belt: the cue as played, and the cue shifted by
the lag that fits each session best (an oracle). The segmenter must beat the oracle by at
least 3 points on every cadence (docs/labeling-guide.md).

Each participant does the 12 sessions of the study (4 conditions x 3 cadences); participants
701 onwards, none of whom the segmenter was tuned on.

.venv/bin/python bench/bench_segmenter.py [--participants 4] [--rig rigs/fake-hard-belt.toml]
"""

from __future__ import annotations

import argparse
import itertools
import statistics
import tempfile
import time
from pathlib import Path

from fake_sessions import record  # beside this script

from ommdb_collect.log.layout import list_sessions
from ommdb_collect.log.session import load_session
from ommdb_collect.log.vocabulary import CADENCES, CONDITIONS
from ommdb_label.segmenter_score import score_session

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--participants", type=int, default=4)
    parser.add_argument("--rig", default=str(ROOT / "rigs" / "fake-hard-belt.toml"))
    args = parser.parse_args()
    people = [str(701 + i) for i in range(args.participants)]
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "data"
        started = time.monotonic()
        record(data, itertools.product(people, CONDITIONS, CADENCES), args.rig, at_once=2)
        recorded = time.monotonic() - started
        started = time.monotonic()
        sessions = [load_session(data, s) for s in list_sessions(data)]
        scores = [score_session(s) for s in sessions]
        late = [(c.actual_start_ns - c.planned_start_ns) / 1e9 for s in sessions for c in s.cues]
        scored = time.monotonic() - started
    print(f"segmenter: {len(scores)} sessions on {Path(args.rig).name}, recorded in")
    print(f"segmenter: {recorded:.0f} s, scored in {scored:.1f} s (agreement with the truth)")
    # at 50x a host hiccup of 10 ms plays a cue 0.5 s late: a loaded machine blurs the cue
    print(f"segmenter: cues played late by {statistics.quantiles(late, n=20)[-1]:.2f} s (p95)")
    print("cadence  sessions  cue    cue+best lag (lag)  segmenter  margin (min)")
    for cadence in CADENCES:
        mine = [s for s in scores if s.cadence == cadence]
        margins = [s.segmenter - s.best_shifted_cue for s in mine]
        print(
            f"{cadence:7s}  {len(mine):8d}  {_mean(mine, 'cue'):.3f}  "
            f"{_mean(mine, 'best_shifted_cue'):.3f} ({_mean(mine, 'best_lag_s'):.2f} s)"
            f"       {_mean(mine, 'segmenter'):.3f}      "
            f"{statistics.mean(margins):+.3f} ({min(margins):+.3f})"
        )


def _mean(scores: list, field: str) -> float:
    return statistics.mean(getattr(s, field) for s in scores)


if __name__ == "__main__":
    main()
