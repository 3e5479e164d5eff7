"""Benchmarks of the labeling and release paths; figures and ratios against baselines run here.

.venv/bin/python bench/bench_label.py
"""

from __future__ import annotations

import bisect
import time

import numpy as np

from ommdb_collect.log.session import Stream
from ommdb_label.agreement import discretise, pair_agreement
from ommdb_label.release.resample import asof, common_grid
from ommdb_label.segmenter import segment


def session_streams(rng: np.random.Generator) -> list[Stream]:
    streams = []
    for name, rate in (("belt", 20), ("imu", 24), ("motor", 21), ("camera", 30)):
        n = int(rate * 95)
        times = np.cumsum(rng.exponential(1e9 / rate, n).astype(np.int64) + 1)
        streams.append(Stream(name, "robot", ("a", "b", "c"), times, rng.normal(size=(n, 3))))
    return streams


def loop_asof(stream: Stream, grid: np.ndarray) -> list:
    times = stream.times_ns.tolist()
    return [stream.values[bisect.bisect_right(times, t) - 1] for t in grid.tolist()]


def study_asof(stream: Stream, grid: np.ndarray) -> list:
    """The study's approach: for every grid time, scan the stream's rows from the start."""
    times = stream.times_ns.tolist()
    out = []
    for t in grid.tolist():
        i = 0
        while i + 1 < len(times) and times[i + 1] <= t:
            i += 1
        out.append(stream.values[i])
    return out


def timed(fn, repeat: int) -> float:
    start = time.perf_counter()
    for _ in range(repeat):
        fn()
    return (time.perf_counter() - start) / repeat


def bench_resample() -> None:
    streams = session_streams(np.random.default_rng(0))
    grid = common_grid(streams)
    vector = timed(lambda: [asof(s, grid) for s in streams], 50)
    loop = timed(lambda: [loop_asof(s, grid) for s in streams], 5)
    study = timed(lambda: [study_asof(s, grid) for s in streams], 1)
    ours = [asof(s, grid)[0] for s in streams]
    assert all(
        np.array_equal(np.array(study_asof(s, grid)), v) for s, v in zip(streams, ours, strict=True)
    ), "the resampler's values differ from the study's"
    print(f"resample: one session, 4 streams onto {len(grid)} grid points")
    print(f"resample: the study's scan from the start  {study * 1e3:8.2f} ms (baseline)")
    print(f"resample: loop over grid points (bisect) {loop * 1e3:8.2f} ms (baseline)")
    ratio = loop / vector
    print(f"resample: vectorised searchsorted        {vector * 1e3:8.2f} ms  ratio {ratio:5.0f}x")
    print(f"resample: against the study's scan, ratio {study / vector:6.0f}x, values identical")
    print(f"resample: 280 sessions (paper 3.4) at that speed: {280 * vector:.2f} s")


def bench_labels() -> None:
    t = np.arange(0, 95, 0.05)
    force = 5 - 3 * np.cos(2 * np.pi * t / 16) + np.random.default_rng(1).normal(0, 0.02, len(t))
    cue = (t // 4 % 4).astype(int)  # 4444
    seg = timed(lambda: segment(t, force, cue), 5)
    regions = segment(t, force, cue)
    shifted = [type(r)(r.start_s + 0.1, r.end_s + 0.1, r.label) for r in regions]
    agree = timed(lambda: pair_agreement("s", ("a", "b"), t, regions, shifted), 50)
    disc = timed(lambda: discretise(t, regions), 50)
    print(f"labels: segmenter, one 95 s belt curve ({len(t)} samples): {seg * 1e3:.2f} ms")
    print(f"labels: discretise {len(regions)} regions: {disc * 1e3:.3f} ms")
    print(f"labels: pair agreement of two annotators: {agree * 1e3:.2f} ms")


if __name__ == "__main__":
    bench_resample()
    bench_labels()
