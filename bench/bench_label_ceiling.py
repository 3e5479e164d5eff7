"""The highest macro F1 any model can score against a fake release's labels: the fake
participant's true phase, scored against the labels the annotators gave it. The annotators
place each boundary with an error of their own (ommdb_label/simulated_annotators.py), which
no camera or sensor can predict, so a reader that knew the truth would still miss those
frames. Beside it: the truth seen 1-3 rows late (a reader that needs a few frames to see a
breath turn) and cue + lag on the same labels (the lag fitted on the other participants).

With `--data`, the sessions and labels of a fake study's data folder (the primary
annotator's, as `label build` picks them); without it, participants 911 onwards are
recorded (about half of them off the cue) and labeled by the first simulated annotator, as
`scripts/label-sessions` does through Label Studio.

.venv/bin/python bench/bench_label_ceiling.py [--data STUDY/sessions] [--participants 2]
"""

from __future__ import annotations

import argparse
import itertools
import tempfile
from pathlib import Path

import numpy as np
from fake_sessions import record  # beside this script

from ommdb_collect.log.layout import list_sessions
from ommdb_collect.log.session import Session, load_session
from ommdb_collect.log.vocabulary import CADENCES, CONDITIONS
from ommdb_label.agreement import to_three
from ommdb_label.baselines import RELEASE_LAGS, cue_lag, macro_f1, shifted
from ommdb_label.label_store import session_labels
from ommdb_label.phases import Region
from ommdb_label.release.build import primary_first
from ommdb_label.release.inputs import read_release_toml
from ommdb_label.release.session_table import grid, phase_codes
from ommdb_label.simulated_annotators import PAIR
from ommdb_label.truth import true_phases3

LATE_ROWS = (1, 2, 3)


def study_labels(data: Path) -> dict[str, list[Region]]:
    """Each session's primary labels, phases and deviance, as the release takes them."""
    preferred = list(read_release_toml(data / "release.toml").primary_annotators)
    labels = session_labels(data)
    primary = {}
    for name, annotators in labels.items():
        if annotators:
            first = primary_first(annotators, preferred)[0]
            primary[name] = [*first.regions, *first.deviance]
    return primary


def session_rows(session: Session, regions: list[Region]) -> dict[str, np.ndarray]:
    """The release's 10 Hz rows of one session: labels (4 and 3 classes), truth, cue."""
    grid_ns = grid(session)
    phase4 = phase_codes(session, grid_ns, regions)
    return {
        "phase4": phase4,
        "label": to_three(phase4),
        "truth": true_phases3(session, grid_ns),
        "cue4": session.cue_timeline().at(grid_ns),
    }


def scores(rows: list[dict]) -> dict[str, float]:
    label = np.concatenate([r["label"] for r in rows])
    truth = np.concatenate([r["truth"] for r in rows])
    people = [r["participant"] for r in rows]
    guess4 = cue_lag([(r["phase4"], r["cue4"]) for r in rows], people, RELEASE_LAGS)
    kept = (label >= 0) & (truth >= 0)

    def f1(guess: np.ndarray) -> float:
        return macro_f1(label[kept], guess[kept])

    out = {"truth": f1(truth), "cue + lag": f1(to_three(np.concatenate(guess4)))}
    for k in LATE_ROWS:
        out[f"truth {k} late"] = f1(np.concatenate([shifted(r["truth"], k) for r in rows]))
    return out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--data", type=Path, help="a fake study's data folder, labeled")
    parser.add_argument("--participants", type=int, default=2)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        data = args.data
        if data is None:
            data = Path(tmp) / "data"
            rig = Path(tmp) / "fake-off-cue.toml"
            rig.write_text('name = "fake-off-cue"\n[fake]\nfollows_cue = 0.5\n')
            people = [str(911 + i) for i in range(args.participants)]
            record(data, itertools.product(people, CONDITIONS, CADENCES[:1]), str(rig), 2)
        sessions = [load_session(data, s) for s in list_sessions(data)]
        labeled = study_labels(data) if args.data else {}
        rows = []
        for s in sessions:
            regions = labeled.get(str(s.id)) if args.data else PAIR[0].label(s)
            if regions is not None and s.truth:
                who = {"participant": s.id.participant, "condition": s.id.condition}
                rows.append({**session_rows(s, regions), **who})
    people = {r["participant"] for r in rows}
    print(f"label ceiling: {len(rows)} sessions of {len(people)} participants")
    conditions = sorted({r["condition"] for r in rows})
    groups = [("all", rows)] + [(c, [r for r in rows if r["condition"] == c]) for c in conditions]
    for name, group in groups:
        figures = scores(group)
        print(f"{name:20s} " + "  ".join(f"{k} {v:.3f}" for k, v in figures.items()))


if __name__ == "__main__":
    main()
