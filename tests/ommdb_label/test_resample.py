import numpy as np
import pytest

from ommdb_collect.log.session import Stream as SessionStream
from ommdb_label.release.resample import STEP_NS, asof, common_grid


def Stream(name, times, values):
    values = np.asarray(values, dtype=float)
    return SessionStream(name, "robot", ("v",), np.asarray(times), values.reshape(len(times), -1))


def brute_force(times, values, t):
    """The latest sample at or before t, by looking at every sample."""
    best = None
    for i, ti in enumerate(times):
        if ti <= t and (best is None or ti >= times[best]):
            best = i
    return values[best], t - times[best]


@pytest.mark.parametrize("seed", range(6))
def test_asof_equals_a_brute_force_lookup_on_irregular_streams(seed):
    rng = np.random.default_rng(seed)
    streams = []
    for name, rate in (("belt", 20), ("imu", 24), ("motor", 21), ("camera", 30)):
        n = int(rate * 30 * rng.uniform(0.8, 1.0))
        gaps = rng.exponential(1e9 / rate, n).astype(np.int64) + 1
        times = np.cumsum(gaps) + rng.integers(0, 2e9)
        if seed % 2:
            times[rng.integers(1, n, 5)] = times[rng.integers(1, n, 5) - 1]  # repeated stamps
            times = np.sort(times)
        streams.append(Stream(name, times, rng.normal(size=(n, 2))))
    grid = common_grid(streams)
    assert grid[0] == max(s.times_ns[0] for s in streams)
    assert grid[-1] <= min(s.times_ns[-1] for s in streams) < grid[-1] + STEP_NS
    assert set(np.diff(grid)) == {STEP_NS}
    for s in streams:
        values, age = asof(s, grid)
        for k in rng.choice(len(grid), 40, replace=False):
            want, want_age = brute_force(s.times_ns, s.values, grid[k])
            assert np.array_equal(values[k], want) and age[k] == want_age


def test_grid_edges_and_a_stream_that_starts_late():
    a = Stream("a", np.array([0, 100_000_000, 250_000_000]), np.array([1.0, 2.0, 3.0]))
    b = Stream("b", np.array([50_000_000, 400_000_000]), np.array([7.0, 8.0]))
    grid = common_grid([a, b])
    assert list(grid) == [50_000_000, 150_000_000, 250_000_000]
    values, age = asof(a, grid)
    assert list(values[:, 0]) == [1.0, 2.0, 3.0] and list(age) == [50_000_000, 50_000_000, 0]
    assert len(common_grid([a, Stream("late", np.array([300_000_000]), np.array([0.0]))])) == 0
    with pytest.raises(ValueError, match="starts after the grid"):
        asof(Stream("late", np.array([300_000_000]), np.array([0.0])), grid)
