"""The ablations' inputs, value by value: the flow late by whole rows, another session's flow
of the same condition, and a part of the inputs taken out (ommdb_model/ablation.py). Their
scores on the fake study are measured, not tested (docs/reference-model.md)."""

from __future__ import annotations

import zlib

import numpy as np
import pytest

from ommdb_model.ablation import shifted_flow, swapped_flow, without
from ommdb_model.errors import ModelInputError
from ommdb_model.features import Inputs


def session(name: str, condition: str, n: int = 12) -> Inputs:
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    return Inputs(
        name,
        rng.normal(size=(n, 2, 3, 4)).astype(np.float32),
        rng.normal(size=(n, 6)).astype(np.float32),
        rng.random((n, 2)).astype(np.float32),
        rng.integers(0, 3, n),
        rng.integers(0, 3, n),
        condition,
    )


@pytest.mark.parametrize("rows", [1, 3, 10])
def test_the_flow_comes_rows_late_and_nothing_else_moves(rows):
    s = session("Pa_breathing-lap_4444", "breathing-lap")
    late = shifted_flow(s, rows)
    for i in range(len(s.flow)):
        expected = s.flow[i - rows] if i >= rows else np.zeros_like(s.flow[0])
        assert (late.flow[i] == expected).all(), i
    assert late.imu is s.imu and late.motor is s.motor and late.labels is s.labels
    assert late.session == s.session and late.condition == s.condition


def test_a_shift_past_the_end_leaves_no_motion():
    s = session("Pa_breathing-lap_4444", "breathing-lap", n=5)
    assert (shifted_flow(s, 7).flow == 0).all() and (shifted_flow(s, 5).flow == 0).all()


def test_each_session_gets_the_next_other_participants_flow_of_its_condition():
    a1 = session("Pa_breathing-lap_323", "breathing-lap", 12)
    a2 = session("Pa_breathing-lap_4444", "breathing-lap", 12)
    b = session("Pb_breathing-lap_535", "breathing-lap", 8)  # shorter: padded
    c = session("Pc_breathing-lap_323", "breathing-lap", 20)  # longer: cut
    table = session("Pa_breathing-table_323", "breathing-table")
    other_table = session("Pa_breathing-table_535", "breathing-table")
    pool = [c, table, a2, b, a1, other_table]
    got = {s.session: s for s in swapped_flow([a1, a2, b, c, table], pool)}
    assert (got[a1.session].flow[:8] == b.flow).all()  # the next name of another participant
    assert (got[a1.session].flow[8:] == 0).all()
    assert (got[a2.session].flow[:8] == b.flow).all() and (got[a2.session].flow[8:] == 0).all()
    assert (got[b.session].flow == c.flow[:8]).all()
    assert (got[c.session].flow[:12] == a1.flow).all()  # no later name: the first
    assert (got[c.session].flow[12:] == 0).all()
    assert (got[table.session].flow == other_table.flow).all()  # only its own participant's
    for s in (a1, a2, b, c, table):
        assert (got[s.session].labels == s.labels).all() and got[s.session].imu is s.imu


def test_a_session_alone_in_its_condition_is_refused_in_one_line():
    lone = session("Pa_not-breathing-lap_323", "not-breathing-lap")
    with pytest.raises(ModelInputError) as e:
        swapped_flow([lone], [lone, session("Pb_breathing-lap_323", "breathing-lap")])
    assert str(e.value) == (
        "Pa_not-breathing-lap_323: the release has no other not-breathing-lap session to swap "
        "its camera with; give a release with two"
    )


def test_without_zeroes_only_its_part():
    s = session("Pa_breathing-lap_323", "breathing-lap")
    blind = without(s, "camera")
    assert (blind.flow == 0).all() and blind.flow.shape == s.flow.shape
    assert (blind.imu == s.imu).all() and (blind.motor == s.motor).all()
    still = without(s, "imu-motor")
    assert (still.imu == 0).all() and (still.motor == 0).all() and (still.flow == s.flow).all()
