"""Rig profiles: a TOML file naming the devices of one recording host and their settings.

```toml
name = "ommie-pi"
[camera]            # picamera2
width = 640
height = 360
fps = 30
[imu]               # adafruit BNO055
transport = "i2c"   # or "uart"
address = 0x28
uart_port = "/dev/serial0"
[motor]             # Dynamixel X-series, protocol 2.0
port = "/dev/ttyUSB0"
baud = 57600
id = 1
rest_ticks = 2048
mm_per_tick = 0.0125
max_travel_mm = 20.0
[belt]              # Vernier Go Direct
transport = "usb"   # or "ble"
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
from pathlib import Path
from typing import Any

from devices.base import SensorDevice
from devices.belt import GoDirectBelt
from devices.camera import PiCamera
from devices.clock import Clock
from devices.imu import Bno055Imu
from devices.motor import DynamixelBodyMotor, MotorCalibration
from devices.speaker import AplaySpeaker
from ommdb_collect.clock_sync import ChronyTracking
from ommdb_collect.rig import Rig


class ProfileError(ValueError):
    """A rig profile that cannot be used; the message names the file and the fix."""


def _camera(clock: Clock, o: dict[str, Any]) -> PiCamera:
    return PiCamera(
        clock,
        int(o.pop("width", 640)),
        int(o.pop("height", 360)),
        float(o.pop("fps", 30.0)),
        int(o.pop("camera_num", 0)),
    )


def _imu(clock: Clock, o: dict[str, Any]) -> Bno055Imu:
    return Bno055Imu(
        clock,
        str(o.pop("transport", "i2c")),
        int(o.pop("address", 0x28)),
        str(o.pop("uart_port", "/dev/serial0")),
    )


def _motor(clock: Clock, o: dict[str, Any]) -> DynamixelBodyMotor:
    calibration = MotorCalibration(
        int(o.pop("rest_ticks", 2048)),
        float(o.pop("mm_per_tick", 0.0125)),
        float(o.pop("max_travel_mm", 20.0)),
    )
    return DynamixelBodyMotor(
        clock,
        str(o.pop("port", "/dev/ttyUSB0")),
        int(o.pop("baud", 57600)),
        int(o.pop("id", 1)),
        calibration,
    )


def _belt(clock: Clock, o: dict[str, Any]) -> GoDirectBelt:
    name = o.pop("name", None)
    return GoDirectBelt(clock, str(o.pop("transport", "usb")), None if name is None else str(name))


SENSORS: dict[str, Callable[[Clock, dict[str, Any]], SensorDevice]] = {
    "camera": _camera,
    "imu": _imu,
    "motor": _motor,
    "belt": _belt,
}
SECTIONS = (*SENSORS, "speaker")


def load_rig(path: Path, clock: Clock) -> Rig:
    try:
        profile = tomllib.loads(path.read_text())
    except OSError as e:
        raise ProfileError(f"{path}: cannot read the rig profile ({e.strerror})") from None
    except tomllib.TOMLDecodeError as e:
        raise ProfileError(f"{path}: not valid TOML ({e})") from None
    name = str(profile.pop("name", path.stem))
    unknown = sorted(set(profile) - set(SECTIONS))
    if unknown:
        raise ProfileError(
            f"{path}: unknown section {unknown[0]!r}; valid: {', '.join(SECTIONS)}, name"
        )
    sensors: list[SensorDevice] = []
    description: dict[str, Any] = {"rig": name}
    for section, make in SENSORS.items():
        if section in profile:
            sensors.append(_build(path, section, profile[section], lambda o, m=make: m(clock, o)))
            description[section] = profile[section]
    speaker = None
    if "speaker" in profile:
        speaker = _build(
            path,
            "speaker",
            profile["speaker"],
            lambda o: AplaySpeaker(str(o.pop("device", "default"))),
        )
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
        description=description,
    )


def _build(path: Path, section: str, options: Any, make: Callable[[dict[str, Any]], Any]):
    if not isinstance(options, dict):
        raise ProfileError(f"{path}: [{section}] must be a table of settings")
    remaining = dict(options)
    try:
        device = make(remaining)
    except (TypeError, ValueError) as e:
        raise ProfileError(f"{path}: [{section}] {e}") from None
    if remaining:
        raise ProfileError(f"{path}: [{section}] has unknown setting {sorted(remaining)[0]!r}")
    return device
