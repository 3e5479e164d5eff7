"""The typed records a session log holds, one class per channel, and their encoding.

The recorder maps each device reading onto one of these (`ommdb_collect.samples`); the log
knows nothing of devices."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from typing import Any, ClassVar

from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from google.protobuf.timestamp_pb2 import Timestamp

from ommdb_collect.log import topics
from ommdb_collect.log.vocabulary import NS_PER_S

Vector = tuple[float, float, float]


def encode_json(payload: dict[str, Any]) -> bytes:
    return json.dumps(payload, separators=(",", ":")).encode()


def time_json(ns: int) -> dict[str, int]:
    """A time inside a JSON payload in Foxglove's form: no integer beyond 2^53."""
    return {"sec": ns // NS_PER_S, "nsec": ns % NS_PER_S}


def _xyz(v: Vector) -> dict[str, float]:
    return {"x": v[0], "y": v[1], "z": v[2]}


@dataclass(frozen=True)
class CameraFrameRecord:
    topic: ClassVar[str] = topics.CAMERA
    jpeg: bytes

    def encode(self, taken_ns: int) -> bytes:
        stamp = Timestamp(seconds=taken_ns // NS_PER_S, nanos=taken_ns % NS_PER_S)
        return CompressedImage(
            timestamp=stamp, frame_id="camera", data=self.jpeg, format="jpeg"
        ).SerializeToString()


@dataclass(frozen=True)
class ImuRecord:
    topic: ClassVar[str] = topics.IMU
    linear_acceleration: Vector  # m/s^2, gravity removed
    angular_velocity: Vector  # rad/s
    calibration: dict[str, int]  # system, gyro, accel, mag: 0-3

    def encode(self, _taken_ns: int) -> bytes:
        return encode_json(
            {
                "linear_acceleration": _xyz(self.linear_acceleration),
                "angular_velocity": _xyz(self.angular_velocity),
                "calibration": self.calibration,
            }
        )


@dataclass(frozen=True)
class _Flat:
    """A record whose fields are the message's fields, one to one."""

    def encode(self, _taken_ns: int) -> bytes:
        return encode_json(asdict(self))


@dataclass(frozen=True)
class MotorRecord(_Flat):
    topic: ClassVar[str] = topics.MOTOR
    position_ticks: int
    position_mm: float
    goal_ticks: int
    goal_mm: float


@dataclass(frozen=True)
class BeltRecord(_Flat):
    topic: ClassVar[str] = topics.BELT
    force_n: float


@dataclass(frozen=True)
class TrackingRecord(_Flat):
    topic: ClassVar[str] = topics.TRACKING
    source: str
    reference: str
    leap_status: str
    synchronised: bool
    offset_s: float
    rms_offset_s: float
    root_delay_s: float
    root_dispersion_s: float
    frequency_ppm: float


@dataclass(frozen=True)
class CueRecord(_Flat):
    topic: ClassVar[str] = topics.CUE
    index: int
    cycle: int
    phase: str  # one of vocabulary.PHASES
    planned_start_ns: int
    actual_start_ns: int
    planned_duration_s: float

    @classmethod
    def from_payload(cls, data: dict[str, Any]) -> CueRecord:
        return cls(**{k: data[k] for k in cls.__dataclass_fields__ if k != "topic"})


@dataclass(frozen=True)
class EventRecord(_Flat):
    topic: ClassVar[str] = topics.EVENT
    kind: str
    message: str
    fields: dict[str, Any] = field(default_factory=dict)


Record = (
    CameraFrameRecord
    | ImuRecord
    | MotorRecord
    | BeltRecord
    | TrackingRecord
    | CueRecord
    | EventRecord
)
