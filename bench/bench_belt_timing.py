"""Belt sample times on a simulated link: the driver's fitted line (offset and drift, issue 23)
against the previous round's method (the lower envelope of arrival - i x period over 10 s, no
drift term), and the one before it (start + i x period from when `start()` returned,
re-anchored only after more than 0.6 s of silence), on the same packets in the same run.

Two links, 5 seeds x 60 s each, errors against the fake belt's true sample times after the
first 2 s:
- `steady`: 1-40 ms of random latency per packet, sample 0 taken 50 ms after `start()`
  returns, and 0.3 s of packets lost 15 s in; the belt's clock exact.
- `drifting`: the same latency, 5% of packets lost at random, and the belt's clock off by
  +2000 or -2000 ppm (seeds alternate), issue 23's case.
It also counts false losses: samples the driver said were lost beyond the ones that were.

.venv/bin/python bench/bench_belt_timing.py
"""

from __future__ import annotations

import sys
import threading
from collections import deque
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the fake godirect in tests/

from devices.belt import PERIOD_NS, GoDirectBelt
from devices.clock import ManualClock
from devices.fake.vendor.godirect import FakeGdxRb, FakeGoDirectLibrary

STOP = threading.Event()
MS = 1_000_000
PACKETS = 1200  # 60 s


class EnvelopeClock:
    """The previous round's `ArrivalClock`, kept here as the baseline: the lowest offset of the
    last 10 s, with no drift term."""

    def __init__(self, period_ns: int, window_s: float = 10.0) -> None:
        self.period_ns, self.window_ns = period_ns, round(window_s * 1e9)
        self._envelope: deque[tuple[int, int]] = deque()

    def reset(self) -> None:
        self._envelope.clear()

    @property
    def anchored(self) -> bool:
        return bool(self._envelope)

    def lag_ns(self, arrival_ns: int, last_index: int) -> int:
        return arrival_ns - self.stamp(last_index)

    def observe(self, arrival_ns: int, last_index: int) -> None:
        offset = arrival_ns - last_index * self.period_ns
        while self._envelope and self._envelope[-1][1] >= offset:
            self._envelope.pop()
        self._envelope.append((arrival_ns, offset))
        while self._envelope[0][0] < arrival_ns - self.window_ns:
            self._envelope.popleft()

    def stamp(self, index: int) -> int:
        return self._envelope[0][1] + index * self.period_ns


def link(kind: str, seed: int) -> tuple[ManualClock, FakeGdxRb]:
    rng = np.random.default_rng(seed)
    latency = rng.uniform(0.001, 0.040, PACKETS + 100)
    clock = ManualClock()
    if kind == "steady":
        drop, drift = set(range(300, 306)), 0.0
    else:
        drop = {int(i) for i in np.flatnonzero(rng.random(PACKETS + 100) < 0.05) if i > 0}
        drift = 2000.0 if seed % 2 == 0 else -2000.0
    device = FakeGdxRb(
        clock,
        latency_s=lambda j: latency[j],
        first_sample_s=0.05,
        drop=drop,
        drift_ppm=drift,
    )
    return clock, device


def index_of(force_n: float) -> int:
    return round((force_n - 5.0) / 0.01)


def driver_errors(kind: str, seed: int, envelope: bool) -> tuple[np.ndarray, int]:
    """(errors after 2 s in ms, samples falsely reported lost)."""
    clock, device = link(kind, seed)
    belt = GoDirectBelt(clock, library=FakeGoDirectLibrary([device]))
    if envelope:
        belt._timing = EnvelopeClock(PERIOD_NS)
    belt.open()
    samples = [belt.read(STOP) for _ in range(PACKETS - 100)]
    indices = [index_of(s.value.force_n) for s in samples]
    truth = np.array([device.true_realtime_ns(0, i) for i in indices])
    truly_lost = indices[-1] + 1 - len(indices)
    return errors_after_2_s(np.array([s.taken_ns for s in samples]), truth), (
        belt.missing - truly_lost
    )


def previous_scheme_errors(seed: int) -> np.ndarray:
    """The scheme before arrival stamps, replayed on the same packets."""
    clock, device = link("steady", seed)
    device.open()
    device.enable_sensors([1])
    device.start(period=50)
    start = clock.realtime_ns()
    index, stamps, truth = 0, [], []
    while len(stamps) < PACKETS - 100:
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


def line(name: str, e: np.ndarray, false_lost: int | None = None) -> str:
    lost = "" if false_lost is None else f"  false losses {false_lost}"
    return (
        f"  {name:<36} median {np.median(e):6.2f} ms  p99 {np.percentile(e, 99):6.2f} ms  "
        f"max {e.max():6.2f} ms  ({len(e)} samples){lost}"
    )


def method(kind: str, envelope: bool) -> tuple[np.ndarray, int]:
    runs = [driver_errors(kind, seed, envelope) for seed in range(5)]
    return np.concatenate([e for e, _ in runs]), sum(f for _, f in runs)


def main() -> None:
    print("belt stamp error after the first 2 s, 5 links x 60 s each:")
    for kind in ("steady", "drifting"):
        print(f"{kind}:")
        fitted, fitted_lost = method(kind, envelope=False)
        envelope, envelope_lost = method(kind, envelope=True)
        print(line("fitted line (the driver)", fitted, fitted_lost))
        print(line("lower envelope, 10 s (previous)", envelope, envelope_lost))
        if kind == "steady":
            print(line("start + i x period (the one before)", previous_scheme_errors(0)))
        print(
            f"  p99 ratio, previous over the driver: "
            f"{np.percentile(envelope, 99) / np.percentile(fitted, 99):.1f}x"
        )


if __name__ == "__main__":
    main()
