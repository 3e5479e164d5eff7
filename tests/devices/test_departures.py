"""Fake participants who depart from the cue: each style changes what was breathed where and
as much as it says, the truth keeps it, and `ParticipantTraits.sample` draws a realistic mix."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from devices.simulation.departures import CATCH_UP_S, STYLES, Departures, off_cue
from devices.simulation.participant import ParticipantTraits, SimulatedParticipant
from ommdb_collect.fake_rig import breathing_instructions
from protocols.cadence import parse_cadence
from protocols.schedule import build_schedule

LAG_S = 0.4
GRID = np.arange(0, 90, 0.05)


def breathe(departures: Departures, cadence: str = "4444", seed: int = 3):
    """(cued phases, true phases, off-cue mask on GRID) of a person with no jitter, no cough."""
    schedule = build_schedule(parse_cadence(cadence), 90)
    traits = ParticipantTraits(lag_s=LAG_S, jitter_s=0.0, deviance_rate=0.0, departures=departures)
    person = SimulatedParticipant(traits, seed)
    person.begin(0, breathing_instructions(schedule))
    cued = [(p.phase.value, p.start_s) for p in schedule]
    truth = [(p.phase, p.start_ns / 1e9, p.end_ns / 1e9) for p in person.true_phases()]
    return cued, truth, off_cue(GRID, cued, truth, LAG_S)


def starts(truth, phase: str) -> np.ndarray:
    return np.array([s for p, s, _ in truth if p == phase])


def lengths(truth, phase: str) -> np.ndarray:
    return np.array([e - s for p, s, e in truth if p == phase])


def test_a_person_who_follows_is_on_the_cue_but_for_rounding():
    cued, truth, off = breathe(Departures())
    assert off.mean() < 0.01
    assert [p for p, *_ in truth] == [p for p, _ in cued]


def test_own_pace_breathes_a_4444_as_5353():
    """Each move a second longer, each hold a second shorter: off the cue for the first
    second of every hold, 2 of every 16 s."""
    cued, truth, off = breathe(Departures.of(own_pace=1.0))
    assert np.allclose(lengths(truth, "inhale")[:-1], 5.0)
    assert np.allclose(lengths(truth, "top-hold")[:-1], 3.0)
    assert off.mean() == pytest.approx(2 / 16, abs=0.01)
    hold_starts = [s + LAG_S for p, s in cued if p.endswith("hold")]
    in_first_second = np.zeros(len(GRID), bool)
    for s in hold_starts:
        in_first_second |= (s <= GRID) & (s + 1.0 > GRID)
    assert np.all(in_first_second[off])  # nowhere else


def test_drift_falls_behind_then_catches_up_at_an_inhale():
    cued, truth, off = breathe(Departures.of(drift=2.0))
    cue_inhales = np.array([s for p, s in cued if p == "inhale"]) + LAG_S
    late = starts(truth, "inhale") - cue_inhales[: len(starts(truth, "inhale"))]
    assert late.max() == pytest.approx(CATCH_UP_S, abs=0.6)  # 2 s/min for about a minute
    assert np.any(np.diff(late) < -1.5)  # caught up at once
    assert np.all(np.diff(late)[np.diff(late) > 0] == pytest.approx(2.0 * 16 / 60, abs=0.01))
    assert 0.15 < off.mean() < 0.4


def test_skipped_holds_move_early_and_wait_in_the_next_hold():
    cued, truth, off = breathe(Departures.of(skipped_holds=1.0))
    holds = lengths(truth, "top-hold").tolist() + lengths(truth, "bottom-hold").tolist()
    assert min(holds) < 1.2 and max(holds) > 6.0  # cut to under 30%, then waiting it out
    # no runaway: every move still starts within a hold's length of its cue
    for phase in ("inhale", "exhale"):
        cue = np.array([s for p, s in cued if p == phase]) + LAG_S
        assert np.all(np.abs(starts(truth, phase) - cue[: len(starts(truth, phase))]) <= 4.0)
    assert 0.3 < off.mean() < 0.6


def test_anticipation_moves_before_the_chime_after_the_first_cycle():
    cued, truth, _ = breathe(Departures.of(anticipation=0.6))
    cue_starts = np.array([s for _, s in cued])
    true_starts = np.array([s for _, s, _ in truth])
    assert np.allclose(true_starts[:4] - cue_starts[:4], LAG_S)
    assert np.allclose(true_starts[4:] - cue_starts[4:], -0.6)


def test_a_lost_count_breathes_at_the_resting_rate_without_holds_then_rejoins():
    traits_rate = ParticipantTraits().resting_rate_hz
    cued, truth, off = breathe(Departures.of(lost_count=1.0), seed=5)
    phases = [p for p, *_ in truth]
    # somewhere, three or more breaths in a row with no hold between them
    runs = "".join("m" if p in ("inhale", "exhale") else "h" for p in phases)
    assert "mmmmmm" in runs
    resting = [e - s for p, s, e in truth if p == "inhale" and e - s < 2.0]
    assert resting and np.allclose(resting, 0.4 / traits_rate, atol=0.01)
    # the stretch is where the truth is off the cue; rejoining at an inhale chime
    stretch = truth[runs.index("mmmmmm")][1]
    assert off[(stretch + 2 < GRID) & (stretch + 8 > GRID)].mean() > 0.5
    cue_inhales = {round(s + LAG_S, 6) for p, s in cued if p == "inhale"}
    after = [s for p, s, _ in truth if p == "inhale" and s > stretch + 8.0]
    assert round(after[0], 6) in cue_inhales or after[0] > 80


def test_half_breaths_stop_half_way_and_hold_at_half_depth():
    traits = ParticipantTraits(lag_s=LAG_S, jitter_s=0, deviance_rate=0, depth_sd=0.0)
    schedule = build_schedule(parse_cadence("4444"), 90)
    person = SimulatedParticipant(
        ParticipantTraits(**{**traits.__dict__, "departures": Departures.of(half_breaths=1.0)}),
        seed=3,
    )
    person.begin(0, breathing_instructions(schedule))
    inhales = [s for s in person.segments if s.phase == "inhale"]
    assert all(1.6 - 1e-9 <= s.end_s - s.start_s <= 2.4 + 1e-9 for s in inhales[:-1])
    assert all(s.level_to == pytest.approx(traits.depth / 2) for s in inhales)


@pytest.mark.parametrize("cadence", ["323", "4444", "535"])
def test_sample_draws_participants_off_the_cue_for_15_to_40_percent(cadence):
    shares = []
    for person in range(60):
        traits = ParticipantTraits.sample(np.random.default_rng(person), follows_cue=0.0)
        assert 1 <= len(traits.departures.styles) <= 2
        _, _, off = breathe(traits.departures, cadence, seed=person)
        shares.append(off.mean())
    inside = np.mean([(0.15 <= s <= 0.4) for s in shares])
    assert inside >= 0.6, sorted(np.round(shares, 2))
    assert 0.18 < np.median(shares) < 0.35


def test_follows_cue_is_the_share_who_follow_and_leaves_the_rest_of_the_person_alone():
    people = [
        ParticipantTraits.sample(np.random.default_rng(p), follows_cue=0.6) for p in range(300)
    ]
    following = np.mean([not t.departures.styles for t in people])
    assert following == pytest.approx(0.6, abs=0.07)
    for p in range(20):  # the departures draw apart: the traits and what follows are the same
        a, b = np.random.default_rng(p), np.random.default_rng(p)
        one, other = ParticipantTraits.sample(a), ParticipantTraits.sample(b, follows_cue=0.0)
        assert one.lag_s == other.lag_s and one.depth == other.depth
        assert a.random() == b.random()


def test_styles_are_named_and_checked():
    assert Departures.of(own_pace=1.0, lost_count=0.5).styles == ("own-pace", "lost-count")
    with pytest.raises(ValueError, match="off-cue styles"):
        Departures.sample(np.random.default_rng(0), ["sneezing"])
    assert set(STYLES) == {
        "own-pace",
        "drift",
        "skipped-holds",
        "anticipation",
        "lost-count",
        "half-breaths",
    }


NEXT = {
    "inhale": {"top-hold", "exhale"},
    "top-hold": {"exhale"},
    "exhale": {"bottom-hold", "inhale"},
    "bottom-hold": {"inhale"},
}


@pytest.mark.parametrize("style", STYLES)
@pytest.mark.parametrize("cadence", ["323", "535"])
def test_every_style_breathes_a_possible_sequence_with_no_gap(style, cadence):
    """Whatever the style, the truth is a breathing cycle (a hold may be skipped, never a
    move), each phase at least 0.3 s, one ending where the next begins."""
    _, truth, _ = breathe(Departures.of(**{style.replace("-", "_"): 1.0}), cadence)
    for (a, start, end), (b, next_start, _) in itertools.pairwise(truth):
        assert b in NEXT[a], (a, b, start)
        assert end == next_start and end - start >= 0.3 - 1e-9
