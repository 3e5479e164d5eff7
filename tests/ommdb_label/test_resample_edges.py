"""Edges of the 10 Hz grid and the as-of resampler that the other tests left open: each test names,
in a comment, the changed line of ommdb_label/release/resample.py it catches (mutation testing,
docs/mutation-testing.md)."""

import numpy as np
import pytest

from ommdb_label.release.resample import STEP_NS, asof, common_grid
from tests.ommdb_label.test_resample import Stream


def test_streams_that_meet_at_one_instant_share_one_grid_time():
    # resample.py:26 `stop < start` -> `stop == start` / `stop <= start`
    a = Stream("a", np.array([0, 100_000_000]), np.array([1.0, 2.0]))
    b = Stream("b", np.array([100_000_000, 300_000_000]), np.array([7.0, 8.0]))
    assert list(common_grid([a, b])) == [100_000_000]


def test_the_grid_ends_at_the_earliest_last_sample_not_a_nanosecond_after():
    # resample.py:28 `stop + 1` -> `stop + 2`: a grid time 1 ns past a stream's last sample
    a = Stream("a", np.array([0, 2 * STEP_NS - 1]), np.array([1.0, 2.0]))
    b = Stream("b", np.array([0, 5 * STEP_NS]), np.array([7.0, 8.0]))
    assert list(common_grid([a, b])) == [0, STEP_NS]


def test_a_stream_starting_between_the_first_two_grid_times_is_refused():
    # resample.py:34 `index[0] < 0` -> `index[1] < 0` / `index[-1] < 0`: only the first grid
    # time precedes the stream, which would silently take the stream's *last* sample (index -1)
    grid = np.array([0, STEP_NS, 2 * STEP_NS])
    late = Stream("late", np.array([STEP_NS // 2, 3 * STEP_NS]), np.array([1.0, 9.0]))
    with pytest.raises(ValueError, match="late starts after the grid"):
        asof(late, grid)
