"""Rig profiles: a TOML file naming the devices of one recording host and their settings.

```toml
name = "ommie-pi"
serves_time = false # true on the host that serves time to the others (no offset bound there)
[camera]            # picamera2
width = 640
height = 360
fps = 30
[imu]               # adafruit BNO055
transport = "i2c"   # or "uart"
address = 0x28
uart_port = "/dev/serial0"
[motor]             # Dynamixel X-series, protocol 2.0, firmware v42 or later
port = "/dev/ttyUSB0"
baud = 57600
id = 1
reversed = false    # Drive Mode bit 0, for a servo mounted the other way round
rest_ticks = 2048
mm_per_tick = 0.0125
max_travel_mm = 20.0
[belt]              # Vernier Go Direct
transport = "usb"   # BLE is refused: see docs/decisions.md
name = "GDX-RB"     # optional: the first device whose name starts with this
[speaker]           # ALSA aplay
device = "default"
```

Every section is optional: a laptop that records only the belt has just `[belt]`. A profile
that cannot be read fails in one line naming the file and the key.
"""

from __future__ import annotations

import tomllib
from collections.abc import Callable
from dataclasses import fields
from pathlib import Path
from typing import Any

from devices.base import DeviceError, SensorDevice
from devices.belt import GoDirectBelt
from devices.camera import PiCamera
from devices.clock import Clock
from devices.imu import Bno055Imu
from devices.motor import DynamixelBodyMotor, MotorCalibration
from devices.simulation.departures import STYLES
from devices.speaker import AplaySpeaker
from ommdb_collect.clock_sync import ChronyTracking
from ommdb_collect.errors import ProfileError
from ommdb_collect.fake_faults import ProcessFaults
from ommdb_collect.fake_rig import FakeSettings
from ommdb_collect.rig import Rig
from ommdb_collect.stop_signals import STOPPING_SIGNAL_NAMES
from protocols.runner import BODY_TRAVEL_MM


class Settings:
    """A section's settings, taken one by one with their type and range checked, so a bad
    value names its key (`baud = "fast"`, `mm_per_tick = 0`) before any device is opened."""

    def __init__(self, options: dict[str, Any]) -> None:
        self.remaining = dict(options)

    def number(self, key: str, default: float, low: float, high: float, whole: bool = False):
        value = self.remaining.pop(key, default)
        kind = int if whole else (int, float)
        if isinstance(value, bool) or not isinstance(value, kind) or not low <= value <= high:
            what = "a whole number" if whole else "a number"
            raise ValueError(f"{key} = {value!r}: want {what} from {low:g} to {high:g}")
        return value

    def flag(self, key: str, default: bool) -> bool:
        value = self.remaining.pop(key, default)
        if not isinstance(value, bool):
            raise ValueError(f"{key} = {value!r}: want true or false")
        return value

    def text(self, key: str, default: str | None, choices: tuple[str, ...] = ()) -> str | None:
        value = self.remaining.pop(key, default)
        if value is not None and (not isinstance(value, str) or (choices and value not in choices)):
            want = f"one of {', '.join(choices)}" if choices else "a string"
            raise ValueError(f"{key} = {value!r}: want {want}")
        return value


def _camera(clock: Clock, o: Settings) -> PiCamera:
    return PiCamera(
        clock,
        o.number("width", 640, 64, 3280, whole=True),
        o.number("height", 360, 64, 2464, whole=True),
        o.number("fps", 30.0, 1, 120),
        o.number("camera_num", 0, 0, 7, whole=True),
    )


def _imu(clock: Clock, o: Settings) -> Bno055Imu:
    return Bno055Imu(
        clock,
        o.text("transport", "i2c", ("i2c", "uart")),
        o.number("address", 0x28, 0x28, 0x29, whole=True),
        o.text("uart_port", "/dev/serial0"),
    )


def _motor(clock: Clock, o: Settings) -> DynamixelBodyMotor:
    calibration = MotorCalibration(
        o.number("rest_ticks", 2048, 0, 4095, whole=True),
        o.number("mm_per_tick", 0.0125, 1e-4, 1.0),
        o.number("max_travel_mm", 20.0, BODY_TRAVEL_MM, 100.0),  # must reach a breath's travel
    )
    return DynamixelBodyMotor(
        clock,
        o.text("port", "/dev/ttyUSB0"),
        o.number("baud", 57600, 9600, 4_000_000, whole=True),  # the driver checks the SDK's list
        o.number("id", 1, 0, 252, whole=True),
        calibration,
        reversed_mounting=o.flag("reversed", False),
    )


def _belt(clock: Clock, o: Settings) -> GoDirectBelt:
    return GoDirectBelt(clock, o.text("transport", "usb"), o.text("name", None))


def _speaker(_clock: Clock, o: Settings) -> AplaySpeaker:
    return AplaySpeaker(o.text("device", "default"))


SENSORS: dict[str, Callable[[Clock, Settings], SensorDevice]] = {
    "camera": _camera,
    "imu": _imu,
    "motor": _motor,
    "belt": _belt,
}
SECTIONS = (*SENSORS, "speaker")


