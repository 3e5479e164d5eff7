"""Edges of the recorder that the other tests left open: each test names, in a comment, the changed
line of ommdb_collect/recorder.py it catches (mutation testing, docs/mutation-testing.md). They
run on a simulated clock, so counts and durations are exact, except the few that need the
host's: a read that never returns, a disk that blocks the writer on the host."""

import threading
from dataclasses import asdict

import pytest

from devices.base import DeviceError, NoticeBoard, Sample
from devices.belt import BeltReading
from devices.clock import ScaledClock
from devices.simulated_time import SimulatedClock
from ommdb_collect.log.reader import SessionLog
from ommdb_collect.log.records import EventRecord
from ommdb_collect.log.writer import SessionLogWriter
from ommdb_collect.recorder import Recorder
from tests.ommdb_collect.test_recorder import FastBelt


def events_of(path):
    with SessionLog(path) as read_back:
        return [
            asdict(EventRecord.from_payload(m.data)) for m in read_back.messages(["/session/event"])
        ]


def record_for(path, clock, devices, seconds: float, **options) -> Recorder:
    """A recorder run for `seconds` of the clock's time into a finished log at `path`."""
    with path.open("wb") as f:
        log = SessionLogWriter(f)
        recorder = Recorder(clock, log, devices, **options)
        recorder.start()
        clock.sleep_until(clock.monotonic_ns() + round(seconds * 1e9))
        recorder.stop()
        log.finish()
    return recorder


def test_the_stats_span_from_the_first_sample_to_the_last(tmp_path):
    # recorder.py:218 `stats.first_ns or sample.taken_ns` -> `and`: first_ns stays None and
    # every rate of the end record is 0
    clock = SimulatedClock()
    path = tmp_path / "rate.mcap"
    recorder = record_for(path, clock, [FastBelt(clock)], seconds=5)
    stats = recorder.stats["belt"]
    with SessionLog(path) as read_back:
        times = [m.publish_time_ns for m in read_back.messages(["/belt/force"])]
    assert (stats.first_ns, stats.last_ns) == (times[0], times[-1])
    assert len(times) == 1000 and stats.rate_hz() == pytest.approx(200, rel=1e-9)


def test_notices_of_other_parts_are_logged_as_events(tmp_path):
    # recorder.py:283 `for n in board.drain()` -> `for n in []`: the speaker's notices (a late
    # chime, a missing sound) would never reach the log
    clock = SimulatedClock()
    speaker = NoticeBoard()
    speaker.post("late", "chime 3 late by 40 ms", index=3)
    path = tmp_path / "notices.mcap"
    record_for(path, clock, [FastBelt(clock)], other_notices=[("speaker", speaker)], seconds=2)
    assert {
        "kind": "late",
        "message": "speaker: chime 3 late by 40 ms",
        "fields": {"device": "speaker", "index": 3},
    } in events_of(path)


class Silent:
    """A device that sends nothing until it is stopped (a camera waiting for its first frame)."""

    name = "silent"
    nominal_rate_hz = 10.0

    def __init__(self, clock):
        self.clock = clock
        self.notices = NoticeBoard()

    def read(self, stop):
        self.clock.sleep_until(self.clock.monotonic_ns() + 3600 * 10**9, stop)
        return None


class CountedWake(threading.Event):
    """The writer's wake-up event, counting the passes of its loop (each begins with a look)."""

    looks = 0

    def is_set(self):
        self.looks += 1
        return super().is_set()


@pytest.mark.realtime
def test_an_idle_writer_waits_instead_of_spinning(tmp_path):
    # recorder.py, the writer's `self.clock.sleep_until(...)` removed: with nothing to write
    # the writer thread would loop without sleeping, a whole core of the Pi taken from the
    # devices. On the host's clock, since a spinning actor would hold simulated time still.
    clock = ScaledClock(speed=1)
    with (tmp_path / "idle.mcap").open("wb") as f:
        log = SessionLogWriter(f)
        recorder = Recorder(clock, log, [Silent(clock)])
        recorder._wake = wake = CountedWake()
        recorder.start()
        threading.Event().wait(0.5)  # no flush due yet: one pass, then a wait
        recorder.stop()
        log.finish()
    assert wake.looks <= 4  # the first pass, the stop's, and a spare for a late host


def test_by_default_the_recorder_syncs_once_a_second():
    # recorder.py:42 FLUSH_INTERVAL_S 1.0 -> 0.0: `collect run` uses the default, and a sync
    # on every pass of the writer would wear the robot's SD card and stall it

    from devices.fake.motor import FakeBodyMotor

    clock = SimulatedClock()
    synced: list[int] = []
    with open("/dev/null", "wb") as f:
        log = SessionLogWriter(f, sync=lambda stream: synced.append(clock.monotonic_ns()))
        recorder = Recorder(clock, log, [FakeBodyMotor(clock)])
        start = clock.monotonic_ns()
        recorder.start()
        clock.sleep_until(start + 5_000_000_000)
        recorder.stop()
    # a sync each second, then the stop's, which falls at the same instant as the 5th
    assert [t - start for t in synced] == [k * 10**9 for k in (1, 2, 3, 4, 5, 5)]


