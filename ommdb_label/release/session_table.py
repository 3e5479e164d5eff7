"""One session of the release: every stream as-of on the 10 Hz grid, with the labels.

Columns: `t` (s from the first grid point; no wall-clock time leaves the lab), belt force,
IMU (6 values), motor position, the cued phase, `phase4` and `phase3` (codes, with deviance and
unlabeled kept apart), and the age in seconds of each stream's sample."""

from __future__ import annotations

import numpy as np
import pyarrow as pa

from ommdb_collect.log.session import Session
from ommdb_label.agreement import discretise, to_three
from ommdb_label.phases import Region
from ommdb_label.release.resample import asof, common_grid

STREAMS = ("belt", "imu", "motor", "camera")
IMU_COLUMNS = ("acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z")


def grid(session: Session) -> np.ndarray:
    """The session's 10 Hz grid, realtime ns; a missing stream is a LogError."""
    return common_grid([session.stream(name) for name in STREAMS])


def video_frames(session: Session, grid_ns: np.ndarray) -> list[bytes]:
    """The camera frame shown at each grid time (as-of), metadata stripped; the session must
    have been loaded with its frames."""
    from ommdb_label.release.video import strip_metadata

    index, _ = asof(session.stream("camera"), grid_ns)
    frames = session.frames or []
    return [strip_metadata(frames[int(i)]) for i in index[:, 0]]


def phase_codes(session: Session, grid_ns: np.ndarray, regions: list[Region]) -> np.ndarray:
    """Label codes at the grid times; labels are in seconds from the session's origin."""
    return discretise(session.seconds(grid_ns), regions)


def build_table(
    session: Session, grid_ns: np.ndarray, labels: list[Region], deviance: list[Region]
) -> pa.Table:
    columns: dict[str, np.ndarray] = {"t": np.round((grid_ns - grid_ns[0]) / 1e9, 3)}
    belt, belt_age = asof(session.stream("belt"), grid_ns)
    columns["belt_force_n"] = belt[:, 0]
    imu, imu_age = asof(session.stream("imu"), grid_ns)
    for i, name in enumerate(IMU_COLUMNS):
        columns[name] = imu[:, i]
    motor, motor_age = asof(session.stream("motor"), grid_ns)
    columns["motor_mm"] = motor[:, 0]
    columns["cue_phase"] = session.cue_timeline().at(grid_ns)
    phase4 = phase_codes(session, grid_ns, [*labels, *deviance])
    columns["phase4"] = phase4
    columns["phase3"] = to_three(phase4)
    _, camera_age = asof(session.stream("camera"), grid_ns)
    ages = (("belt", belt_age), ("imu", imu_age), ("motor", motor_age), ("camera", camera_age))
    for name, age in ages:
        columns[f"age_{name}_s"] = np.round(age / 1e9, 4)
    types = {
        k: pa.int8() if k in ("cue_phase", "phase4", "phase3") else pa.float64() for k in columns
    }
    return pa.table({k: pa.array(v, type=types[k]) for k, v in columns.items()})
