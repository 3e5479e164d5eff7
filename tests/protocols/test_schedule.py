import itertools

import pytest

from protocols.cadence import PHASE_ORDER, Phase, parse_cadence
from protocols.conditions import CONDITIONS, Placement, parse_condition
from protocols.schedule import build_schedule


def test_box_breathing_fills_90_s_with_a_cut_last_phase():
    schedule = build_schedule(parse_cadence("4444"), 90.0)
    assert len(schedule) == 23  # 22.5 phases of 4 s
    assert [p.phase for p in schedule[:4]] == list(PHASE_ORDER)
    assert [p.start_s for p in schedule] == [4.0 * i for i in range(23)]
    assert schedule[-1].phase is Phase.EXHALE and schedule[-1].cycle == 5
    assert schedule[-1].duration_s == pytest.approx(2.0)
    assert schedule[-1].end_s == pytest.approx(90.0)
    assert [p.index for p in schedule] == list(range(23))


def test_323_with_brief_hold_makes_ten_whole_cycles():
    schedule = build_schedule(parse_cadence("323"), 90.0)
    assert len(schedule) == 40
    assert {p.cycle for p in schedule} == set(range(10))
    assert [p.duration_s for p in schedule[:4]] == [3.0, 2.0, 3.0, 1.0]
    assert sum(p.duration_s for p in schedule) == pytest.approx(90.0)


def test_535_and_a_configurable_brief_hold():
    cadence = parse_cadence("535", brief_hold_s=2.0)
    assert cadence.cycle_s == 15.0
    schedule = build_schedule(cadence, 90.0)
    assert len(schedule) == 24 and schedule[-1].end_s == pytest.approx(90.0)
    # phases are contiguous: each starts where the previous ended
    assert all(a.end_s == pytest.approx(b.start_s) for a, b in itertools.pairwise(schedule))


def test_a_sliver_at_the_end_is_not_cued():
    schedule = build_schedule(parse_cadence("4444"), 16.3)
    assert len(schedule) == 4 and schedule[-1].end_s == 16.0


@pytest.mark.parametrize("bad", [0, -1, float("nan"), float("inf")])
def test_bad_duration(bad):
    with pytest.raises(ValueError, match="duration"):
        build_schedule(parse_cadence("4444"), bad)


def test_names_and_errors_list_the_valid_values():
    assert parse_condition("breathing-lap").robot_breathing
    assert parse_condition("not-breathing-table").placement is Placement.TABLE
    assert len(CONDITIONS) == 4
    with pytest.raises(ValueError, match="valid: not-breathing-table, not-breathing-lap"):
        parse_condition("breathing-sofa")
    with pytest.raises(ValueError, match="valid: 323, 4444, 535"):
        parse_cadence("444")
