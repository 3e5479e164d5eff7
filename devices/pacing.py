"""Paces a fake device at its sample rate on an injected clock."""

from __future__ import annotations

import threading
from dataclasses import dataclass

from devices.clock import NS_PER_S, Clock


@dataclass(frozen=True)
class Tick:
    index: int
    monotonic_ns: int


class Ticker:
    """Yields tick i at start + i x period. With a `buffer`, ticks more than that many periods
    old are skipped, as a camera drops frames once all its buffers are full. With `regrid`,
    a wait that comes a period or more late starts the grid again from now: a driver that
    polls its device (the IMU, the servo) polls once at once after an outage and then a
    period apart, instead of making up the missed polls in a burst of one instant."""

    def __init__(
        self, clock: Clock, rate_hz: float, buffer: int | None = None, regrid: bool = False
    ) -> None:
        self.clock = clock
        self.period_ns = round(NS_PER_S / rate_hz)
        self.buffer = buffer
        self.regrid = regrid
        self.start_ns: int | None = None
        self.skipped = 0
        self._next = 0

    def wait(self, stop: threading.Event) -> Tick | None:
        if self.start_ns is None:
            self.start_ns = self.clock.monotonic_ns()
        if self.buffer is not None:
            newest = (self.clock.monotonic_ns() - self.start_ns) // self.period_ns
            oldest_kept = newest - self.buffer + 1
            if oldest_kept > self._next:
                self.skipped += oldest_kept - self._next
                self._next = oldest_kept
        due = self.start_ns + self._next * self.period_ns
        late_ns = self.clock.monotonic_ns() - due
        if self.regrid and late_ns >= self.period_ns:
            self.skipped += late_ns // self.period_ns
            self.start_ns += late_ns
            due += late_ns
        if not self.clock.sleep_until(due, stop):
            return None
        tick = Tick(self._next, due)
        self._next += 1
        return tick
