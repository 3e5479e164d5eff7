"""The adapter between devices and the log: each device reading becomes a log record."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict
from typing import Any

from devices.belt import BeltReading
from devices.camera import Frame
from devices.imu import ImuReading
from devices.motor import MotorReading
from ommdb_collect.clock_sync import Tracking
from ommdb_collect.log.records import (
    BeltRecord,
    CameraFrameRecord,
    CueRecord,
    ImuRecord,
    MotorRecord,
    Record,
    TrackingRecord,
)
from protocols.runner import Cue


def _tracking(t: Tracking) -> TrackingRecord:
    return TrackingRecord(**asdict(t), synchronised=t.synchronised)


# vars(), not asdict(): these are flat, and asdict's deep copy was half of a sample's cost
ADAPTERS: dict[type, Callable[[Any], Record]] = {
    Frame: lambda f: CameraFrameRecord(f.jpeg),
    ImuReading: lambda r: ImuRecord(
        r.linear_acceleration, r.angular_velocity, dict(vars(r.calibration))
    ),
    MotorReading: lambda r: MotorRecord(**vars(r)),
    BeltReading: lambda r: BeltRecord(r.force_n),
    Tracking: _tracking,
}


def to_record(reading: Any) -> Record:
    return ADAPTERS[type(reading)](reading)


def cue_record(cue: Cue) -> CueRecord:
    return CueRecord(**(asdict(cue) | {"phase": cue.phase.value}))
