"""Belt sample times on a simulated link: the driver's arrival-based stamps against the
previous scheme (start + i x period from when `start()` returned, re-anchored only after
more than 0.6 s of silence), on the same packets in the same run.

The link: 1-40 ms of random latency per packet, sample 0 taken 50 ms after `start()`
returns, and 0.3 s of packets lost 15 s in. Errors are against the fake belt's true sample
times, after the first 2 s.

.venv/bin/python bench/bench_belt_timing.py
"""

from __future__ import annotations

import sys
import threading
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the fake godirect in tests/

from devices.belt import PERIOD_NS, GoDirectBelt
from devices.clock import ManualClock
from tests.devices.fakes.godirect import FakeGdxRb, FakeGoDirectLibrary

STOP = threading.Event()
MS = 1_000_000
PACKETS = 1200  # 60 s


def link(seed: int) -> tuple[ManualClock, FakeGdxRb]:
    latency = np.random.default_rng(seed).uniform(0.001, 0.040, PACKETS + 100)
    clock = ManualClock()
    device = FakeGdxRb(
        clock, latency_s=lambda j: latency[j], first_sample_s=0.05, drop=set(range(300, 306))
    )
    return clock, device


def index_of(force_n: float) -> int:
    return round((force_n - 5.0) / 0.01)


def driver_errors(seed: int) -> np.ndarray:
    clock, device = link(seed)
    belt = GoDirectBelt(clock, library=FakeGoDirectLibrary([device]))
    belt.open()
    samples = [belt.read(STOP) for _ in range(PACKETS - 10)]
    truth = np.array([device.true_realtime_ns(0, index_of(s.value.force_n)) for s in samples])
    return errors_after_2_s(np.array([s.taken_ns for s in samples]), truth)


def previous_scheme_errors(seed: int) -> np.ndarray:
    """The scheme before arrival stamps, replayed on the same packets."""
    clock, device = link(seed)
    device.open()
    device.enable_sensors([1])
    device.start(period=50)
    start = clock.realtime_ns()
    index, stamps, truth = 0, [], []
    while len(stamps) < PACKETS - 10:
        asked = clock.monotonic_ns()
        device.read()
        fresh = clock.monotonic_ns() - asked >= PERIOD_NS // 2
        values = list(device.sensor.values)
        device.sensor.clear()
        lag = clock.realtime_ns() - (start + (index + len(values) - 1) * PERIOD_NS)
        if fresh and lag > 600 * MS:
            index += lag // PERIOD_NS
        for v in values:
            stamps.append(start + index * PERIOD_NS)
            truth.append(device.true_realtime_ns(0, index_of(v)))
            index += 1
    return errors_after_2_s(np.array(stamps), np.array(truth))


def errors_after_2_s(stamps: np.ndarray, truth: np.ndarray) -> np.ndarray:
    later = truth >= truth[0] + 2000 * MS
    return np.abs(stamps - truth)[later] / MS


def line(name: str, e: np.ndarray) -> str:
    return (
        f"{name:<34} median {np.median(e):7.2f} ms  p99 {np.percentile(e, 99):7.2f} ms  "
        f"max {e.max():7.2f} ms  ({len(e)} samples)"
    )


def main() -> None:
    now = np.concatenate([driver_errors(s) for s in range(5)])
    before = np.concatenate([previous_scheme_errors(s) for s in range(5)])
    print("belt stamp error after the first 2 s, 5 links x 60 s:")
    print(line("arrival envelope (the driver)", now))
    print(line("start + i x period (previous)", before))
    print(f"ratio of max errors: {before.max() / now.max():.0f}x")


if __name__ == "__main__":
    main()
