"""The channels of a session log and how each sample becomes a message."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from google.protobuf.timestamp_pb2 import Timestamp
from mcap_protobuf.schema import build_file_descriptor_set

from devices.belt import BeltReading
from devices.camera import Frame
from devices.imu import ImuReading
from devices.motor import MotorReading
from ommdb_collect.clock_sync import Tracking

CAMERA = "/camera/image"
IMU = "/imu"
MOTOR = "/motor/body"
BELT = "/belt/force"
CUE = "/protocol/cue"
TRACKING = "/clock/tracking"
EVENT = "/session/event"


@dataclass(frozen=True)
class ChannelSpec:
    topic: str
    schema_name: str
    schema_encoding: str
    schema_data: bytes
    message_encoding: str


def _xyz(title: str, unit: str) -> dict[str, Any]:
    number = {"type": "number"}
    return {
        "title": f"{title} ({unit})",
        "type": "object",
        "properties": {"x": number, "y": number, "z": number},
        "required": ["x", "y", "z"],
    }


def _object(title: str, properties: dict[str, Any], required: list[str] | None = None):
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "type": "object",
        "properties": properties,
        "required": required if required is not None else list(properties),
    }


INT, NUM, STR, BOOL = ({"type": t} for t in ("integer", "number", "string", "boolean"))

JSON_SCHEMAS: dict[str, tuple[str, dict[str, Any]]] = {
    IMU: (
        "ommdb.Imu",
        _object(
            "BNO055 reading",
            {
                "linear_acceleration": _xyz("linear acceleration", "m/s^2"),
                "angular_velocity": _xyz("angular velocity", "rad/s"),
                "calibration": _object(
                    "calibration status 0-3",
                    {"system": INT, "gyro": INT, "accel": INT, "mag": INT},
                ),
            },
        ),
    ),
    MOTOR: (
        "ommdb.BodyMotor",
        _object(
            "body motor position",
            {"position_ticks": INT, "position_mm": NUM, "goal_ticks": INT, "goal_mm": NUM},
        ),
    ),
    BELT: ("ommdb.BeltForce", _object("respiration belt force", {"force_n": NUM})),
    CUE: (
        "ommdb.Cue",
        _object(
            "protocol cue",
            {
                "index": INT,
                "cycle": INT,
                "phase": {"enum": ["inhale", "top-hold", "exhale", "bottom-hold"]},
                "planned_start_ns": INT,
                "actual_start_ns": INT,
                "planned_duration_s": NUM,
            },
        ),
    ),
    TRACKING: (
        "ommdb.ClockTracking",
        _object(
            "chrony tracking",
            {
                "source": STR,
                "reference": STR,
                "leap_status": STR,
                "synchronised": BOOL,
                "offset_s": NUM,
                "rms_offset_s": NUM,
                "root_delay_s": NUM,
                "root_dispersion_s": NUM,
                "frequency_ppm": NUM,
            },
        ),
    ),
    EVENT: (
        "ommdb.SessionEvent",
        _object(
            "session event",
            {"kind": STR, "message": STR, "fields": {"type": "object"}},
            ["kind", "message"],
        ),
    ),
}


def channel_specs() -> list[ChannelSpec]:
    specs = [
        ChannelSpec(
            CAMERA,
            CompressedImage.DESCRIPTOR.full_name,
            "protobuf",
            build_file_descriptor_set(CompressedImage).SerializeToString(),
            "protobuf",
        )
    ]
    for topic, (name, schema) in JSON_SCHEMAS.items():
        specs.append(ChannelSpec(topic, name, "jsonschema", json.dumps(schema).encode(), "json"))
    return specs


def encode_json(payload: dict[str, Any]) -> bytes:
    return json.dumps(payload, separators=(",", ":")).encode()


def _vector(v: tuple[float, float, float]) -> dict[str, float]:
    return {"x": v[0], "y": v[1], "z": v[2]}


def _frame(frame: Frame, taken_ns: int) -> bytes:
    stamp = Timestamp(seconds=taken_ns // 1_000_000_000, nanos=taken_ns % 1_000_000_000)
    return CompressedImage(
        timestamp=stamp, frame_id="camera", data=frame.jpeg, format="jpeg"
    ).SerializeToString()


def _imu(r: ImuReading, _taken_ns: int) -> bytes:
    return encode_json(
        {
            "linear_acceleration": _vector(r.linear_acceleration),
            "angular_velocity": _vector(r.angular_velocity),
            "calibration": asdict(r.calibration),
        }
    )


def _fields(reading: Any, _taken_ns: int) -> bytes:
    """Readings whose dataclass fields are the message's fields, one to one."""
    return encode_json(asdict(reading))


def _tracking(t: Tracking, _taken_ns: int) -> bytes:
    return encode_json(asdict(t) | {"synchronised": t.synchronised})


SAMPLE_ENCODERS: dict[type, tuple[str, Callable[[Any, int], bytes]]] = {
    Frame: (CAMERA, _frame),
    ImuReading: (IMU, _imu),
    MotorReading: (MOTOR, _fields),
    BeltReading: (BELT, _fields),
    Tracking: (TRACKING, _tracking),
}


def encode_sample(value: Any, taken_ns: int) -> tuple[str, bytes]:
    """(topic, message bytes) for a device reading."""
    topic, encode = SAMPLE_ENCODERS[type(value)]
    return topic, encode(value, taken_ns)
