"""The recorder keeps devices running when the disk is slow, and counts what it drops. On a
simulated clock, so every count below is exact whatever the host's load."""

import threading
from dataclasses import asdict

from devices.base import DeviceInfo, NoticeBoard, Sample
from devices.belt import BeltReading
from devices.pacing import Ticker
from devices.simulated_time import SimulatedClock
from ommdb_collect.log.reader import SessionLog
from ommdb_collect.log.records import EventRecord
from ommdb_collect.log.writer import SessionLogWriter
from ommdb_collect.recorder import Recorder


class FastBelt:
    name = "belt"
    nominal_rate_hz = 200.0

    def __init__(self, clock, fail_at=None):
        self.clock = clock
        self.notices = NoticeBoard()
        self.ticker = Ticker(clock, self.nominal_rate_hz)
        self.fail_at = fail_at

    def open(self):
        return DeviceInfo("test", "0")

    def read(self, stop):
        tick = self.ticker.wait(stop)
        if tick is None:
            return None
        if tick.index == self.fail_at:
            raise ZeroDivisionError("a bug in the driver")
        if tick.index % 50 == 0:
            self.notices.post("late", f"packet {tick.index} late", index=tick.index)
        return Sample(self.clock.realtime_ns(), BeltReading(float(tick.index)))

    def close(self):
        pass


class SlowDisk(SessionLogWriter):
    """Every write of a belt sample takes 20 ms, as on a stalled SD card: the writer waits on
    the session's clock meanwhile, and the device goes on."""

    def __init__(self, stream, clock):
        super().__init__(stream)
        self.clock = clock

    def write(self, topic, *args):
        if topic == "/belt/force":
            self.clock.sleep_until(self.clock.monotonic_ns() + 20_000_000)
        super().write(topic, *args)


class FullDisk(SessionLogWriter):
    def __init__(self, stream, fail_after):
        super().__init__(stream)
        self.fail_after = fail_after

    def write(self, *args):
        if self.message_count >= self.fail_after:
            raise OSError(28, "No space left on device")
        super().write(*args)


def test_a_slow_writer_drops_counted_samples_never_blocks_the_device(tmp_path):
    clock = SimulatedClock()
    path = tmp_path / "slow.mcap"
    with path.open("wb") as f:
        log = SlowDisk(f, clock)
        device = FastBelt(clock)
        recorder = Recorder(clock, log, [device], queue_size=8)
        recorder.start()
        clock.sleep_until(clock.monotonic_ns() + 1_000_000_000)
        recorder.stop()
        log.finish()
    stats = recorder.stats["belt"]
    assert device.ticker._next == 200  # the device kept its rate: 1 s at 200 Hz
    assert stats.received + stats.dropped == 200
    assert stats.dropped > 100  # 200 Hz in, at most 50 Hz out
    assert stats.received >= 50 + 8  # what the disk wrote, and the queue held at the stop
    with SessionLog(path) as read_back:
        belt = list(read_back.messages(["/belt/force"]))
        events = [
            asdict(EventRecord.from_payload(m.data)) for m in read_back.messages(["/session/event"])
        ]
    sequences = [m.sequence for m in belt]
    assert len(belt) == stats.received
    missing = set(range(stats.received + stats.dropped)) - set(sequences)
    assert len(missing) == stats.dropped  # every drop is a gap in the sequence
    # the value carries the device's own index: what was written is exactly the kept samples
    assert [int(m.data["force_n"]) for m in belt] == sequences
    reported = sum(e["fields"]["dropped"] for e in events if e["kind"] == "drop")
    assert reported == stats.dropped
    notes = [e for e in events if e["kind"] == "late"]
    assert notes and all(e["message"].startswith("belt: packet") for e in notes)


def test_a_failing_disk_stops_the_session_with_the_reason(tmp_path):
    clock = SimulatedClock()
    stop = threading.Event()
    with (tmp_path / "full.mcap").open("wb") as f:
        recorder = Recorder(
            clock, FullDisk(f, fail_after=100), [FastBelt(clock)], session_stop=stop
        )
        recorder.start()
        start = clock.monotonic_ns()
        assert not clock.sleep_until(start + 60_000_000_000, stop)  # told to stop
        # at the first write after 100: the writer woke at 128 queued (half of 256)
        assert clock.monotonic_ns() - start == 127 * 5_000_000
        recorder.stop()
    assert recorder.failure.startswith("error: writing the log failed (OSError")
    assert "No space left" in recorder.failure