class PausingBelt(FastBelt):
    """The belt at 200 Hz that sends nothing for ticks 100 to 219 (0.6 s)."""

    def read(self, stop):
        while True:
            tick = self.ticker.wait(stop)
            if tick is None:
                return None
            if not 100 <= tick.index < 220:
                return Sample(self.clock.realtime_ns(), BeltReading(float(tick.index)))


def test_a_short_stall_is_counted_with_its_own_length(tmp_path):
    # recorder.py:60 `longest_stall_s = 0.0` -> 1.0 (the end record would say 1 s for a 0.6 s
    # stall), :237 the message's seconds (`/ 1e9` -> `+`, `*`), :241 the event's duration_s
    # (`/` -> `//`: 0 s; rounded to 3 places -> 2 or 4)
    clock = SimulatedClock()
    path = tmp_path / "pause.mcap"
    recorder = record_for(path, clock, [PausingBelt(clock)], seconds=2.5)
    stats = recorder.stats["belt"]
    assert stats.stalls == 1
    assert stats.longest_stall_s == pytest.approx(0.605)  # from tick 99 to tick 220
    [stall] = [e for e in events_of(path) if e["kind"] == "stall"]
    assert stall["fields"]["duration_s"] == round(stats.longest_stall_s, 3)
    assert stall["message"] == f"belt: no samples for {stats.longest_stall_s:.2f} s"


def test_a_stream_silent_until_the_stop_is_a_stall(tmp_path):
    # recorder.py:173 the stop's `for stats in self.stats.values()` -> `for stats in []`: a
    # device that never delivered (or went quiet before the end) must still count as stalled
    clock = SimulatedClock()
    path = tmp_path / "silent.mcap"
    recorder = record_for(path, clock, [Silent(clock), FastBelt(clock)], seconds=2)
    assert recorder.stats["silent"].stalls == 1 and recorder.stats["belt"].stalls == 0
    stalls = [e for e in events_of(path) if e["kind"] == "stall"]
    assert [e["fields"]["device"] for e in stalls] == ["silent"]
    assert stalls[0]["fields"]["duration_s"] == 2.0  # from its reader's start to the stop


class Hung:
    """A read that ignores the stop request (a hung USB device) until the test lets it go."""

    name = "hung"
    nominal_rate_hz = 10.0

    def __init__(self):
        self.notices = NoticeBoard()
        self.release = threading.Event()

    def read(self, stop):
        self.release.wait()
        return None


@pytest.mark.realtime
def test_a_reader_that_will_not_stop_is_reported_and_does_not_hold_the_process(
    tmp_path, monkeypatch
):
    # recorder.py:169 the stop's `for t in self._readers` -> `for t in []` (no join, no
    # warning); :126 `daemon=True` -> False (the hung thread would keep `collect` from exiting)
    monkeypatch.setattr("ommdb_collect.recorder.JOIN_TIMEOUT_S", 0.2)
    clock = ScaledClock(speed=10)
    hung = Hung()
    path = tmp_path / "hung.mcap"
    try:
        with path.open("wb") as f:
            log = SessionLogWriter(f)
            recorder = Recorder(clock, log, [hung])
            recorder.start()
            recorder.stop()
            log.finish()
        assert [t.daemon for t in recorder._readers] == [True]
    finally:
        hung.release.set()
    warnings = [e["message"] for e in events_of(path) if e["kind"] == "warning"]
    assert warnings == ["read-hung did not stop within 0.2 s"]


class Unplugged:
    """A belt whose cable is out: every read fails with a DeviceError."""

    name = "belt"
    nominal_rate_hz = 200.0

    def __init__(self):
        self.notices = NoticeBoard()

    def read(self, stop):
        raise DeviceError("belt: no data (cable out?)")


def test_a_failing_device_is_retried_every_half_second_not_in_a_tight_loop(tmp_path):
    # recorder.py:190 `monotonic_ns() + seconds_to_ns(RETRY_AFTER_S)` -> `/`: the retry time
    # is long past, so a pulled cable floods the log with dropouts and takes a core
    clock = SimulatedClock()
    path = tmp_path / "unplugged.mcap"
    recorder = record_for(path, clock, [Unplugged()], seconds=2)
    assert recorder.stats["belt"].errors == 4  # at 0, 0.5, 1 and 1.5 s; the stop at 2 s
    dropouts = [e for e in events_of(path) if e["kind"] == "dropout"]
    assert len(dropouts) == recorder.stats["belt"].errors


class Buggy:
    """A driver with a bug: every read raises."""

    name = "belt"
    nominal_rate_hz = 200.0

    def __init__(self):
        self.notices = NoticeBoard()
        self.reads = 0

    def read(self, stop):
        self.reads += 1
        raise ZeroDivisionError("a bug in the driver")


