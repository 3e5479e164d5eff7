"""The companion body against the cue-driven one, on fake participants who depart from the
cue (issue 24). Each participant does `companion-lap` and `breathing-lap` at 4444 in
simulated time, both with the live estimate of an exported model. Measured: the share of the
breathing (10 Hz, where the simulated truth has a phase) in which the body's phase (rising,
falling, still) is the one the person really breathed (`ommdb_label.truth`). The baseline is
the cue-driven robot, the same participants; the estimate's own agreement with the truth is
printed too, in both conditions.

.venv/bin/python bench/bench_companion.py [--participants 4] [--rig rigs/fake-own-pace.toml]
    [--model tests/fixtures/live-model.pt] [--duration 90]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from fake_sessions import record  # beside this script

from ommdb_collect.log.session import read_session
from ommdb_label.truth import body_follows_person, true_phases3

REPO = Path(__file__).resolve().parents[1]
GOAL_POINTS = 10.0  # issue 24: the companion at least 10 points above the cue-driven robot


def onnx_model(model: Path, folder: Path) -> Path:
    if model.suffix == ".onnx":
        return model
    out = folder / "model.onnx"
    done = subprocess.run(
        [sys.executable, "-m", "ommdb_model", "export", str(model), "--out", str(out)],
        capture_output=True,
        text=True,
    )
    if done.returncode:
        raise SystemExit(done.stderr.strip())
    return out


def estimate_agreement(session) -> float:
    estimate = session.stream("estimate")
    true = true_phases3(session, estimate.times_ns)
    kept = true >= 0
    return float((estimate.column("class")[kept] == true[kept]).mean())


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--participants", type=int, default=4)
    parser.add_argument("--rig", default=str(REPO / "rigs" / "fake-own-pace.toml"))
    parser.add_argument("--model", type=Path, default=REPO / "tests" / "fixtures" / "live-model.pt")
    parser.add_argument("--duration", type=float, default=90.0)
    args = parser.parse_args()
    people = [str(501 + i) for i in range(args.participants)]
    conditions = ("companion-lap", "breathing-lap")
    with tempfile.TemporaryDirectory() as tmp:
        model = onnx_model(args.model, Path(tmp))
        data = Path(tmp) / "data"
        extra = ("--estimator", str(model), "--duration", str(args.duration))
        record(data, [(p, c, "4444") for p in people for c in conditions], args.rig, 2, extra)
        body: dict[str, list[float]] = {c: [] for c in conditions}
        estimate: dict[str, list[float]] = {c: [] for c in conditions}
        for p in people:
            for c in conditions:
                session = read_session([data / "raw" / p / f"{p}_{c}_4444.mcap"])
                body[c].append(body_follows_person(session))
                estimate[c].append(estimate_agreement(session))
    rig = Path(args.rig).name
    print(
        f"companion: {len(people)} participants on {rig}, {args.duration:g} s at 4444, model "
        f"{args.model.name}"
    )
    for c in conditions:
        print(
            f"companion: {c:13s} body shows the true phase {np.mean(body[c]):6.1%} "
            f"(per participant {', '.join(f'{b:.2f}' for b in body[c])}); the estimate "
            f"{np.mean(estimate[c]):6.1%}"
        )
    points = (np.mean(body["companion-lap"]) - np.mean(body["breathing-lap"])) * 100
    print(
        f"companion: {points:+.1f} points over the cue-driven robot (baseline); goal "
        f"+{GOAL_POINTS:g}: {'met' if points >= GOAL_POINTS else 'NOT met'}"
    )


if __name__ == "__main__":
    main()
