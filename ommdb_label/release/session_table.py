"""One session of the release: every stream as-of on the 10 Hz grid, with the labels.

Columns: `t` (s from the first grid point; no wall-clock time leaves the lab), belt force,
IMU (6 values), motor position, the cued phase, `phase4` and `phase3` (codes, with deviance and
unlabeled kept apart), and the age in seconds of each stream's sample."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyarrow as pa

from ommdb_collect.log.merge import MergedSession
from ommdb_label.agreement import discretise, to_three
from ommdb_label.phases import DEVIANT, PHASES4, UNLABELED, Region
from ommdb_label.release.resample import Stream, asof, common_grid

STREAMS = ("belt", "imu", "motor", "camera")
TOPICS = {"/belt/force": "belt", "/imu": "imu", "/motor/body": "motor", "/camera/image": "camera"}
PHASE4_NAMES = {
    **{i: p for i, p in enumerate(PHASES4)},
    DEVIANT: "deviance",
    UNLABELED: "unlabeled",
}


@dataclass
class SessionStreams:
    streams: dict[str, Stream]
    cues: Stream  # phase code at each cue's actual start
    origin_ns: int  # the robot's recording start: t = 0 of the labels
    frames: list[bytes]  # camera JPEGs, in the order of the camera stream


def _values(name: str, data) -> list[float]:
    if name == "belt":
        return [data["force_n"]]
    if name == "imu":
        a, w = data["linear_acceleration"], data["angular_velocity"]
        return [a["x"], a["y"], a["z"], w["x"], w["y"], w["z"]]
    if name == "motor":
        return [data["position_mm"]]
    return [0.0]  # camera: only the frame times matter here


def read_streams(merged: MergedSession) -> SessionStreams:
    rows: dict[str, list[tuple[int, list[float]]]] = {n: [] for n in STREAMS}
    cues: list[tuple[int, float]] = []
    frames: list[tuple[int, bytes]] = []
    for hm in merged.messages([*TOPICS, "/protocol/cue"]):
        m = hm.message
        if m.topic == "/protocol/cue":
            cues.append((m.data["actual_start_ns"], float(PHASES4.index(m.data["phase"]))))
        else:
            name = TOPICS[m.topic]
            rows[name].append((m.publish_time_ns, _values(name, m.data)))
            if name == "camera":
                frames.append((m.publish_time_ns, bytes(m.data.data)))
    streams = {}
    for name, samples in rows.items():
        samples.sort(key=lambda s: s[0])
        streams[name] = Stream(
            name,
            np.array([t for t, _ in samples], dtype=np.int64),
            np.array([v for _, v in samples], dtype=float),
        )
    cues.sort()
    cue_stream = Stream(
        "cue",
        np.array([t for t, _ in cues], dtype=np.int64),
        np.array([c for _, c in cues], dtype=float),
    )
    frames.sort(key=lambda f: f[0])
    return SessionStreams(
        streams, cue_stream, merged.metadata[0].started_ns, [f for _, f in frames]
    )


def video_frames(s: SessionStreams) -> list[bytes]:
    """The camera frame shown at each grid time (as-of), metadata stripped."""
    from ommdb_label.release.video import strip_metadata

    grid = common_grid(list(s.streams.values()))
    index = np.searchsorted(s.streams["camera"].times_ns, grid, side="right") - 1
    return [strip_metadata(s.frames[i]) for i in index]


def build_table(s: SessionStreams, labels: list[Region], deviance: list[Region]) -> pa.Table:
    grid = common_grid(list(s.streams.values()))
    columns: dict[str, np.ndarray] = {"t": np.round((grid - grid[0]) / 1e9, 3)}
    belt, age = asof(s.streams["belt"], grid)
    columns["belt_force_n"] = belt[:, 0]
    imu, imu_age = asof(s.streams["imu"], grid)
    for i, name in enumerate(("acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z")):
        columns[name] = imu[:, i]
    motor, motor_age = asof(s.streams["motor"], grid)
    columns["motor_mm"] = motor[:, 0]
    columns["cue_phase"] = _cue_codes(s.cues, grid)
    label_t = (grid - s.origin_ns) / 1e9
    phase4 = discretise(label_t, [*labels, *deviance])
    columns["phase4"] = phase4
    columns["phase3"] = to_three(phase4)
    _, camera_age = asof(s.streams["camera"], grid)
    for name, a in (("belt", age), ("imu", imu_age), ("motor", motor_age), ("camera", camera_age)):
        columns[f"age_{name}_s"] = np.round(a / 1e9, 4)
    types = {
        k: pa.int8() if k in ("cue_phase", "phase4", "phase3") else pa.float64() for k in columns
    }
    return pa.table({k: pa.array(v, type=types[k]) for k, v in columns.items()})


def _cue_codes(cues: Stream, grid: np.ndarray) -> np.ndarray:
    """The phase cued at each grid time; UNLABELED before the first cue."""
    index = np.searchsorted(cues.times_ns, grid, side="right") - 1
    codes = np.full(len(grid), UNLABELED, dtype=int)
    inside = index >= 0
    codes[inside] = cues.values[index[inside]].astype(int)
    return codes