def test_a_driver_bug_ends_the_reading_of_that_device(tmp_path):
    # recorder.py:197 `break` -> `continue`: the broken driver would be called again and again
    # until the session has stopped, an error event each time
    clock = SimulatedClock()
    stop = threading.Event()
    device = Buggy()
    path = tmp_path / "bug.mcap"
    with path.open("wb") as f:
        log = SessionLogWriter(f)
        recorder = Recorder(clock, log, [device], session_stop=stop)
        recorder.start()
        assert not clock.sleep_until(clock.monotonic_ns() + 60 * 10**9, stop)
        clock.sleep_until(clock.monotonic_ns() + 2 * 10**9)  # the main thread acts later
        recorder.stop()
        log.finish()
    assert device.reads == 1
    assert [e["kind"] for e in events_of(path)].count("error") == 1


def test_a_session_without_drops_logs_no_drop_events(tmp_path):
    # recorder.py:289 `if new > 0` -> `>= 0`: a "0 samples dropped" event every flush
    clock = SimulatedClock()
    path = tmp_path / "nodrops.mcap"
    recorder = record_for(path, clock, [FastBelt(clock)], seconds=3)  # 3 flushes and the last
    assert recorder.stats["belt"].dropped == 0
    assert [e for e in events_of(path) if e["kind"] == "drop"] == []


class GatedDisk(SessionLogWriter):
    """The first belt sample's write blocks until the test opens the gate."""

    def __init__(self, stream):
        super().__init__(stream)
        self.blocked, self.gate = threading.Event(), threading.Event()

    def write(self, topic, *args):
        if topic == "/belt/force" and not self.gate.is_set():
            self.blocked.set()
            self.gate.wait(5.0)
        super().write(topic, *args)


class ThreeSamples:
    """Three samples, the second once the writer is stuck on the first, then the end."""

    name = "belt"
    nominal_rate_hz = 200.0

    def __init__(self, clock, disk):
        self.clock, self.disk, self.notices, self.n = clock, disk, NoticeBoard(), 0

    def read(self, stop):
        self.n += 1
        if self.n == 2:
            assert self.disk.blocked.wait(5.0)
        if self.n > 3:
            return None
        return Sample(self.clock.realtime_ns(), BeltReading(float(self.n)))


@pytest.mark.realtime
def test_a_single_dropped_sample_is_reported(tmp_path):
    # recorder.py:289 `if new > 0` -> `> 1`: one drop would never be reported
    clock = ScaledClock(speed=1)
    path = tmp_path / "onedrop.mcap"
    with path.open("wb") as f:
        disk = GatedDisk(f)
        device = ThreeSamples(clock, disk)
        recorder = Recorder(clock, disk, [device], queue_size=1)
        recorder.start()
        deadline = threading.Event()
        while device.n <= 3 and not deadline.wait(0.01):
            pass  # the reader has put sample 2 in the queue and dropped sample 3
        disk.gate.set()
        recorder.stop()
        disk.finish()
    assert recorder.stats["belt"].dropped == 1
    drops = [e for e in events_of(path) if e["kind"] == "drop"]
    assert [e["fields"]["dropped"] for e in drops] == [1]


class Heavy(FastBelt):
    name = "camera"
    bytes_per_sample = 50_000


class Edge(FastBelt):
    name = "edge"
    bytes_per_sample = 1000


def test_light_devices_keep_20_s_of_readings_for_the_live_view_heavy_ones_only_the_last():
    # recorder.py:112 `for d in self.devices` -> `[]`, :113 `<= HEAVY_BYTES` -> `==`, `<`, `>`,
    # :70 `nominal_rate_hz * seconds` -> `+`, `-` (the strip would show 1 s, not 20)
    clock = ScaledClock(speed=1)
    with open("/dev/null", "wb") as f:
        recorder = Recorder(
            clock, SessionLogWriter(f), [FastBelt(clock), Heavy(clock), Edge(clock)]
        )
    assert recorder.stats["belt"].history.maxlen == 200 * 20
    assert recorder.stats["edge"].history.maxlen == 200 * 20  # 1000 bytes is still light
    assert recorder.stats["camera"].history.maxlen == 1


def test_events_are_numbered_from_0_without_gaps(tmp_path):
    # recorder.py:120 `{CUE: 0, EVENT: 0}` -> `EVENT: 1`, :144 `+= 1` -> `+= 2`: a gap in a
    # channel's sequence is how a drop shows, and events are never dropped
    clock = SimulatedClock()
    path = tmp_path / "events.mcap"
    with path.open("wb") as f:
        log = SessionLogWriter(f)
        recorder = Recorder(clock, log, [FastBelt(clock)])
        for k in range(3):
            recorder.event("warning", f"warning {k}")
        recorder.start()
        clock.sleep_until(clock.monotonic_ns() + 2 * 10**9)
        recorder.stop()
        log.finish()
    with SessionLog(path) as read_back:
        sequences = [m.sequence for m in read_back.messages(["/session/event"])]
    assert len(sequences) == 3 + 8  # the warnings, and the belt's "late" every 50 ticks
    assert sequences == list(range(len(sequences)))
