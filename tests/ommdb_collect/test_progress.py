"""The live view: rates over the last 2 s, the age of the last sample, stalls, the clock's
offset and the belt strip above the cued phases, at 80 columns."""

import threading

from rich.console import Console

from devices.belt import BeltReading
from devices.clock import NS_PER_S, ManualClock
from devices.fake.motor import FakeBodyMotor
from devices.fake.speaker import FakeSpeaker
from ommdb_collect.clock_sync import SimulatedTracking
from ommdb_collect.live_estimate import EstimateStats
from ommdb_collect.log.records import EstimateRecord
from ommdb_collect.progress import LiveView, progress_view
from ommdb_collect.recorder import DeviceStats, Recorder
from protocols.cadence import Phase, parse_cadence
from protocols.conditions import parse_condition
from protocols.runner import Cue, ProtocolRunner, ProtocolSettings, RunnerState


class Seen:
    """What the view reads of a recorder: its stats and the cues it was sent."""

    def __init__(self, now_ns: int) -> None:
        camera = DeviceStats("camera", 30, dropped=0)
        belt = DeviceStats("belt", 20, dropped=3)
        belt.keep_history(20)
        tracking = DeviceStats("tracking", 0.2)
        tracking.keep_history(20)
        for i in range(300):  # the camera: 10 s at 30 Hz, then silent for the last 1.5 s
            t = now_ns - round(11.5 * NS_PER_S) + i * NS_PER_S // 30
            camera.received, camera.last_ns = camera.received + 1, t
            camera.recent.append(t)
        for i in range(400):  # the belt: 20 s at 20 Hz up to now, a triangle wave
            t = now_ns - 20 * NS_PER_S + (i + 1) * NS_PER_S // 20
            belt.received, belt.last_ns = belt.received + 1, t
            belt.recent.append(t)
            belt.history.append((t, BeltReading(5 + abs((i % 80) - 40) / 10)))
        tracking.history.append((now_ns, SimulatedTracking(ManualClock()).sample()))
        camera.stalls = 1
        self.stats = {"camera": camera, "belt": belt, "tracking": tracking}
        self.latest = lambda device: Recorder.latest(self, device)
        self.cues = [
            Cue(k, k // 4, phase, 0, now_ns - (16 - 4 * k) * NS_PER_S, 4.0)
            for k, phase in enumerate(
                [Phase.INHALE, Phase.TOP_HOLD, Phase.EXHALE, Phase.BOTTOM_HOLD]
            )
        ]


def test_the_live_view_shows_what_the_operator_needs_at_80_columns():
    clock = ManualClock()
    settings = ProtocolSettings(parse_condition("breathing-lap"), parse_cadence("4444"), 90.0)
    runner = ProtocolRunner(
        clock, settings, FakeSpeaker(clock), FakeBodyMotor(clock), None, threading.Event()
    )
    runner.state = RunnerState("top-hold", 2, clock.monotonic_ns())
    clock.advance(36.5)
    console = Console(record=True, width=80)
    console.print(progress_view(clock, runner, Seen(clock.realtime_ns())))
    text = console.export_text()
    lines = text.splitlines()
    assert max(len(line) for line in lines) <= 80
    assert "breathing-lap" in text and "4444" in text and "top-hold" in text
    assert "cycle 3" in text and "53.5 s left" in text
    camera = next(line for line in lines if line.startswith("camera"))
    assert camera.split()[1:] == ["300", "7.0", "30", "1.5", "s!", "0", "1"]  # stale: red
    belt = next(line for line in lines if line.split()[:1] == ["belt"] and "N" not in line)
    assert belt.split()[1:] == ["400", "20.0", "20", "0.0", "s", "3", "0"]
    assert "clock: offset" in text and "ms to fake-laptop.local" in text
    strip = next(line for line in lines if line.startswith("belt") and "N" in line)
    cues = next(line for line in lines if line.startswith("cue"))
    assert len(strip.split("N ", 1)[1]) == 60 and any(b in strip for b in "▁▂▇█")
    marks = cues.split("N ", 1)[1]
    assert marks.strip().startswith("i") and "e" in marks and "_" in marks
    assert marks.endswith(" ")  # after the last cue's 4 s there is no cue


def test_the_m_key_logs_an_operator_mark_and_the_terminal_is_restored():
    import os
    import termios
    import time

    from ommdb_collect.operator_keys import OperatorMarks

    controller, terminal = os.openpty()
    before = termios.tcgetattr(terminal)
    posted = []
    marks = OperatorMarks(
        lambda kind, msg, **f: posted.append((kind, msg, f)), lambda: 12.34, terminal
    )
    marks.start()
    os.write(controller, b"xm")
    deadline = time.monotonic() + 5
    while not posted and time.monotonic() < deadline:
        time.sleep(0.01)
    marks.stop()
    assert posted == [
        ("mark", "operator mark 1 at 12.3 s", {"number": 1, "note": "pressed m in the live view"})
    ]
    assert termios.tcgetattr(terminal) == before
    os.close(controller)
    os.close(terminal)


def live_view(stopping: bool) -> tuple[ManualClock, ProtocolRunner, LiveView]:
    clock = ManualClock()
    settings = ProtocolSettings(parse_condition("breathing-lap"), parse_cadence("4444"), 90.0)
    runner = ProtocolRunner(
        clock, settings, FakeSpeaker(clock), FakeBodyMotor(clock), None, threading.Event()
    )
    seen = Seen(clock.realtime_ns())
    seen.stopping = stopping  # True: the recorder is stopping (a Ctrl+C mid-cadence)
    return clock, runner, LiveView(clock, runner, seen)


def test_the_view_freezes_at_the_end_chime_so_stopping_devices_do_not_turn_red():
    clock, runner, view = live_view(stopping=False)

    def shown() -> tuple[str, str]:
        """The whole picture, and the belt's age column."""
        console = Console(record=True, width=80)
        console.print(view())
        text = console.export_text()
        belt = next(ln for ln in text.splitlines() if ln.split()[:1] == ["belt"] and "N" not in ln)
        return text, " ".join(belt.split()[4:6])

    runner.state = RunnerState("exhale", 21, clock.monotonic_ns())
    assert shown()[1] == "0.0 s"
    clock.advance(1.5)
    assert shown()[1] == "1.5 s!"  # while running, each picture is drawn afresh
    runner.state = RunnerState("finished", -1, clock.monotonic_ns())
    at_end, age = shown()
    clock.advance(3.0)  # the devices stop one by one; nothing new is drawn
    assert shown() == (at_end, age) and "finished" in at_end and age == "1.5 s!"


def test_the_view_freezes_when_the_recording_stops_early():
    clock, _runner, view = live_view(stopping=True)
    first = view()
    clock.advance(5.0)
    assert view() is first


class Estimating:
    """What the view reads of a live estimate: its stats, 20 s of estimates at 10 Hz."""

    def __init__(self, now_ns: int, outage: str | None = None) -> None:
        self.stats = EstimateStats(estimates=200, dropped=0, outage=outage)
        for i in range(200):
            phase = ("inhale", "hold", "exhale", "hold")[(i // 40) % 4]
            self.stats.history.append((now_ns - 20 * NS_PER_S + (i + 1) * NS_PER_S // 10, phase))
        probabilities = {"inhale": 0.1, "hold": 0.8, "exhale": 0.1}
        self.stats.last = EstimateRecord("hold", probabilities, 4.2, 38.0)


def test_the_live_estimate_shows_under_the_belt_with_its_latency():
    clock = ManualClock()
    settings = ProtocolSettings(parse_condition("breathing-lap"), parse_cadence("4444"), 90.0)
    runner = ProtocolRunner(clock, settings, FakeSpeaker(clock), None, None, threading.Event())
    now = clock.realtime_ns()
    console = Console(record=True, width=80)
    console.print(progress_view(clock, runner, Seen(now), Estimating(now)))
    lines = console.export_text().splitlines()
    assert max(len(line) for line in lines) <= 80
    strip = next(line for line in lines if line.startswith("estimate "))
    belt = next(line for line in lines if line.startswith("belt") and "N" in line)
    assert len(strip) == len(belt)  # column for column under the belt's 20 s
    marks = strip[13:]
    assert marks.startswith("i") and "-" in marks and "e" in marks
    info = next(line for line in lines if line.startswith("estimate:"))
    assert "hold (0.80), 4.2 ms, 38 ms after the frame; 200 estimates, 0 dropped" in info
    console = Console(record=True, width=80)
    console.print(progress_view(clock, runner, Seen(now), Estimating(now, "killed by SIGKILL")))
    assert "estimator: stopped (killed by SIGKILL)" in console.export_text()
    waiting = Estimating(now)
    waiting.stats.last = None
    waiting.stats.history.clear()
    console = Console(record=True, width=80)
    console.print(progress_view(clock, runner, Seen(now), waiting))
    text = console.export_text()
    assert "estimator: no estimate yet" in text
    assert next(line for line in text.splitlines() if line.startswith("estimate ")).strip() == (
        "estimate"
    )  # a blank strip, not a stale one
