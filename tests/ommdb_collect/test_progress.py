import threading

from rich.console import Console

from devices.clock import ManualClock
from devices.fake.motor import FakeBodyMotor
from devices.fake.speaker import FakeSpeaker
from ommdb_collect.progress import progress_view
from ommdb_collect.recorder import DeviceStats
from protocols.cadence import parse_cadence
from protocols.conditions import parse_condition
from protocols.runner import ProtocolRunner, ProtocolSettings, RunnerState


class Stats:
    def __init__(self):
        self.stats = {
            "camera": DeviceStats("camera", 30, 301, 0, first_ns=0, last_ns=10**10),
            "belt": DeviceStats("belt", 20, 150, 3, first_ns=0, last_ns=10**10),
        }


def test_progress_shows_phase_time_left_rates_and_drops():
    clock = ManualClock()
    settings = ProtocolSettings(parse_condition("breathing-lap"), parse_cadence("4444"), 90.0)
    runner = ProtocolRunner(
        clock, settings, FakeSpeaker(clock), FakeBodyMotor(clock), None, threading.Event()
    )
    runner.state = RunnerState("top-hold", 2, clock.monotonic_ns())
    clock.advance(36.5)
    console = Console(record=True, width=100)
    console.print(progress_view(clock, runner, Stats()))
    text = console.export_text()
    assert "breathing-lap" in text and "4444" in text and "top-hold" in text
    assert "cycle 3" in text and "53.5 s left" in text
    camera = next(line for line in text.splitlines() if line.startswith("camera"))
    assert camera.split()[1:] == ["301", "30.0", "30", "0", "0"]
    belt = next(line for line in text.splitlines() if line.startswith("belt"))
    assert belt.split()[1:] == ["150", "14.9", "20", "3", "0"]
