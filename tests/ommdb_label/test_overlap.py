from ommdb_collect.log.layout import SessionId
from ommdb_label.overlap import pick_overlap
from protocols.cadence import CADENCE_NAMES
from protocols.conditions import CONDITIONS


def sessions(participants):
    return [
        SessionId(str(p), c, k) for p in participants for c in CONDITIONS for k in CADENCE_NAMES
    ]


def test_ten_percent_stratified_and_repeatable():
    all_sessions = sessions(range(100, 120))  # 240 sessions, 12 strata of 20
    chosen = pick_overlap(all_sessions, 0.1, seed=7)
    assert len(chosen) == 24
    strata = {}
    for s in chosen:
        parsed = SessionId.parse(s)
        strata[(parsed.condition, parsed.cadence)] = (
            strata.get((parsed.condition, parsed.cadence), 0) + 1
        )
    assert set(strata.values()) == {2} and len(strata) == 12
    assert pick_overlap(all_sessions, 0.1, seed=7) == chosen
    assert pick_overlap(all_sessions, 0.1, seed=8) != chosen


def test_at_least_one_and_ties_drawn_by_seed():
    few = sessions([101])  # 12 sessions, one per stratum
    assert len(pick_overlap(few[:3], 0.1, seed=0)) == 1
    picks = {tuple(pick_overlap(few, 0.25, seed=s)) for s in range(10)}
    assert all(len(p) == 3 for p in picks) and len(picks) > 1
    assert pick_overlap(few, 0.0, seed=0) == []
