"""What every sensor driver shares: a timestamped sample, a device description, an error."""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Any, Generic, Protocol, TypeVar

T = TypeVar("T")


@dataclass(frozen=True)
class Sample(Generic[T]):
    """A reading and the driver's best estimate of when it was taken (realtime ns)."""

    taken_ns: int
    value: T


@dataclass(frozen=True)
class DeviceInfo:
    model: str
    serial: str
    details: dict[str, Any] = field(default_factory=dict)


class DeviceError(Exception):
    """An expected device failure; its message is one line naming the device and the fix."""


class SensorDevice(Protocol[T]):
    name: str
    nominal_rate_hz: float

    def open(self) -> DeviceInfo: ...

    def read(self, stop: threading.Event) -> Sample[T] | None:
        """Block until the next sample; None once `stop` is set."""
        ...

    def close(self) -> None: ...
