"""The fake respiration belt: the simulated chest's force at 20 Hz."""

from __future__ import annotations

import threading
from collections.abc import Callable

import numpy as np

from devices.base import DeviceInfo, NoticeBoard, Sample
from devices.belt import PERIOD_MS, RATE_HZ, BeltReading
from devices.clock import Clock, realtime_offset_ns
from devices.pacing import Ticker


class FakeBelt:
    name = "belt"
    nominal_rate_hz = RATE_HZ

    def __init__(
        self, clock: Clock, force_n: Callable[[int], float], seed: int = 0, noise_n: float = 0.02
    ):
        self.clock = clock
        self.notices = NoticeBoard()
        self.force_n = force_n
        self.noise_n = noise_n
        self._ticker = Ticker(clock, RATE_HZ)
        self._rng = np.random.default_rng(seed)
        self._start_real_ns: int | None = None

    def open(self) -> DeviceInfo:
        return DeviceInfo(
            "fake GDX-RB", "FAKE-GDX-RB-0", {"sensor": 1, "units": "N", "period_ms": PERIOD_MS}
        )

    def read(self, stop: threading.Event) -> Sample[BeltReading] | None:
        tick = self._ticker.wait(stop)
        if tick is None:
            return None
        if self._start_real_ns is None:  # the belt started sampling when the first tick was due
            self._start_real_ns = tick.monotonic_ns + realtime_offset_ns(self.clock)
        taken_ns = self._start_real_ns + tick.index * self._ticker.period_ns
        force = self.force_n(taken_ns) + float(self._rng.normal(0, self.noise_n))
        return Sample(taken_ns, BeltReading(round(force, 3)))

    def close(self) -> None:
        pass
