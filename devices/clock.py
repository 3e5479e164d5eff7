"""Clocks that every timed piece of the toolkit reads, so fake sessions can run faster than
real time in tests and at real speed on the robot.

A clock has a monotonic and a realtime reading in nanoseconds (like CLOCK_MONOTONIC and
CLOCK_REALTIME) and a way to wait until a monotonic instant that a stop event can cut short.
Threads that wait on a clock are started and joined through it, so that a simulated clock
(`devices/simulated_time.py`) knows every thread that takes part.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Protocol

NS_PER_S = 1_000_000_000


class Clock(Protocol):
    def monotonic_ns(self) -> int: ...

    def realtime_ns(self) -> int: ...

    def sleep_until(self, monotonic_ns: int, stop: threading.Event | None = None) -> bool:
        """Wait until `monotonic_ns`; False when `stop` was set first."""
        ...

    def spawn(self, target: Callable[[], object], name: str) -> threading.Thread:
        """Start `target` on a daemon thread whose waits this clock knows about."""
        ...

    def join(self, thread: threading.Thread, timeout_s: float | None = None) -> bool:
        """Wait for a spawned thread to end; False if it is still running after `timeout_s`."""
        ...


class HostThreads:
    """Spawn and join for clocks that run by themselves: plain threads."""

    def spawn(self, target: Callable[[], object], name: str) -> threading.Thread:
        thread = threading.Thread(target=target, name=name, daemon=True)
        thread.start()
        return thread

    def join(self, thread: threading.Thread, timeout_s: float | None = None) -> bool:
        thread.join(timeout_s)
        return not thread.is_alive()


def seconds_to_ns(seconds: float) -> int:
    return round(seconds * NS_PER_S)


def realtime_offset_ns(clock: Clock, tries: int = 3) -> int:
    """Realtime minus monotonic now: adds to a monotonic stamp to make it a realtime one.

    The realtime reading is bracketed by two monotonic ones and the tightest of a few tries
    kept, so a preemption between the reads does not skew it. The offset changes whenever
    chrony slews or steps the realtime clock, so sample it often."""
    best_span, best = None, 0
    for _ in range(tries):
        before = clock.monotonic_ns()
        real = clock.realtime_ns()
        after = clock.monotonic_ns()
        if best_span is None or after - before < best_span:
            best_span, best = after - before, real - (before + after) // 2
    return best


class SystemClock(HostThreads):
    """The host's own clocks; realtime is what chrony keeps in sync."""

    def monotonic_ns(self) -> int:
        return time.monotonic_ns()

    def realtime_ns(self) -> int:
        return time.time_ns()

    def sleep_until(self, monotonic_ns: int, stop: threading.Event | None = None) -> bool:
        return _wait(lambda: (monotonic_ns - time.monotonic_ns()) / NS_PER_S, stop)


class ScaledClock(HostThreads):
    """Runs `speed` times faster than the host clock from the moment it is made.

    Realtime starts at the host's realtime, so logs recorded with it carry plausible dates.
    """

    def __init__(self, speed: float, monotonic_origin_ns: int = 0) -> None:
        if speed <= 0:
            raise ValueError(f"speed must be positive, got {speed}")
        self.speed = speed
        self._host_start = time.monotonic_ns()
        self._mono_origin = monotonic_origin_ns or self._host_start
        self._real_origin = time.time_ns()

    def _elapsed_ns(self) -> int:
        return round((time.monotonic_ns() - self._host_start) * self.speed)

    def monotonic_ns(self) -> int:
        return self._mono_origin + self._elapsed_ns()

    def realtime_ns(self) -> int:
        return self._real_origin + self._elapsed_ns()

    def step_realtime(self, seconds: float) -> None:
        """Move realtime against monotonic, as a chrony step does (the fake rig's chaos)."""
        self._real_origin += seconds_to_ns(seconds)

    def join(self, thread: threading.Thread, timeout_s: float | None = None) -> bool:
        """A timeout in this clock's seconds, like every other wait on it."""
        return super().join(thread, None if timeout_s is None else timeout_s / self.speed)

    def sleep_until(self, monotonic_ns: int, stop: threading.Event | None = None) -> bool:
        return _wait(
            lambda: (monotonic_ns - self.monotonic_ns()) / NS_PER_S / self.speed,
            stop,
        )


class ManualClock(HostThreads):
    """A clock that moves only when told to or when someone sleeps on it (single-threaded tests).

    `sleep_until` jumps straight to the target, so code under test runs instantly while every
    timestamp it takes is exact and repeatable.
    """

    def __init__(
        self, monotonic_ns: int = 1_000 * NS_PER_S, realtime_ns: int = 1_700_000_000 * NS_PER_S
    ):
        self._mono = monotonic_ns
        self._offset = realtime_ns - monotonic_ns
        self._lock = threading.Lock()

    def monotonic_ns(self) -> int:
        return self._mono

    def realtime_ns(self) -> int:
        return self._mono + self._offset

    def advance(self, seconds: float) -> None:
        with self._lock:
            self._mono += seconds_to_ns(seconds)

    def step_realtime(self, seconds: float) -> None:
        """Move realtime against monotonic, as a chrony step or slew would."""
        with self._lock:
            self._offset += seconds_to_ns(seconds)

    def sleep_until(self, monotonic_ns: int, stop: threading.Event | None = None) -> bool:
        if stop is not None and stop.is_set():
            return False
        with self._lock:
            self._mono = max(self._mono, monotonic_ns)
        return True


def _wait(remaining_s, stop: threading.Event | None) -> bool:
    """Sleep until `remaining_s()` is spent, in one wait (a set `stop` ends it at once) that
    is renewed only if the host woke early: a wake-up every 50 ms cost a sleeping thread more
    CPU than the work it waited for (docs/benchmarks.md, the recorder's own cost)."""
    while True:
        left = remaining_s()
        if stop is not None and stop.is_set():
            return False
        if left <= 0:
            return True
        if stop is None:
            time.sleep(left)
        elif stop.wait(left):
            return False
