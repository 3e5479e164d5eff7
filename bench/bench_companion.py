"""The companion body against the cue-driven one, on fake participants who depart from the
cue (issue 24). Each participant does `companion-lap` and `breathing-lap` at 4444 in
simulated time, both with the live estimate of an exported model. Measured: the share of the
breathing (10 Hz, where the simulated truth has a phase) in which the body's phase (rising,
falling, still) is the one the person really breathed (`ommdb_label.truth`). The baseline is
the cue-driven robot, the same participants; the estimate's own agreement with the truth is
printed too, in both conditions. So is what the same controller does fed the simulated
truth instead of the estimate (offline, with a body that moves at constant speed): how much
of the loss is the controller's own.

.venv/bin/python bench/bench_companion.py [--participants 4] [--rig rigs/fake-own-pace.toml]
    [--model tests/fixtures/live-model.pt] [--duration 90] [--first 501]

The figures in the docs are of participants 501 onwards; choose a setting on others
(`--first 521`), so that the figure is not the one it was chosen on.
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
from ommdb_collect.log.vocabulary import PHASES3
from ommdb_label.truth import GRID_NS, body_follows_person, true_phases3, velocity_phases3
from protocols.companion import CompanionBody, CompanionSettings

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


class KinematicBody:
    """A body that goes to its goal at the speed the move asks for; enough to time phases."""

    def __init__(self) -> None:
        self.at_mm, self._goal, self._speed = 0.0, 0.0, 0.0

    def move_to_mm(self, position_mm: float, duration_s: float) -> None:
        self._goal, self._speed = position_mm, abs(position_mm - self.at_mm) / duration_s

    def advance(self, seconds: float) -> None:
        step = min(self._speed * seconds, abs(self._goal - self.at_mm))
        self.at_mm += step if self._goal > self.at_mm else -step


class Quiet:
    def cue(self, _cue) -> None: ...

    def event(self, *_args, **_fields) -> None: ...


def oracle(session, settle: int) -> float:
    """The controller fed the truth, one-hot, 10 Hz: the share of frames its body shows it."""
    truth = session.truth
    grid = np.arange(truth[0]["start_ns"], truth[-1]["end_ns"], GRID_NS)
    true = true_phases3(session, grid)
    body = KinematicBody()
    settings = CompanionSettings(4.0, settle=settle)
    companion = CompanionBody(body, settings, lambda: body.at_mm, Quiet())
    companion.start()
    velocity = []
    for code in true:
        phase = PHASES3[code] if code >= 0 else "hold"
        before = body.at_mm
        companion.follow({name: 0.9 if name == phase else 0.05 for name in PHASES3})
        body.advance(GRID_NS / 1e9)
        velocity.append((body.at_mm - before) / (GRID_NS / 1e9))
    kept = true >= 0
    return float((velocity_phases3(np.array(velocity))[kept] == true[kept]).mean())


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--participants", type=int, default=4)
    parser.add_argument("--rig", default=str(REPO / "rigs" / "fake-own-pace.toml"))
    parser.add_argument("--model", type=Path, default=REPO / "tests" / "fixtures" / "live-model.pt")
    parser.add_argument("--duration", type=float, default=90.0)
    parser.add_argument("--first", type=int, default=501, help="the first participant's id")
    args = parser.parse_args()
    people = [str(args.first + i) for i in range(args.participants)]
    conditions = ("companion-lap", "breathing-lap")
    with tempfile.TemporaryDirectory() as tmp:
        model = onnx_model(args.model, Path(tmp))
        data = Path(tmp) / "data"
        extra = ("--estimator", str(model), "--duration", str(args.duration))
        record(data, [(p, c, "4444") for p in people for c in conditions], args.rig, 2, extra)
        body: dict[str, list[float]] = {c: [] for c in conditions}
        estimate: dict[str, list[float]] = {c: [] for c in conditions}
        truth_fed: dict[int, list[float]] = {2: [], 1: []}
        for p in people:
            for c in conditions:
                session = read_session([data / "raw" / p / f"{p}_{c}_4444.mcap"])
                body[c].append(body_follows_person(session))
                estimate[c].append(estimate_agreement(session))
                if c == "companion-lap":
                    for settle, shares in truth_fed.items():
                        shares.append(oracle(session, settle))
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
    print(
        f"companion: the controller fed the truth instead (offline) {np.mean(truth_fed[2]):6.1%}"
        f" with a course held 2 estimates, {np.mean(truth_fed[1]):6.1%} with 1"
    )
    points = (np.mean(body["companion-lap"]) - np.mean(body["breathing-lap"])) * 100
    print(
        f"companion: {points:+.1f} points over the cue-driven robot (baseline); goal "
        f"+{GOAL_POINTS:g}: {'met' if points >= GOAL_POINTS else 'NOT met'}"
    )


if __name__ == "__main__":
    main()
