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
serial = "0K1012"   # optional: the serial number on the belt's label, when several are plugged in
name = "GDX-RB"     # optional: the first whose name (as the open device reports it) starts so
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
from typing import Any, TypeVar

from devices.base import DeviceError, SensorDevice
from devices.belt import GoDirectBelt
from devices.camera import PiCamera
from devices.clock import Clock
from devices.imu import Bno055Imu
from devices.motor import DynamixelBodyMotor, MotorCalibration
from devices.speaker import AplaySpeaker
from ommdb_collect.clock_sync import ChronyTracking
from ommdb_collect.errors import ProfileError
from ommdb_collect.fake_faults import ProcessFaults
from ommdb_collect.fake_rig import FakeSettings
from ommdb_collect.log.regular_files import read_regular
from ommdb_collect.profile_sections import (
    BeltSection,
    CameraSection,
    FakeSection,
    ImuSection,
    MotorSection,
    Section,
    SpeakerSection,
    read_section,
)
from ommdb_collect.rig import Rig

Device = TypeVar("Device")


def _camera(clock: Clock, s: CameraSection) -> PiCamera:
    return PiCamera(clock, s.width, s.height, s.fps, s.camera_num)


def _imu(clock: Clock, s: ImuSection) -> Bno055Imu:
    return Bno055Imu(clock, s.transport, s.address, s.uart_port)


def _motor(clock: Clock, s: MotorSection) -> DynamixelBodyMotor:
    calibration = MotorCalibration(s.rest_ticks, s.mm_per_tick, s.max_travel_mm)
    return DynamixelBodyMotor(
        clock, s.port, s.baud, s.id, calibration, reversed_mounting=s.reversed
    )


def _belt(clock: Clock, s: BeltSection) -> GoDirectBelt:
    return GoDirectBelt(clock, s.transport, s.name, serial=s.serial)


# section: (its typed record, what makes the device from it)
SENSORS: dict[str, tuple[type, Callable[[Clock, Any], SensorDevice]]] = {
    "camera": (CameraSection, _camera),
    "imu": (ImuSection, _imu),
    "motor": (MotorSection, _motor),
    "belt": (BeltSection, _belt),
}
SECTIONS = (*SENSORS, "speaker")


PROFILE_MAX_BYTES = 64 << 10  # a profile is a few hundred bytes


def _read(path: Path) -> dict[str, Any]:
    try:
        return tomllib.loads(read_regular(path, PROFILE_MAX_BYTES).decode("utf-8"))
    except UnicodeDecodeError as e:
        raise ProfileError(f"{path}: not UTF-8 text (byte {e.start}); save it as UTF-8") from e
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
    s = _section(path, "fake", profile["fake"], FakeSection)
    return FakeSettings(
        camera_stall_s=s.camera_stall_s,
        participant_in_frame=s.participant_in_frame,
        belt_worn=s.belt_worn,
        clock_synchronised=s.clock_synchronised,
        host_chrony=s.host_chrony,
        hard_belt=s.hard_belt,
        shift_ms=s.shift_ms or {},
        follows_cue=float(s.follows_cue),
        off_cue_styles=s.off_cue_styles,
        faults=ProcessFaults(s.signal_at_s, s.signal, s.kill_at_s),
        scene=s.scene,
        frame_bytes=round(s.frame_kb * 1000),
        drivers=s.drivers,
        failures=s.failures,
        chaos=s.chaos,
        belt_drift_ppm=float(s.belt_drift_ppm),
    )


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
    for section, (record, make) in SENSORS.items():
        if section in profile:
            settings = _section(path, section, profile[section], record)
            sensors.append(_made(path, section, lambda s=settings, m=make: m(clock, s)))
            description[section] = profile[section]
    speaker = None
    if "speaker" in profile:
        device = _section(path, "speaker", profile["speaker"], SpeakerSection).device
        speaker = _made(path, "speaker", lambda: AplaySpeaker(device))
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


def _section(path: Path, section: str, options: Any, record: type[Section]) -> Section:
    """A section's table as its typed record, or one line naming the file, section and key."""
    if not isinstance(options, dict):
        raise ProfileError(f"{path}: [{section}] must be a table of settings")
    try:
        return read_section(record, options)
    except ValueError as e:
        raise ProfileError(f"{path}: [{section}] {e}") from e


def _made(path: Path, section: str, make: Callable[[], Device]) -> Device:
    """The device, or one line naming the section when its driver refuses the settings."""
    try:
        return make()
    except (TypeError, ValueError, DeviceError) as e:
        raise ProfileError(f"{path}: [{section}] {e}") from e
