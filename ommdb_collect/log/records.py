"""The typed records a session log holds, one class per channel, and their encoding.

The recorder maps each device reading onto one of these (`ommdb_collect.samples`); the log
knows nothing of devices."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any, ClassVar

import orjson
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from google.protobuf.timestamp_pb2 import Timestamp

from ommdb_collect.log import topics
from ommdb_collect.log.vocabulary import NS_PER_S, PHASES3

Vector = tuple[float, float, float]


def encode_json(payload: dict[str, Any]) -> bytes:
    """orjson: 60% of the stdlib's cost on the recorder's writer, where every sample is encoded
    (docs/benchmarks.md). A NaN reading becomes null, which Foxglove parses and the read
    model reads back as NaN; the stdlib's bare NaN is not JSON. orjson refuses numpy's
    scalars unless told, and a driver may well hand over a numpy float."""
    return orjson.dumps(payload, option=orjson.OPT_SERIALIZE_NUMPY)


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

    @staticmethod
    def decode_jpeg(data: bytes) -> bytes:
        return bytes(CompressedImage.FromString(data).data)


@dataclass(frozen=True)
class ImuRecord:
    topic: ClassVar[str] = topics.IMU
    linear_acceleration: Vector  # m/s^2, gravity removed
    angular_velocity: Vector  # rad/s
    calibration: dict[str, int]  # system, gyro, accel, mag: 0-3
    columns: ClassVar[tuple[str, ...]] = ("acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z")

    def encode(self, _taken_ns: int) -> bytes:
        return encode_json(
            {
                "linear_acceleration": _xyz(self.linear_acceleration),
                "angular_velocity": _xyz(self.angular_velocity),
                "calibration": self.calibration,
            }
        )

    @staticmethod
    def decode_columns(payload: dict[str, Any]) -> list[float]:
        a, w = payload["linear_acceleration"], payload["angular_velocity"]
        return [a["x"], a["y"], a["z"], w["x"], w["y"], w["z"]]


@dataclass(frozen=True)
class _Flat:
    """A record whose fields are the message's fields, one to one (plain values, so vars()
    serves where asdict() would deep-copy them)."""

    columns: ClassVar[tuple[str, ...]] = ()  # the fields a session's stream keeps

    def encode(self, _taken_ns: int) -> bytes:
        return encode_json(vars(self))

    @classmethod
    def decode_columns(cls, payload: dict[str, Any]) -> list[float]:
        return [payload[name] for name in cls.columns]


@dataclass(frozen=True)
class MotorRecord(_Flat):
    topic: ClassVar[str] = topics.MOTOR
    columns: ClassVar[tuple[str, ...]] = ("position_mm", "goal_mm")
    position_ticks: int
    position_mm: float
    goal_ticks: int
    goal_mm: float


@dataclass(frozen=True)
class BeltRecord(_Flat):
    topic: ClassVar[str] = topics.BELT
    columns: ClassVar[tuple[str, ...]] = ("force_n",)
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
class EstimateRecord:
    """The live phase estimate of one camera frame (`collect run --estimator`): its message's
    publish time is the frame's stamp; `compute_ms` is the estimator's own work on it
    (decode, flow, network) and `latency_ms` the frame's stamp to the estimate's arrival."""

    topic: ClassVar[str] = topics.ESTIMATE
    phase: str  # one of vocabulary.PHASES3
    probabilities: dict[str, float]  # by the names of PHASES3
    compute_ms: float
    latency_ms: float
    columns: ClassVar[tuple[str, ...]] = ("class", *PHASES3, "compute_ms", "latency_ms")

    def encode(self, taken_ns: int) -> bytes:
        return encode_json(
            {
                "timestamp": time_json(taken_ns),
                "phase": self.phase,
                "probabilities": self.probabilities,
                "compute_ms": self.compute_ms,
                "latency_ms": self.latency_ms,
            }
        )

    @staticmethod
    def decode_columns(payload: dict[str, Any]) -> list[float]:
        """The phase as its index in PHASES3, then the probabilities and the two times."""
        p = payload["probabilities"]
        return [
            PHASES3.index(payload["phase"]),
            *(p[name] for name in PHASES3),
            payload["compute_ms"],
            payload["latency_ms"],
        ]


def time_ns(t: dict[str, int]) -> int:
    return t["sec"] * NS_PER_S + t["nsec"]


@dataclass(frozen=True)
class CueRecord:
    topic: ClassVar[str] = topics.CUE
    index: int
    cycle: int
    phase: str  # one of vocabulary.PHASES
    planned_start_ns: int
    actual_start_ns: int
    planned_duration_s: float

    def encode(self, _taken_ns: int) -> bytes:
        return encode_json(
            {
                "index": self.index,
                "cycle": self.cycle,
                "phase": self.phase,
                "planned_start": time_json(self.planned_start_ns),
                "actual_start": time_json(self.actual_start_ns),
                "planned_duration_s": self.planned_duration_s,
            }
        )

    @classmethod
    def from_payload(cls, data: dict[str, Any]) -> CueRecord:
        """Both forms: times as {sec, nsec}, or as the `*_ns` integers of log format 1."""
        if "actual_start_ns" in data:
            planned, actual = data["planned_start_ns"], data["actual_start_ns"]
        else:
            planned, actual = time_ns(data["planned_start"]), time_ns(data["actual_start"])
        return cls(
            data["index"], data["cycle"], data["phase"], planned, actual, data["planned_duration_s"]
        )


# foxglove.Log levels
INFO, WARNING, ERROR = 2, 3, 4
WARNING_KINDS = {
    "warning",
    "stall",
    "dropout",
    "drop",
    "missing",
    "late",
    "implausible",
    "retry",
    "corrupt",
    "fault",
}
ERROR_KINDS = {"error"}


@dataclass(frozen=True)
class EventRecord:
    """A session event, written as a foxglove.Log: `name` is the kind, and the fields are
    key-value pairs with JSON values."""

    topic: ClassVar[str] = topics.EVENT
    kind: str
    message: str
    fields: dict[str, Any] = field(default_factory=dict)

    @property
    def level(self) -> int:
        if self.kind in ERROR_KINDS:
            return ERROR
        return WARNING if self.kind in WARNING_KINDS else INFO

    def encode(self, taken_ns: int) -> bytes:
        return encode_json(
            {
                "timestamp": time_json(taken_ns),
                "level": self.level,
                "message": self.message,
                "name": self.kind,
                "file": "",
                "line": 0,
                "fields": [
                    {"key": k, "value": json.dumps(v, separators=(",", ":"))}
                    for k, v in self.fields.items()
                ],
            }
        )

    @classmethod
    def from_payload(cls, data: dict[str, Any]) -> EventRecord:
        """Both forms: a foxglove.Log, or log format 1's {kind, message, fields: {}}."""
        if "kind" in data:
            return cls(data["kind"], data["message"], dict(data.get("fields") or {}))
        fields = {kv["key"]: json.loads(kv["value"]) for kv in data.get("fields") or []}
        return cls(data["name"], data["message"], fields)


Record = (
    CameraFrameRecord
    | ImuRecord
    | MotorRecord
    | BeltRecord
    | TrackingRecord
    | CueRecord
    | EventRecord
    | EstimateRecord
)
