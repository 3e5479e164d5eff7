"""All streams on one 10 Hz grid (DESIGN.md 8, paper 3.2.3): from the latest stream start to
the earliest stream end, each value the latest sample at or before the grid time (as-of),
with the sample's age so users can see staleness. Vectorised with searchsorted."""

from __future__ import annotations

from typing import Protocol

import numpy as np

STEP_NS = 100_000_000  # 10 Hz


class Series(Protocol):
    """A non-empty stream with non-decreasing times, as `log.session.Stream` is."""

    name: str
    times_ns: np.ndarray
    values: np.ndarray


def common_grid(streams: list[Series], step_ns: int = STEP_NS) -> np.ndarray:
    """Grid times (ns) from the latest first sample to the earliest last sample, inclusive."""
    start = max(int(s.times_ns[0]) for s in streams)
    stop = min(int(s.times_ns[-1]) for s in streams)
    if stop < start:
        return np.empty(0, dtype=np.int64)
    return np.arange(start, stop + 1, step_ns, dtype=np.int64)


def asof(stream: Series, grid_ns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(values at the grid, age in ns of each value); the grid must lie inside the stream."""
    index = np.searchsorted(stream.times_ns, grid_ns, side="right") - 1
    if len(index) and index[0] < 0:
        raise ValueError(f"stream {stream.name} starts after the grid")
    return stream.values[index], grid_ns - stream.times_ns[index]
