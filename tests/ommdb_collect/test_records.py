"""The log's JSON messages are standard JSON, which Foxglove's JSON.parse accepts."""

import json
import math

import numpy as np
import pytest

from ommdb_collect.log.records import BeltRecord, ImuRecord, MotorRecord


def strict_json(data: bytes):
    def refuse(token):
        raise ValueError(f"{token} is not JSON")

    return json.loads(data, parse_constant=refuse)


def test_a_nan_reading_is_written_as_null_and_read_back_as_nan():
    # planted: encode_json with the stdlib's json (allow_nan) writes a bare NaN, and this fails
    payload = strict_json(BeltRecord(float("nan")).encode(0))
    assert payload == {"force_n": None}
    assert math.isnan(np.array([payload["force_n"]], dtype=float)[0])  # as the read model does


@pytest.mark.parametrize(
    "record",
    [
        BeltRecord(5.3184086796622095e-08),
        MotorRecord(2048, 12.5, 2100, 13.0),
        ImuRecord((0.1, -2.5e-3, 9.81), (1.0, 2.0, 3.0), {"system": 3, "gyro": 3}),
    ],
)
def test_every_value_reads_back_exactly(record):
    payload = strict_json(record.encode(0))
    if isinstance(record, ImuRecord):
        x, y, z = record.linear_acceleration
        assert payload["linear_acceleration"] == {"x": x, "y": y, "z": z}
        assert payload["calibration"] == record.calibration
    else:
        assert payload == vars(record)


def test_numpy_values_from_a_driver_are_written_as_plain_numbers():
    # planted: orjson without OPT_SERIALIZE_NUMPY refuses numpy.float64, and this fails
    payload = strict_json(
        MotorRecord(np.int64(2048), np.float64(12.5), 2100, np.float32(13.0)).encode(0)
    )
    assert payload == {
        "position_ticks": 2048,
        "position_mm": 12.5,
        "goal_ticks": 2100,
        "goal_mm": 13.0,
    }
