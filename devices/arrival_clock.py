"""Sample times for a device that sends none: the respiration belt.

The belt measures every `period` on its own clock and sends packets that arrive after a link
latency that varies (USB: about 1 ms; more under load). The arrival of the packet whose last
value is sample i, minus i x period, is the time of sample 0 plus that packet's latency, plus
how far the belt's clock has drifted from the host's by then: a crystal off by 2000 ppm
gains 20 ms every 10 s. So the offsets lie above a line, offset(i) = a + b i, with the link's
latency as the height above it; the line is the belt's clock as the host sees it.

The line is fitted as one-way delay measurements are fitted for clock skew (Moon, Skelly and
Towsley, 1999): the line below every offset in the window that is highest at the window's
middle. It lies on an edge of the offsets' lower convex hull, so jitter above the line cannot
move it, where a least-squares fit (as LSL's) would be raised by the mean latency. Offsets
are kept as the lowest of each `BUCKET` samples, at most `WINDOW_S` of them.

Over a short span the link's jitter tilts the line as much as a real drift does (with 1-40 ms
of latency, the slope of 2 s of offsets is known to about +/-2500 ppm). So the slope is
nominal until the offsets span `FIT_AFTER_S`, then shrunk towards nominal by span^2 / (span^2
+ `SHRINK_S`^2), a prior that the crystal is right which the data outweighs within seconds,
and bounded by `MAX_DRIFT_PPM`. The constants were chosen on bench/bench_belt_timing.py's
links and checked on 20 others (docs/benchmarks.md).

Times are on the monotonic clock: a chrony step of the realtime clock does not move the fit
(the driver turns stamps into realtime when it hands them out). `lag_ns` says how much later
than the line predicts a packet came; the belt driver decides from it, and from the packet
after it, whether packets were lost and moves its index on.
"""

from __future__ import annotations

import itertools
from collections import deque

WINDOW_S = 30.0
BUCKET = 5  # samples whose lowest offset is kept: 0.25 s at 20 Hz
MAX_DRIFT_PPM = 5000  # a belt clock further off than this is not a drift but a fault
FIT_AFTER_S = 3.0
SHRINK_S = 2.0


class ArrivalClock:
    def __init__(self, period_ns: int, window_s: float = WINDOW_S) -> None:
        self.period_ns = period_ns
        self.buckets = max(2, round(window_s * 1e9 / period_ns / BUCKET))
        self.max_slope = period_ns * MAX_DRIFT_PPM / 1e6  # ns per sample
        self.fit_after = round(FIT_AFTER_S * 1e9 / period_ns)  # samples
        self.shrink = SHRINK_S * 1e9 / period_ns  # samples
        self._lowest: deque[tuple[int, int]] = deque()  # (index, offset), one per bucket
        self._line = (0, 0, 0.0)  # through (index, offset) with slope ns per sample

    def reset(self) -> None:
        """A new start (a reconnect): nothing of the old timing holds."""
        self._lowest.clear()

    @property
    def anchored(self) -> bool:
        return bool(self._lowest)

    def lag_ns(self, arrival_ns: int, last_index: int) -> int:
        """How much later than predicted a packet ending with sample `last_index` came."""
        return arrival_ns - self.stamp(last_index)

    def observe(self, arrival_ns: int, last_index: int) -> None:
        offset = arrival_ns - last_index * self.period_ns
        bucket = last_index // BUCKET
        if self._lowest and self._lowest[-1][0] // BUCKET == bucket:
            if offset >= self._lowest[-1][1]:
                return
            self._lowest.pop()
        self._lowest.append((last_index, offset))
        while self._lowest[0][0] // BUCKET <= bucket - self.buckets:
            self._lowest.popleft()
        self._line = self._fit()

    def stamp(self, index: int) -> int:
        """When sample `index` was taken, on the arrivals' clock."""
        x, y, slope = self._line
        return y + round(slope * (index - x)) + index * self.period_ns

    def _fit(self) -> tuple[int, int, float]:
        hull = _lower_hull(list(self._lowest))
        span = self._lowest[-1][0] - self._lowest[0][0]
        slope = 0.0
        if span >= self.fit_after:
            middle = sum(x for x, _ in self._lowest) / len(self._lowest)
            (x0, y0), (x1, y1) = next(e for e in itertools.pairwise(hull) if e[1][0] >= middle)
            slope = (y1 - y0) / (x1 - x0) * span**2 / (span**2 + self.shrink**2)
            slope = min(max(slope, -self.max_slope), self.max_slope)
        x, y = min(hull, key=lambda p: p[1] - slope * p[0])  # the line rests on this point
        return x, y, slope


def _lower_hull(points: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """The lower convex hull of points sorted by x (Andrew's monotone chain)."""
    hull: list[tuple[int, int]] = []
    for p in points:
        while len(hull) >= 2 and _cross(hull[-2], hull[-1], p) <= 0:
            hull.pop()
        hull.append(p)
    return hull


def _cross(o: tuple[int, int], a: tuple[int, int], b: tuple[int, int]) -> int:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
