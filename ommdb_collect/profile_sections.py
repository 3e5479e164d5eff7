"""The sections of a rig profile as typed records: each setting with its type, default and
range, read by one checker, so a bad value names its key (`baud = "fast"`, `mm_per_tick = 0`)
and an unknown key is refused, before any device is opened (docs/pi-setup.md)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, fields
from typing import Any, TypeVar

from devices.simulation.departures import STYLES
from devices.simulation.real_weight import SCENES
from ommdb_collect.failures import failure_list
from ommdb_collect.stop_signals import STOPPING_SIGNAL_NAMES
from protocols.runner import BODY_TRAVEL_MM


@dataclass(frozen=True)
class Rule:
    """What a setting's value must be, beyond its type."""

    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()
    check: Callable[[str, Any], Any] | None = None  # a value no plain type describes


def rule(low=None, high=None, choices=(), check=None) -> dict[str, Rule]:
    """A field's metadata: `field(default=..., metadata=rule(...))`."""
    return {"rule": Rule(low, high, choices, check)}


Section = TypeVar("Section")


def read_section(cls: type[Section], table: dict[str, Any]) -> Section:
    """`table` as a `cls`; ValueError naming the first key that is unknown or wrong."""
    known = [f.name for f in fields(cls)]
    unknown = sorted(set(table) - set(known))
    if unknown:
        raise ValueError(f"has unknown setting {unknown[0]!r}")
    values = {}
    for f in fields(cls):
        if f.name in table:
            values[f.name] = _checked(f.name, f.type, f.metadata.get("rule", Rule()), table[f.name])
    return cls(**values)


def _checked(key: str, kind: str, limits: Rule, value: Any) -> Any:
    """The value as its field's type (`kind`, as annotated) and `limits` allow it."""
    if limits.check is not None:
        return limits.check(key, value)
    base = kind.removesuffix(" | None")
    if base == "bool":
        if not isinstance(value, bool):
            raise ValueError(f"{key} = {value!r}: want true or false")
        return value
    if base in ("int", "float"):
        allowed = int if base == "int" else (int, float)
        typed = isinstance(value, allowed) and not isinstance(value, bool)
        if not typed or not limits.low <= value <= limits.high:
            what = "a whole number" if base == "int" else "a number"
            span = f"from {limits.low:g} to {limits.high:g}"
            raise ValueError(f"{key} = {value!r}: want {what} {span}")
        return value
    if not isinstance(value, str) or (limits.choices and value not in limits.choices):
        want = f"one of {', '.join(limits.choices)}" if limits.choices else "a string"
        raise ValueError(f"{key} = {value!r}: want {want}")
    return value


@dataclass(frozen=True)
class CameraSection:  # picamera2
    width: int = field(default=640, metadata=rule(64, 3280))
    height: int = field(default=360, metadata=rule(64, 2464))
    fps: float = field(default=30.0, metadata=rule(1, 120))
    camera_num: int = field(default=0, metadata=rule(0, 7))


@dataclass(frozen=True)
class ImuSection:  # adafruit BNO055
    transport: str = field(default="i2c", metadata=rule(choices=("i2c", "uart")))
    address: int = field(default=0x28, metadata=rule(0x28, 0x29))
    uart_port: str = "/dev/serial0"


@dataclass(frozen=True)
class MotorSection:  # Dynamixel X-series, protocol 2.0
    rest_ticks: int = field(default=2048, metadata=rule(0, 4095))
    mm_per_tick: float = field(default=0.0125, metadata=rule(1e-4, 1.0))
    # at least a breath's travel
    max_travel_mm: float = field(default=20.0, metadata=rule(BODY_TRAVEL_MM, 100.0))
    port: str = "/dev/ttyUSB0"
    baud: int = field(default=57600, metadata=rule(9600, 4_000_000))  # the driver checks it
    id: int = field(default=1, metadata=rule(0, 252))
    reversed: bool = False  # Drive Mode bit 0, for a servo mounted the other way


@dataclass(frozen=True)
class BeltSection:  # Vernier Go Direct
    transport: str = "usb"
    name: str | None = None  # the first device whose name starts with this, once opened
    serial: str | None = None  # the serial number on the belt's label: picks one of several


@dataclass(frozen=True)
class SpeakerSection:  # ALSA aplay
    device: str = "default"


def _stall(key: str, value: Any) -> tuple[float, float]:
    ok = (
        isinstance(value, list)
        and len(value) == 2
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
    )
    if not ok or not 0 <= value[0] < value[1]:
        raise ValueError(f"{key} = {value!r}: want [from, to] in seconds")
    return float(value[0]), float(value[1])


SHIFTABLE = ("camera", "imu", "motor", "belt")


def _shifts(key: str, value: Any) -> dict[str, float]:
    if not isinstance(value, dict) or not all(
        k in SHIFTABLE and isinstance(v, int | float) and not isinstance(v, bool) and abs(v) <= 2000
        for k, v in value.items()
    ):
        raise ValueError(
            f"{key} = {value!r}: want a table of {', '.join(SHIFTABLE)} to ms (+-2000)"
        )
    return {k: float(v) for k, v in value.items()}


def _styles(key: str, value: Any) -> tuple[str, ...]:
    if (
        not isinstance(value, list)
        or not value
        or not all(isinstance(v, str) and v in STYLES for v in value)
    ):
        raise ValueError(f"{key} = {value!r}: want a list of {', '.join(STYLES)}")
    return tuple(value)


@dataclass(frozen=True)
class FakeSection:
    """`[fake]`: the faults and participants of the fake rig (docs/fake-rig.md)."""

    camera_stall_s: tuple[float, float] | None = field(default=None, metadata=rule(check=_stall))
    shift_ms: dict[str, float] = field(default=None, metadata=rule(check=_shifts))
    participant_in_frame: bool = True
    belt_worn: bool = True
    clock_synchronised: bool = True
    host_chrony: bool = False
    hard_belt: bool = False
    follows_cue: float = field(default=1.0, metadata=rule(0.0, 1.0))
    off_cue_styles: tuple[str, ...] = field(default=STYLES, metadata=rule(check=_styles))
    signal_at_s: float | None = field(default=None, metadata=rule(0.0, 3600.0))
    signal: str = field(default="SIGINT", metadata=rule(choices=STOPPING_SIGNAL_NAMES))
    kill_at_s: float | None = field(default=None, metadata=rule(0.0, 3600.0))
    scene: str = field(default="light", metadata=rule(choices=SCENES))
    frame_kb: float = field(default=40.0, metadata=rule(5.0, 200.0))
    drivers: str = field(default="fake", metadata=rule(choices=("fake", "real")))
    failures: tuple = field(default=(), metadata=rule(check=failure_list))
    chaos: bool = False
    belt_drift_ppm: float = field(default=0.0, metadata=rule(-5000.0, 5000.0))