def _read(path: Path) -> dict[str, Any]:
    try:
        return tomllib.loads(path.read_text())
    except OSError as e:
        raise ProfileError(f"{path}: cannot read the rig profile ({e.strerror})") from e
    except tomllib.TOMLDecodeError as e:
        raise ProfileError(f"{path}: not valid TOML ({e})") from e


def fake_settings(path: Path) -> FakeSettings | None:
    """The settings of a fake rig profile (a `[fake]` table), or None for a real rig."""
    profile = _read(path)
    if "fake" not in profile:
        return None
    extra = sorted(set(profile) - {"name", "fake"})
    if extra:
        raise ProfileError(f"{path}: a [fake] profile takes no device sections ({extra[0]!r})")

    def make(o: Settings) -> FakeSettings:
        stall = o.remaining.pop("camera_stall_s", None)
        if stall is not None:
            ok = (
                isinstance(stall, list)
                and len(stall) == 2
                and all(isinstance(v, int | float) and not isinstance(v, bool) for v in stall)
            )
            if not ok or not 0 <= stall[0] < stall[1]:
                raise ValueError(f"camera_stall_s = {stall!r}: want [from, to] in seconds")
            stall = (float(stall[0]), float(stall[1]))
        shift = o.remaining.pop("shift_ms", {})
        shiftable = ("camera", "imu", "motor", "belt")
        if not isinstance(shift, dict) or not all(
            k in shiftable
            and isinstance(v, int | float)
            and not isinstance(v, bool)
            and abs(v) <= 2000
            for k, v in shift.items()
        ):
            raise ValueError(
                f"shift_ms = {shift!r}: want a table of {', '.join(shiftable)} to ms (+-2000)"
            )
        flags = {
            f.name: o.flag(f.name, f.default)
            for f in fields(FakeSettings)
            if isinstance(f.default, bool)
        }
        follows = float(o.number("follows_cue", 1.0, 0.0, 1.0))
        styles = o.remaining.pop("off_cue_styles", list(STYLES))
        if (
            not isinstance(styles, list)
            or not styles
            or not all(isinstance(v, str) and v in STYLES for v in styles)
        ):
            raise ValueError(f"off_cue_styles = {styles!r}: want a list of {', '.join(STYLES)}")
        faults = ProcessFaults(
            signal_at_s=_session_time(o, "signal_at_s"),
            signal_name=o.text("signal", "SIGINT", STOPPING_SIGNAL_NAMES),
            kill_at_s=_session_time(o, "kill_at_s"),
        )
        return FakeSettings(
            faults=faults,
            camera_stall_s=stall,
            shift_ms={k: float(v) for k, v in shift.items()},
            follows_cue=follows,
            off_cue_styles=tuple(styles),
            **flags,
        )

    return _build(path, "fake", profile["fake"], make)


def _session_time(o: Settings, key: str) -> float | None:
    """A fault's session time in seconds, or None when the profile has none."""
    if key not in o.remaining:
        return None
    return float(o.number(key, 0.0, 0.0, 3600.0))


def load_rig(path: Path, clock: Clock) -> Rig:
    profile = _read(path)
    name = str(profile.pop("name", path.stem))
    serves_time = profile.pop("serves_time", False)
    if not isinstance(serves_time, bool):
        raise ProfileError(f"{path}: serves_time = {serves_time!r}: want true or false")
    unknown = sorted(set(profile) - set(SECTIONS))
    if unknown:
        raise ProfileError(
            f"{path}: unknown section {unknown[0]!r}; valid: {', '.join(SECTIONS)}, name, "
            "serves_time"
        )
    sensors: list[SensorDevice] = []
    description: dict[str, Any] = {"rig": name}
    for section, make in SENSORS.items():
        if section in profile:
            sensors.append(_build(path, section, profile[section], lambda o, m=make: m(clock, o)))
            description[section] = profile[section]
    speaker = None
    if "speaker" in profile:
        speaker = _build(path, "speaker", profile["speaker"], lambda o: _speaker(clock, o))
        description["speaker"] = profile["speaker"]
    if not sensors:
        raise ProfileError(f"{path}: names no devices; add at least one of {', '.join(SENSORS)}")
    sensors.append(ChronyTracking(clock))
    body = next((d for d in sensors if isinstance(d, DynamixelBodyMotor)), None)
    return Rig(
        name=name,
        sensors=sensors,
        speaker=speaker,
        body=body,
        requires_sync=True,
        serves_time=serves_time,
        description=description | {"serves_time": serves_time},
    )


def _build(path: Path, section: str, options: Any, make: Callable[[Settings], Any]):
    if not isinstance(options, dict):
        raise ProfileError(f"{path}: [{section}] must be a table of settings")
    settings = Settings(options)
    try:
        device = make(settings)
    except (TypeError, ValueError, DeviceError) as e:
        raise ProfileError(f"{path}: [{section}] {e}") from e
    if settings.remaining:
        raise ProfileError(
            f"{path}: [{section}] has unknown setting {sorted(settings.remaining)[0]!r}"
        )
    return device