def recorded_until_it_stops(path, make_device):
    """The recorder on one device, run until the session is told to stop."""
    clock = SimulatedClock()
    stop = threading.Event()
    with path.open("wb") as f:
        log = SessionLogWriter(f)
        recorder = Recorder(clock, log, [make_device(clock)], session_stop=stop)
        recorder.start()
        assert not clock.sleep_until(clock.monotonic_ns() + 60_000_000_000, stop)
        recorder.stop()
        log.finish()
    return recorder


def test_a_driver_bug_stops_the_session_instead_of_silencing_the_channel(tmp_path):
    path = tmp_path / "bug.mcap"
    recorder = recorded_until_it_stops(path, lambda clock: FastBelt(clock, fail_at=30))
    assert recorder.failure == "error: belt failed (ZeroDivisionError: a bug in the driver)"
    with SessionLog(path) as read_back:
        events = [
            asdict(EventRecord.from_payload(m.data)) for m in read_back.messages(["/session/event"])
        ]
        assert len(list(read_back.messages(["/belt/force"]))) == 30
    assert any(e["kind"] == "error" and "ZeroDivisionError" in e["message"] for e in events)


class Unloggable(FastBelt):
    """A driver bug of another kind: sample 20 is a value no log record is made from."""

    def read(self, stop):
        sample = super().read(stop)
        if sample is not None and sample.value.force_n == 20:
            return Sample(sample.taken_ns, "not a reading")
        return sample


def test_a_sample_the_log_cannot_hold_stops_the_session_naming_the_device(tmp_path):
    path = tmp_path / "unloggable.mcap"
    recorder = recorded_until_it_stops(path, Unloggable)
    assert recorder.failure == (
        "error: belt handed over a sample the log cannot hold (KeyError: <class 'str'>)"
    )
    with SessionLog(path) as read_back:
        forces = [m.data["force_n"] for m in read_back.messages(["/belt/force"])]
        events = [EventRecord.from_payload(m.data) for m in read_back.messages(["/session/event"])]
    # the writer went on: every other sample, before and after, is in the log
    received = recorder.stats["belt"].received
    assert received > 25 and forces == [float(i) for i in range(received) if i != 20]
    errors = [e.message for e in events if e.kind == "error"]
    assert errors == [
        "belt handed over a sample the log cannot hold (KeyError: <class 'str'>); "
        "each such sample is left out"
    ]


def test_a_filling_queue_wakes_the_writer_before_the_flush_is_due(tmp_path):
    """The writer writes once a flush (1 s) unless a queue is half full: 200 Hz into a queue
    of 64 fills it in 0.32 s, and nothing may be dropped for waiting."""
    clock = SimulatedClock()
    synced = []
    path = tmp_path / "filling.mcap"
    with path.open("wb") as f:
        log = SessionLogWriter(f, sync=lambda stream: synced.append(clock.monotonic_ns()))
        recorder = Recorder(clock, log, [FastBelt(clock)], queue_size=64)
        start = clock.monotonic_ns()
        recorder.start()
        clock.sleep_until(start + 1_500_000_000)
        recorder.stop()
        log.finish()
    stats = recorder.stats["belt"]
    assert stats.dropped == 0 and stats.received == 300  # 1.5 s at 200 Hz
    # one flush a whole second, then stop's and finish's: the early wakes flush nothing
    assert [t - start for t in synced] == [1_000_000_000, 1_500_000_000, 1_500_000_000]
    with SessionLog(path) as read_back:
        assert len(list(read_back.messages(["/belt/force"]))) == stats.received


def test_the_writer_lets_device_threads_run_every_few_messages(tmp_path, monkeypatch):
    import ommdb_collect.recorder as recorder_module

    yields = []
    real_sleep = recorder_module.time.sleep
    monkeypatch.setattr(recorder_module.time, "sleep", lambda s: (yields.append(s), real_sleep(s)))
    clock = SimulatedClock()
    with (tmp_path / "yields.mcap").open("wb") as f:
        log = SessionLogWriter(f)
        recorder = Recorder(clock, log, [FastBelt(clock)])
        recorder.start()
        clock.sleep_until(clock.monotonic_ns() + 500_000_000)  # 100 samples, none written
        recorder.stop()
        log.finish()
    assert recorder.stats["belt"].received == 100
    assert yields.count(0) == 100 // recorder_module.YIELD_EVERY  # one pass, at the stop
