"""The channels of a session log: topic, schema and message encoding of each."""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from mcap_protobuf.schema import build_file_descriptor_set

from ommdb_collect.log.topics import BELT, CAMERA, CUE, ESTIMATE, EVENT, IMU, MOTOR, TRACKING
from ommdb_collect.log.vocabulary import PHASES, PHASES3


@dataclass(frozen=True)
class ChannelSpec:
    topic: str
    schema_name: str
    schema_encoding: str
    schema_data: bytes
    message_encoding: str
    on_demand: bool = False  # registered with its first message: most logs have none


ON_DEMAND = {ESTIMATE}  # only with `collect run --estimator`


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
TIME = {  # Foxglove's time: no JSON integer beyond 2^53
    "title": "time",
    "type": "object",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0},
    },
    "required": ["sec", "nsec"],
}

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
                "phase": {"type": "string", "enum": list(PHASES)},
                "planned_start": TIME,
                "actual_start": TIME,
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
    ESTIMATE: (
        "ommdb.PhaseEstimate",
        _object(
            "live breathing phase estimate of one camera frame",
            {
                "timestamp": TIME,
                "phase": {"type": "string", "enum": list(PHASES3)},
                "probabilities": _object(
                    "class probabilities", {name: {"type": "number"} for name in PHASES3}
                ),
                "compute_ms": {"title": "decode, flow and network (ms)", "type": "number"},
                "latency_ms": {"title": "frame stamp to estimate (ms)", "type": "number"},
            },
        ),
    ),
    # Foxglove's Log schema (its Log panel shows these), with the event's fields as key-value
    # pairs whose values are JSON text, so every property has a type.
    EVENT: (
        "foxglove.Log",
        _object(
            "session event, as a foxglove.Log",
            {
                "timestamp": TIME,
                "level": {"type": "integer", "minimum": 0, "maximum": 5},
                "message": STR,
                "name": STR,
                "file": STR,
                "line": {"type": "integer", "minimum": 0},
                "fields": {
                    "type": "array",
                    "items": {
                        "title": "foxglove.KeyValuePair",
                        "type": "object",
                        "properties": {"key": STR, "value": STR},
                        "required": ["key", "value"],
                    },
                },
            },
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
        data = json.dumps(schema).encode()
        specs.append(ChannelSpec(topic, name, "jsonschema", data, "json", topic in ON_DEMAND))
    return specs
