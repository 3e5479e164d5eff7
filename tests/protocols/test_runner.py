import threading

import pytest

from devices.base import DeviceError, DeviceRefused
from devices.clock import NS_PER_S, ManualClock
from devices.fake.motor import FakeBodyMotor
from devices.fake.speaker import FakeSpeaker
from protocols.cadence import Phase, parse_cadence
from protocols.conditions import parse_condition
from protocols.runner import ProtocolRunner, ProtocolSettings, placement_instruction
from protocols.schedule import build_schedule


class Sink:
    def __init__(self):
        self.cues, self.events = [], []

    def cue(self, cue):
        self.cues.append(cue)

    def event(self, kind, message, **fields):
        self.events.append((kind, message, fields))


def make(condition="breathing-table", cadence="4444", duration=90.0, stop=None):
    clock = ManualClock()
    settings = ProtocolSettings(parse_condition(condition), parse_cadence(cadence), duration)
    speaker, motor, sink = FakeSpeaker(clock), FakeBodyMotor(clock), Sink()
    runner = ProtocolRunner(clock, settings, speaker, motor, sink, stop or threading.Event())
    return clock, runner, speaker, motor, sink


def test_cues_follow_the_schedule_on_time():
    clock, runner, speaker, _motor, sink = make()
    begin = clock.realtime_ns()
    outcome = runner.run()
    assert outcome.completed
    t0 = begin + 3 * NS_PER_S  # after three countdown beats
    assert outcome.cadence_start_ns == t0
    planned = build_schedule(parse_cadence("4444"), 90.0)
    assert [(c.phase, c.cycle) for c in sink.cues] == [(p.phase, p.cycle) for p in planned]
    for cue, p in zip(sink.cues, planned, strict=False):
        assert cue.planned_start_ns == t0 + round(p.start_s * NS_PER_S)
        assert cue.actual_start_ns == cue.planned_start_ns  # the manual clock is never late
        assert cue.planned_duration_s == p.duration_s
    names = [p.name for p in speaker.played]
    assert names[:3] == ["countdown"] * 3
    assert names[3:-1] == [f"phase:{p.phase.value}" for p in planned]
    assert names[-1] == "end"
    assert speaker.played[-1].realtime_ns == t0 + 90 * NS_PER_S
    assert [k for k, _, _ in sink.events] == ["countdown"] * 3 + ["end"]


def test_body_expands_over_inhale_and_contracts_over_exhale():
    _clock, runner, _speaker, motor, sink = make(cadence="535")
    runner.run()
    rest, expanded = motor.calibration.ticks(0), motor.calibration.ticks(17.0)
    moves = motor.moves[1:-1]  # first and last: to rest around the session
    breathing = [c for c in sink.cues if c.phase in (Phase.INHALE, Phase.EXHALE)]
    assert len(moves) == len(breathing)
    for move, cue in zip(moves, breathing, strict=False):
        assert move.to_ticks == (expanded if cue.phase is Phase.INHALE else rest)
        assert move.total_ms == round(cue.planned_duration_s * 1000)
    assert motor.moves[-1].to_ticks == rest


def test_a_body_move_that_fails_is_an_event_and_the_session_goes_on():
    _clock, runner, speaker, motor, sink = make(cadence="535")
    moved = motor.move_to_mm
    calls = []

    def failing_every_third(position_mm, duration_s):
        calls.append(position_mm)
        if len(calls) % 3 == 0:
            raise DeviceError("motor: write of 2848 to 116 failed (SerialException: gone)")
        moved(position_mm, duration_s)

    motor.move_to_mm = failing_every_third
    assert runner.run().completed
    missed = [(m, f) for k, m, f in sink.events if k == "dropout"]
    assert len(missed) == len(calls) // 3 == 5
    assert missed[0] == (
        "body move missed: motor: write of 2848 to 116 failed (SerialException: gone)",
        {"device": "motor", "missed": "move"},
    )
    assert len(sink.cues) == len(runner.schedule) and speaker.played  # every chime played


def test_not_breathing_conditions_leave_the_body_alone():
    _clock, runner, _speaker, motor, _sink = make(condition="not-breathing-lap")
    runner.run()
    assert motor.moves == []


def test_stop_ends_the_run_and_returns_the_body_to_rest():
    stop = threading.Event()
    _clock, runner, _speaker, motor, sink = make(stop=stop)

    class StopAfter(Sink):
        def cue(self, cue):
            super().cue(cue)
            if cue.index == 5:
                stop.set()

    runner.sink = sink = StopAfter()
    outcome = runner.run()
    assert not outcome.completed
    assert len(sink.cues) == 6
    assert motor.moves[-1].to_ticks == motor.calibration.rest_ticks


@pytest.mark.parametrize(
    ("condition", "words"),
    [("breathing-lap", ["lap", "hands"]), ("not-breathing-table", ["table"])],
)
def test_placement_prompt(condition, words):
    text = placement_instruction(parse_condition(condition))
    assert all(w in text for w in words)
    if condition.startswith("not"):
        assert "hands" not in text


def test_a_move_the_servo_settings_refuse_still_ends_the_session_at_once():
    """A goal past the position limits is the rig profile's error: every inhale would be
    missed, so the first one ends the run with the one line that names the setting."""
    _clock, runner, _speaker, motor, sink = make(cadence="535")
    moved = motor.move_to_mm

    def refusing_the_top(position_mm, duration_s):
        if position_mm > 0:
            raise DeviceRefused("motor: goal 3408 ticks (17 mm) is outside the limits 0-3000")
        moved(position_mm, duration_s)

    motor.move_to_mm = refusing_the_top
    with pytest.raises(DeviceRefused, match="outside the limits"):
        runner.run()
    assert sink.cues == [] and motor.moves[-1].to_ticks == motor.calibration.ticks(0)  # rest


def test_a_companion_condition_plays_the_cues_but_leaves_the_body_to_the_companion():
    _clock, runner, speaker, motor, sink = make(condition="companion-lap", duration=20.0)
    order = []
    runner.on_cadence_start = lambda *_: order.append(("start", len(motor.moves)))
    runner.on_cadence_end = lambda: order.append(("end", len(motor.moves)))
    assert runner.run().completed
    assert len(sink.cues) > 4 and sum(p.name.startswith("phase:") for p in speaker.played) > 4
    rest = motor.calibration.ticks(0)
    assert [m.to_ticks for m in motor.moves] == [rest, rest]  # the rest moves around it only
    assert order == [("start", 1), ("end", 1)]  # the companion stops before the last rest move
