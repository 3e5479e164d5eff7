"""A session's model inputs, scaled as the paper scales them (4.2): flow and IMU z-scored,
the motor min-max scaled (and its velocity, beyond the paper, in the same span), each with
statistics of the training sessions alone (the scaling itself is
`ommdb_estimate.features.Scaling`, which the live estimate applies too)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ommdb_estimate.features import Scaling, session_motor
from ommdb_model.release_data import SessionRows

IGNORED = -1  # the loss and the scores skip rows not labeled inhale, hold or exhale
CUE_TO_THREE = np.array([0, 1, 2, 1])  # inhale, top hold, exhale, bottom hold -> 3 classes


@dataclass(frozen=True)
class Inputs:
    session: str
    flow: np.ndarray  # (n, 2, H, W)
    imu: np.ndarray  # (n, 6)
    motor: np.ndarray  # (n, 2): position (mm) and velocity (mm/s), as `session_motor` gives
    labels: np.ndarray  # (n,) 0 inhale, 1 hold, 2 exhale, IGNORED
    cue: np.ndarray | None = None  # (n,) the cued phase in the labels' classes, IGNORED: none
    condition: str = ""


def raw_inputs(rows: SessionRows, flow: np.ndarray) -> Inputs:
    labels = np.where(rows.phase3 >= 0, rows.phase3, IGNORED)
    cue = np.where(rows.cue_phase >= 0, CUE_TO_THREE[np.clip(rows.cue_phase, 0, 3)], IGNORED)
    motor = session_motor(rows.motor_mm)
    return Inputs(rows.session, flow, rows.imu, motor, labels, cue, rows.condition)


def fit_scaling(sessions: list[Inputs]) -> Scaling:
    """The scaling of a fold's training sessions, to apply to every session of the fold."""
    return Scaling.fit(
        [s.flow for s in sessions], [s.imu for s in sessions], [s.motor for s in sessions]
    )


def scaled(scaling: Scaling, s: Inputs) -> Inputs:
    return Inputs(s.session, *scaling.scale(s.flow, s.imu, s.motor), s.labels)
