"""A session's model inputs, scaled as the paper scales them (4.2): flow and IMU z-scored,
the motor min-max scaled, each with statistics of the training sessions alone."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ommdb_model.release_data import SessionRows

IGNORED = -1  # the loss and the scores skip rows not labeled inhale, hold or exhale
CUE_TO_THREE = np.array([0, 1, 2, 1])  # inhale, top hold, exhale, bottom hold -> 3 classes


@dataclass(frozen=True)
class Inputs:
    session: str
    flow: np.ndarray  # (n, 2, H, W)
    imu: np.ndarray  # (n, 6)
    motor: np.ndarray  # (n,)
    labels: np.ndarray  # (n,) 0 inhale, 1 hold, 2 exhale, IGNORED
    cue: np.ndarray | None = None  # (n,) the cued phase in the labels' classes, IGNORED: none
    condition: str = ""


def raw_inputs(rows: SessionRows, flow: np.ndarray) -> Inputs:
    labels = np.where(rows.phase3 >= 0, rows.phase3, IGNORED)
    cue = np.where(rows.cue_phase >= 0, CUE_TO_THREE[np.clip(rows.cue_phase, 0, 3)], IGNORED)
    return Inputs(rows.session, flow, rows.imu, rows.motor_mm, labels, cue, rows.condition)


@dataclass(frozen=True)
class Scaling:
    flow_mean: float
    flow_std: float
    imu_mean: np.ndarray
    imu_std: np.ndarray
    motor_min: float
    motor_max: float

    @classmethod
    def fit(cls, sessions: list[Inputs]) -> Scaling:
        flow = np.concatenate([s.flow.ravel() for s in sessions])
        imu = np.concatenate([s.imu for s in sessions])
        motor = np.concatenate([s.motor for s in sessions])
        return cls(
            flow_mean=float(flow.mean()),
            flow_std=float(flow.std()) or 1.0,
            imu_mean=imu.mean(axis=0),
            imu_std=np.where(imu.std(axis=0) > 0, imu.std(axis=0), 1.0),
            motor_min=float(motor.min()),
            motor_max=float(motor.max()),
        )

    def apply(self, s: Inputs) -> Inputs:
        span = self.motor_max - self.motor_min or 1.0
        return Inputs(
            s.session,
            ((s.flow - self.flow_mean) / self.flow_std).astype(np.float32),
            ((s.imu - self.imu_mean) / self.imu_std).astype(np.float32),
            ((s.motor - self.motor_min) / span).astype(np.float32),
            s.labels,
        )

    def to_dict(self) -> dict:
        return {k: np.asarray(v).tolist() for k, v in self.__dict__.items()}

    @classmethod
    def from_dict(cls, d: dict) -> Scaling:
        return cls(
            float(d["flow_mean"]),
            float(d["flow_std"]),
            np.asarray(d["imu_mean"], np.float32),
            np.asarray(d["imu_std"], np.float32),
            float(d["motor_min"]),
            float(d["motor_max"]),
        )
