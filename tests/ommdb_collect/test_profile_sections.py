"""A rig profile's sections as typed records: defaults, each wrong value named by its key, and
unknown keys refused, through the one checker every section shares."""

from __future__ import annotations

import pytest

from ommdb_collect.errors import ProfileError
from ommdb_collect.fake_faults import ProcessFaults
from ommdb_collect.profile_sections import (
    CameraSection,
    FakeSection,
    MotorSection,
    read_section,
)
from ommdb_collect.rig_profile import fake_settings


def test_an_empty_section_takes_the_documented_defaults():
    assert read_section(CameraSection, {}) == CameraSection(640, 360, 30.0, 0)
    motor = read_section(MotorSection, {"baud": 1_000_000, "reversed": True})
    assert (motor.baud, motor.reversed, motor.port) == (1_000_000, True, "/dev/ttyUSB0")


@pytest.mark.parametrize(
    ("record", "table", "message"),
    [
        (MotorSection, {"baud": "fast"}, "baud = 'fast': want a whole number from 9600 to 4e+06"),
        (MotorSection, {"mm_per_tick": 0}, "mm_per_tick = 0: want a number from 0.0001 to 1"),
        (CameraSection, {"fps": True}, "fps = True: want a number from 1 to 120"),
        (CameraSection, {"width": 640.5}, "width = 640.5: want a whole number from 64 to 3280"),
        (CameraSection, {"widht": 640}, "has unknown setting 'widht'"),
        (MotorSection, {"reversed": "yes"}, "reversed = 'yes': want true or false"),
        (FakeSection, {"signal": "SIGKILL"}, "signal = 'SIGKILL': want one of SIGINT, SIGTERM"),
        (FakeSection, {"kill_at_s": -1}, "kill_at_s = -1: want a number from 0 to 3600"),
        (FakeSection, {"camera_stall_s": [5, 2]}, "camera_stall_s = [5, 2]: want [from, to]"),
        (FakeSection, {"scene": "heavy"}, "scene = 'heavy': want one of light, real-weight"),
        (FakeSection, {"frame_kb": 1}, "frame_kb = 1: want a number from 5 to 200"),
        (FakeSection, {"drivers": "mock"}, "drivers = 'mock': want one of fake, real"),
        (
            FakeSection,
            {"failures": [{"kind": "motor-melt", "at_s": 3}]},
            "failures[0] = {'kind': 'motor-melt', 'at_s': 3}: want a table with kind one of",
        ),
        (
            FakeSection,
            {"failures": [{"kind": "motor-unplug", "at_s": 3, "count": 2}]},
            "failures[0]: motor-unplug takes no 'count'",
        ),
        (
            FakeSection,
            {"failures": [{"kind": "belt-lose", "at_s": "soon"}]},
            "failures[0]: at_s = 'soon': want a number of seconds or packets",
        ),
        (FakeSection, {"belt_drift_ppm": 9000}, "belt_drift_ppm = 9000: want a number from"),
    ],
)
def test_a_wrong_value_names_its_key_and_what_it_wants(record, table, message):
    with pytest.raises(ValueError) as caught:
        read_section(record, table)
    assert str(caught.value).startswith(message)


def test_a_fake_profile_becomes_the_fake_rigs_settings(tmp_path):
    profile = tmp_path / "faults.toml"
    profile.write_text('[fake]\nsignal_at_s = 12\nsignal = "SIGHUP"\nshift_ms = { imu = 40 }\n')
    settings = fake_settings(profile)
    assert settings.faults == ProcessFaults(signal_at_s=12, signal_name="SIGHUP")
    assert settings.shift_ms == {"imu": 40.0} and settings.camera_stall_s is None
    profile.write_text('[fake]\nscene = "real-weight"\nframe_kb = 55.5\n')
    assert (fake_settings(profile).scene, fake_settings(profile).frame_bytes) == (
        "real-weight",
        55_500,
    )
    profile.write_text("[fake]\nbelt_worn = 0\n")
    with pytest.raises(ProfileError) as caught:
        fake_settings(profile)
    assert str(caught.value) == f"{profile}: [fake] belt_worn = 0: want true or false"
