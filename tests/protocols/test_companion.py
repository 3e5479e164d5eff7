"""The companion body follows the smoothed estimate: a course must win two estimates in a
row, an unsure estimate holds, moves go at the cadence's speed within rest and full travel,
and nothing moves outside the cadence."""

from __future__ import annotations

import pytest

from devices.base import DeviceError
from protocols.companion import FASTEST_MOVE_S, STOP_S, CompanionBody, CompanionSettings
from protocols.runner import BODY_TRAVEL_MM

INHALE = {"inhale": 0.9, "hold": 0.05, "exhale": 0.05}
EXHALE = {"inhale": 0.05, "hold": 0.05, "exhale": 0.9}
UNSURE = {"inhale": 0.4, "hold": 0.3, "exhale": 0.3}


class Body:
    """The motor as the runner sees it: moves asked for, and where it is."""

    def __init__(self, fail: bool = False) -> None:
        self.moves: list[tuple[float, float]] = []
        self.at_mm = 0.0
        self.fail = fail

    def move_to_mm(self, position_mm: float, duration_s: float) -> None:
        if self.fail:
            raise DeviceError("motor: no status packet")
        self.moves.append((position_mm, duration_s))


class Events:
    def __init__(self) -> None:
        self.events: list[tuple[str, str, dict]] = []

    def cue(self, cue) -> None:
        raise AssertionError("the companion sends no cues")

    def event(self, kind: str, message: str, **fields) -> None:
        self.events.append((kind, message, fields))


def companion(inhale_s: float = 4.0, fail: bool = False) -> tuple[CompanionBody, Body, Events]:
    body, events = Body(fail), Events()
    c = CompanionBody(body, CompanionSettings(inhale_s), lambda: body.at_mm, events)
    c.start()
    return c, body, events


def test_a_course_moves_the_body_once_it_wins_two_estimates_in_a_row():
    c, body, _ = companion()
    c.follow(INHALE)
    assert body.moves == []
    c.follow(INHALE)
    c.follow(INHALE)
    assert body.moves == [(BODY_TRAVEL_MM, 4.0)]  # a whole travel at the cadence's inhale


def test_one_stray_estimate_does_not_turn_the_body():
    c, body, _ = companion()
    for probabilities in (INHALE, INHALE, EXHALE, INHALE, INHALE):
        c.follow(probabilities)
    assert [goal for goal, _ in body.moves] == [BODY_TRAVEL_MM]


def test_from_part_way_a_move_takes_the_time_of_what_is_left():
    c, body, _ = companion()
    c.follow(INHALE)
    c.follow(INHALE)
    body.at_mm = 8.5
    for _ in range(4):  # the smoothed mean needs a few estimates to turn
        c.follow(EXHALE)
    assert body.moves[-1] == (0.0, pytest.approx(2.0))


def test_an_unsure_estimate_holds_the_body_where_it_is():
    c, body, _ = companion()
    c.follow(INHALE)
    c.follow(INHALE)
    body.at_mm = 6.0
    for _ in range(6):
        c.follow(UNSURE)
    assert body.moves[-1] == (6.0, STOP_S) and c.course == "hold"


def test_no_move_is_faster_than_the_fastest_cued_one_or_outside_the_travel():
    c, body, _ = companion(inhale_s=1.0)  # a cadence faster than any of the study's
    speed = BODY_TRAVEL_MM / FASTEST_MOVE_S
    for _ in range(2):
        c.follow(INHALE)
    assert body.moves[-1] == (BODY_TRAVEL_MM, pytest.approx(BODY_TRAVEL_MM / speed))
    body.at_mm = 40.0  # a reading past the travel (a miscalibrated servo, say)
    for _ in range(6):
        c.follow(UNSURE)
    assert body.moves[-1] == (BODY_TRAVEL_MM, STOP_S)  # held within the travel, not at 40
    for _ in range(6):
        c.follow(EXHALE)
    assert body.moves[-1] == (0.0, pytest.approx(BODY_TRAVEL_MM / speed))  # from 17, not 40


def test_nothing_moves_before_the_cadence_or_after_it():
    c, body, _ = companion()
    c.stop()
    for _ in range(4):
        c.follow(INHALE)
    assert body.moves == []
    c.start()
    for _ in range(4):  # the smoothed mean turns from inhale to exhale
        c.follow(EXHALE)
    assert body.moves == [(0.0, STOP_S)]  # at rest already: a stop where it is
    c.stop()
    for _ in range(4):
        c.follow(INHALE)
    assert len(body.moves) == 1


def test_a_missed_move_is_an_event_the_verdict_counts():
    c, _, events = companion(fail=True)
    c.follow(INHALE)
    c.follow(INHALE)
    kind, message, fields = events.events[0]
    assert kind == "dropout" and fields == {"device": "motor", "missed": "move"}
    assert "no status packet" in message
