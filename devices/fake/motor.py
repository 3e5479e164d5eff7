"""The fake body servo: follows its time-based profile like the real one."""

from __future__ import annotations

import threading

import numpy as np

from devices.base import DeviceInfo, NoticeBoard, Sample
from devices.clock import Clock, realtime_offset_ns, seconds_to_ns
from devices.motor import RATE_HZ, MotorCalibration, MotorReading, TimedMove, profile_times_ms
from devices.pacing import Ticker

SERVO_LAG_NS = seconds_to_ns(0.015)  # the servo trails its profile by a control period or so


class FakeBodyMotor:
    """A servo that follows its time-based profile with a little tracking error, polled for
    its present position at ~21 Hz like the real bus."""

    name = "motor"
    nominal_rate_hz = RATE_HZ

    def __init__(self, clock: Clock, calibration: MotorCalibration | None = None, seed: int = 0):
        self.clock = clock
        self.notices = NoticeBoard()
        self.calibration = calibration or MotorCalibration()
        rest = self.calibration.rest_ticks
        self._move = TimedMove(clock.monotonic_ns(), rest, rest, 1, 0)
        self._lock = threading.Lock()
        self._ticker = Ticker(clock, RATE_HZ)
        self._rng = np.random.default_rng(seed)
        self.moves: list[TimedMove] = []

    def open(self) -> DeviceInfo:
        return DeviceInfo("fake XL430-W250", "FAKE-DXL-1", {"id": 1, "protocol": 2.0})

    def move_to_mm(self, position_mm: float, duration_s: float) -> None:
        goal = self.calibration.ticks(position_mm)
        total_ms, accel_ms = profile_times_ms(duration_s)
        now = self.clock.monotonic_ns()
        with self._lock:
            here = self._move.position(now)
            self._move = TimedMove(now, here, goal, total_ms, accel_ms)
            self.moves.append(self._move)

    def position_mm_at_realtime(self, realtime_ns: int) -> float:
        return self.calibration.mm(self._move.position(self._horn_ns(realtime_ns)))

    def acceleration_mm_s2_at_realtime(self, realtime_ns: int) -> float:
        return self._move.acceleration(self._horn_ns(realtime_ns)) * self.calibration.mm_per_tick

    def _horn_ns(self, realtime_ns: int) -> int:
        """The instant of the profile the horn is at: the body the camera and the IMU feel is
        where the servo is, a control period behind its profile, as it reports."""
        return realtime_ns - realtime_offset_ns(self.clock) - SERVO_LAG_NS

    def read(self, stop: threading.Event) -> Sample[MotorReading] | None:
        tick = self._ticker.wait(stop)
        if tick is None:
            return None
        with self._lock:
            move = self._move
        present = round(move.position(tick.monotonic_ns - SERVO_LAG_NS) + self._rng.normal(0, 0.6))
        goal = round(move.to_ticks)
        taken = tick.monotonic_ns + realtime_offset_ns(self.clock)
        cal = self.calibration
        return Sample(
            taken, MotorReading(present, round(cal.mm(present), 3), goal, round(cal.mm(goal), 3))
        )

    def close(self) -> None:
        self.move_to_mm(0.0, 1.0)
