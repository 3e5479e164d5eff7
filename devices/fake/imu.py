"""The fake BNO055: senses the simulated lap and body motion."""

from __future__ import annotations

import threading
from collections.abc import Callable

import numpy as np

from devices.base import DeviceInfo, NoticeBoard, Sample
from devices.clock import NS_PER_S, Clock, realtime_offset_ns
from devices.imu import RATE_HZ, Calibration, ImuReading
from devices.pacing import Ticker


class FakeImu:
    """Senses the simulated lap and body motion plus sensor noise; its calibration climbs to
    fully calibrated over the first seconds, as the BNO055's does once it is moved a little."""

    name = "imu"
    nominal_rate_hz = RATE_HZ

    def __init__(
        self,
        clock: Clock,
        motion: Callable[[int], tuple[tuple[float, ...], tuple[float, ...]]],
        seed: int = 0,
        accel_noise: float = 0.015,
        gyro_noise: float = 0.002,
        rate_hz: float = RATE_HZ,  # what it delivers; a worn-out sensor may fall behind nominal
    ) -> None:
        self.clock = clock
        self.notices = NoticeBoard()
        self.motion = motion
        self.accel_noise, self.gyro_noise = accel_noise, gyro_noise
        self._ticker = Ticker(clock, rate_hz)
        self._rng = np.random.default_rng(seed)
        self._opened_ns = clock.monotonic_ns()

    def open(self) -> DeviceInfo:
        self._opened_ns = self.clock.monotonic_ns()
        return DeviceInfo("fake BNO055", "FAKE-BNO055-0x28", {"mode": "NDOF"})

    def _calibration(self, mono_ns: int) -> Calibration:
        up = (mono_ns - self._opened_ns) / NS_PER_S
        level = 3 if up > 6 else 2 if up > 3 else 1
        return Calibration(system=level, gyro=3, accel=min(3, level + 1), mag=level)

    def read(self, stop: threading.Event) -> Sample[ImuReading] | None:
        tick = self._ticker.wait(stop)
        if tick is None:
            return None
        # Stamped when due, not when the thread got round to it: the sensor samples on its own.
        taken = tick.monotonic_ns + realtime_offset_ns(self.clock)
        accel, gyro = self.motion(taken)
        a = accel + self._rng.normal(0, self.accel_noise, 3)
        w = gyro + self._rng.normal(0, self.gyro_noise, 3)
        reading = ImuReading(
            tuple(round(float(v), 4) for v in a),  # type: ignore[arg-type]
            tuple(round(float(v), 5) for v in w),  # type: ignore[arg-type]
            self._calibration(tick.monotonic_ns),
        )
        return Sample(taken, reading)

    def close(self) -> None:
        pass
