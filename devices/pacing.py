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
    old are skipped, as a camera drops frames once all its buffers are full."""

    def __init__(self, clock: Clock, rate_hz: float, buffer: int | None = None) -> None:
        self.clock = clock
        self.period_ns = round(NS_PER_S / rate_hz)
        self.buffer = buffer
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
        if not self.clock.sleep_until(due, stop):
            return None
        tick = Tick(self._next, due)
        self._next += 1
        return tick
