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
    """An expected device failure; its message is one line naming the device and the fix.
    The devices package's one exception root."""

    exit_code = 1


class DeviceRefused(DeviceError):
    """A request the device's settings forbid (a goal past its limits): not a fault of the
    link, so trying again, or going on without it, cannot help."""


@dataclass(frozen=True)
class Notice:
    kind: str  # e.g. drop, late, dropout, reconnect, resync
    message: str
    fields: dict[str, Any] = field(default_factory=dict)


class NoticeBoard:
    """What a driver noticed between reads (dropped frames, a reconnect), for the session log.
    `tally` counts a notice that can come with every read (a sample dropped, a packet cut
    short) into one per drain, so the log holds one event a flush, not one a sample."""

    def __init__(self) -> None:
        self._items: list[Notice] = []
        self._tallies: dict[tuple[str, str], int] = {}
        self._lock = threading.Lock()

    def post(self, kind: str, message: str, **fields: Any) -> None:
        with self._lock:
            self._items.append(Notice(kind, message, fields))

    def tally(self, kind: str, message: str, count: int = 1) -> None:
        """Add `count` to a notice posted at the next drain as `message` with {count} filled."""
        with self._lock:
            self._tallies[(kind, message)] = self._tallies.get((kind, message), 0) + count

    def drain(self) -> list[Notice]:
        if not self._items and not self._tallies:
            return []
        with self._lock:
            items, self._items = self._items, []
            tallies, self._tallies = self._tallies, {}
        counted = [
            Notice(k, m.replace("{count}", str(n)), {"count": n}) for (k, m), n in tallies.items()
        ]
        return items + counted


class SensorDevice(Protocol[T]):
    name: str
    nominal_rate_hz: float
    notices: NoticeBoard

    def open(self) -> DeviceInfo: ...

    def read(self, stop: threading.Event) -> Sample[T] | None:
        """Block until the next sample; None once `stop` is set."""
        ...

    def close(self) -> None: ...
