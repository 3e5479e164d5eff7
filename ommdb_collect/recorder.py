"""The recorder: one reader thread per device, a bounded queue each, one writer thread.

A reader only stamps each sample's arrival, queues it and keeps what the live view shows (the
count, the last sample times, the light devices' recent readings); the writer encodes and
writes the queued samples in one batch a flush (about a second), or sooner when a queue is
half full, and does everything else a sample needs there: stall checks and the devices'
notices. Work done in short bursts after every wake-up cost this VM 5-10 times what the same
work costs in a batch (docs/benchmarks.md, the recorder's own cost). The writer lets the
device threads run every few messages, so a driver never waits long to stamp a sample.

A slow disk fills the queues instead of stalling a device; what a full queue drops is counted,
shows as a gap in the channel's `sequence`, and is reported as a session event every flush.
Cues, events, tracking and the live estimates never pass a bounded queue: they are few and
must not be lost (the estimate has its own bounded queue before it, `live_estimate`).

A stream whose samples are further apart than twice its period (at least 0.5 s) has
**stalled**: a `stall` event gives the gap's start and end, and the end record counts them.
Gaps are measured between sample times, not arrival times, so a reader that wakes late does
not count as a stall of the data; the writer finds them as it writes the samples, so a
stall is known within a flush of its end. After every flush, `space_check` may stop the
session before the disk is full.

Threads (docs/architecture.md): a `DeviceStats`'s reading fields are written only by its
device's reader thread, its stall fields only by the writer; any thread may read them,
possibly a sample stale. The log writer is used only by the writer thread until `stop()`
has joined it; `failure` is set once, under a lock, by whichever thread fails first. The
threads are spawned and joined by the session's clock, so on a `SimulatedClock` they take
part in simulated time; the writer sleeps on the clock, so a `ManualClock`, which moves only
when told, cannot drive a recorder.
"""

from __future__ import annotations

import queue
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from devices.base import DeviceError, NoticeBoard, Sample, SensorDevice
from devices.clock import Clock, seconds_to_ns
from ommdb_collect.log.rates import mean_rate_hz
from ommdb_collect.log.records import CueRecord, EstimateRecord, EventRecord, time_json
from ommdb_collect.log.topics import CUE, ESTIMATE, EVENT
from ommdb_collect.log.writer import SessionLogWriter
from ommdb_collect.samples import cue_record, to_record
from protocols.runner import Cue

QUEUE_SIZE = 256
STALL_FLOOR_NS = 500_000_000
RECENT_S = 2.0  # the live view's rate window
HISTORY_S = 20.0  # readings kept for the live view's strip (light devices only)
HEAVY_BYTES = 1000  # a device whose samples are bigger keeps only their times
FLUSH_INTERVAL_S = 1.0
RETRY_AFTER_S = 0.5
JOIN_TIMEOUT_S = 3.0
YIELD_EVERY = 16  # messages the writer encodes before it lets a device thread stamp a sample

Message = tuple[str, int, int, int, bytes]  # topic, sequence, log ns, publish ns, data
Queued = tuple[int, int, Sample]  # sequence, log ns, the sample as the device handed it over
Posted = CueRecord | EventRecord | EstimateRecord  # written as they come, never dropped


@dataclass
class DeviceStats:
    name: str
    nominal_rate_hz: float
    received: int = 0
    dropped: int = 0
    errors: int = 0
    first_ns: int | None = None
    last_ns: int | None = None
    checked_ns: int | None = None  # the last sample the writer has checked for a gap
    stalls: int = 0
    longest_stall_s: float = 0.0
    reading_since_ns: int | None = None  # when its reader began waiting for the first sample
    recent: deque[int] = field(default_factory=lambda: deque(maxlen=1))  # last sample times
    history: deque[tuple[int, Any]] = field(default_factory=lambda: deque(maxlen=1))

    def __post_init__(self) -> None:
        self.recent = deque(maxlen=max(4, round(self.nominal_rate_hz * RECENT_S) + 2))

    def keep_history(self, seconds: float) -> None:
        """Keep the readings (not only their times) of the last `seconds`, for the view."""
        self.history = deque(maxlen=max(4, round(self.nominal_rate_hz * seconds)))

    def recent_rate_hz(self, now_ns: int) -> float:
        """Samples per second over the last RECENT_S, by sample time: a stall shows at once."""
        start = now_ns - round(RECENT_S * 1e9)
        return sum(1 for t in list(self.recent) if t > start) / RECENT_S

    def age_s(self, now_ns: int) -> float | None:
        return None if self.last_ns is None else (now_ns - self.last_ns) / 1e9

    @property
    def stall_after_ns(self) -> int:
        return max(round(2e9 / self.nominal_rate_hz), STALL_FLOOR_NS)

    def rate_hz(self) -> float:
        return mean_rate_hz(self.received, self.first_ns, self.last_ns)


class Recorder:
    def __init__(
        self,
        clock: Clock,
        log: SessionLogWriter,
        devices: Sequence[SensorDevice],
        queue_size: int = QUEUE_SIZE,
        flush_interval_s: float = FLUSH_INTERVAL_S,
        session_stop: threading.Event | None = None,
        other_notices: Sequence[tuple[str, NoticeBoard]] = (),
        space_check: Callable[[], str | None] | None = None,
    ) -> None:
        self.clock = clock
        self.space_check = space_check
        self.started_ns = 0
        self.stopped_ns = 0
        self.session_stop = session_stop or threading.Event()
        # the devices' notices and those of other parts (the speaker's), drained every flush
        self._boards = [(d.name, d.notices) for d in devices] + list(other_notices)
        self._started = False
        self.failure: str | None = None
        self.log = log
        self.devices = list(devices)
        self.flush_interval_ns = seconds_to_ns(flush_interval_s)
        self.stats = {d.name: DeviceStats(d.name, d.nominal_rate_hz) for d in self.devices}
        for d in self.devices:
            if getattr(d, "bytes_per_sample", 0) <= HEAVY_BYTES:
                self.stats[d.name].keep_history(HISTORY_S)
        self.cues: list[Cue] = []  # as the runner sent them, for the live view
        # one reader appends, the writer pops: a deque needs no lock for that (the GIL orders it)
        self._queues: dict[str, deque[Queued]] = {d.name: deque() for d in self.devices}
        self._queue_size = queue_size
        self._wake_at = max(1, queue_size // 2)  # queued samples that wake the writer early
        self._unloggable_devices: set[str] = set()
        self._events: queue.SimpleQueue[Message] = queue.SimpleQueue()
        self._event_seq = {CUE: 0, EVENT: 0, ESTIMATE: 0}
        self._taps: dict[str, list[Callable[[Sample], None]]] = {}
        self._post_lock = threading.Lock()
        self._stop_readers = threading.Event()
        self._stop_writer = threading.Event()
        self._wake = threading.Event()
        self._readers: list[threading.Thread] = []
        self._writer: threading.Thread | None = None
        self._reported_drops: dict[str, int] = {d.name: 0 for d in self.devices}

    # -- the sink the protocol runner and the CLI talk to -------------------------------------
    def cue(self, cue: Cue) -> None:
        self.cues.append(cue)
        self._post(cue_record(cue), cue.actual_start_ns)

    def event(self, kind: str, message: str, **fields: Any) -> None:
        self._post(EventRecord(kind, message, fields), None)

    def publish(self, record: EstimateRecord, taken_ns: int) -> None:
        """A record made from the samples (the live estimate), never dropped."""
        self._post(record, taken_ns)

    def tap(self, device: str, offer: Callable[[Sample], None]) -> None:
        """Before `start()`: `offer` gets each sample the device's reader queues, on that
        thread, so it must only take a copy and return (`live_estimate`)."""
        self._taps.setdefault(device, []).append(offer)

    def _post(self, record: Posted, publish_ns: int | None) -> None:
        with self._post_lock:  # number, time and queue order agree
            now = self.clock.realtime_ns()
            seq = self._event_seq[record.topic]
            self._event_seq[record.topic] += 1
            data = record.encode(publish_ns or now)
            self._events.put((record.topic, seq, now, publish_ns or now, data))

    def _fail(self, reason: str) -> None:
        """A fault the session cannot survive: record why (the first one) and stop."""
        with self._post_lock:
            if self.failure is None:
                self.failure = reason
        self.session_stop.set()

    def latest(self, device: str) -> Any | None:
        """The device's last reading (light devices; a heavy one's last sample), or None."""
        stats = self.stats.get(device)
        return stats.history[-1][1] if stats is not None and stats.history else None

    @property
    def threads(self) -> list[threading.Thread]:
        """The readers and the writer once started, for benchmarks that take their CPU."""
        return [*self._readers, *([self._writer] if self._writer else [])]

    @property
    def stopping(self) -> bool:
        """True from the moment `stop()` is called: no reading is taken after it."""
        return self._stop_readers.is_set()

    # -- lifecycle ------------------------------------------------------------------------------
    def start(self) -> None:
        self._started = True
        self.started_ns = self.clock.realtime_ns()
        self._writer = self.clock.spawn(self._write_loop, "writer")
        self._readers = [
            self.clock.spawn(lambda d=d: self._read_loop(d), f"read-{d.name}") for d in self.devices
        ]

    def stop(self) -> None:
        """Stop the readers, write everything already queued, flush. Idempotent."""
        self._stop_readers.set()
        if not self._started:
            return
        self.stopped_ns = self.clock.realtime_ns()  # the end of what was recorded
        for t in self._readers:
            if not self.clock.join(t, JOIN_TIMEOUT_S):  # a read that ignores the stop request
                self.event("warning", f"{t.name} did not stop within {JOIN_TIMEOUT_S:g} s")
        self._stop_writer.set()
        self._wake.set()
        self.clock.join(self._writer)

    # -- threads --------------------------------------------------------------------------------
    def _read_loop(self, device: SensorDevice) -> None:
        """Stamp, queue, count: each line here runs cold after a wake-up, once a sample."""
        stats, q, stop = self.stats[device.name], self._queues[device.name], self._stop_readers
        stats.reading_since_ns = self.clock.realtime_ns()
        taps = self._taps.get(device.name, [])
        sequence = 0
        while not stop.is_set():
            try:
                sample = device.read(stop)
            except DeviceError as e:
                stats.errors += 1
                self.event("dropout", str(e), device=device.name)
                retry_at = self.clock.monotonic_ns() + seconds_to_ns(RETRY_AFTER_S)
                if not self.clock.sleep_until(retry_at, stop):
                    break
                continue
            except Exception as e:  # a driver bug: the channel would silently go quiet
                self.event("error", f"{device.name}: {type(e).__name__}: {e}", device=device.name)
                self._fail(f"error: {device.name} failed ({type(e).__name__}: {e})")
                break
            if sample is None:
                break
            if len(q) >= self._queue_size:
                stats.dropped += 1
            else:
                q.append((sequence, self.clock.realtime_ns(), sample))
                if len(q) >= self._wake_at:
                    self._wake.set()
                stats.received += 1
                stats.first_ns = stats.first_ns or sample.taken_ns
                stats.last_ns = sample.taken_ns
                stats.recent.append(sample.taken_ns)
                stats.history.append((sample.taken_ns, sample.value))
                if taps:
                    self._offer(device.name, taps, sample)
            sequence += 1

    def _offer(self, device: str, taps: list[Callable[[Sample], None]], sample: Sample) -> None:
        """A tap that fails is taken off, once, with an event: the device reads on."""
        for offer in list(taps):
            try:
                offer(sample)
            except Exception as e:
                taps.remove(offer)
                self.event("error", f"{device}: a tap failed and was taken off ({e!r})")

    def _check_gap(self, stats: DeviceStats, now_ns: int) -> None:
        """A stall if nothing came from `stats`'s device between the last sample the writer
        checked (or the reader's start) and `now_ns`: a sample's time, or the stop's."""
        since = stats.checked_ns if stats.checked_ns is not None else stats.reading_since_ns
        if since is None:
            return
        gap_ns = now_ns - since
        if gap_ns <= stats.stall_after_ns:
            return
        stats.stalls += 1
        stats.longest_stall_s = max(stats.longest_stall_s, gap_ns / 1e9)
        self.event(
            "stall",
            f"{stats.name}: no samples for {gap_ns / 1e9:.2f} s",
            device=stats.name,
            start=time_json(since),
            end=time_json(now_ns),
            duration_s=round(gap_ns / 1e9, 3),
        )

    def _write_loop(self) -> None:
        try:
            last_flush = self.clock.monotonic_ns()
            while True:
                woken = self._wake.is_set()  # by stop(), or by a queue half full
                self._wake.clear()  # before reading the stop: stop() sets both, stop first
                finishing = self._stop_writer.is_set()
                now = self.clock.monotonic_ns()
                flush_due = now - last_flush >= self.flush_interval_ns or finishing
                if woken or flush_due:
                    self._drain()
                if finishing:  # a stream still silent when recording stopped
                    for stats in self.stats.values():
                        self._check_gap(stats, self.stopped_ns)
                if flush_due:
                    self._report_drops()
                    self._report_notices()
                    self._drain()
                    self.log.flush()
                    last_flush = now
                    problem = self.space_check() if self.space_check else None
                    if problem is not None:
                        self._fail(problem)
                if finishing:
                    return
                self.clock.sleep_until(last_flush + self.flush_interval_ns, self._wake)
        except Exception as e:  # a full or failing disk: stop the session, keep the devices safe
            self._fail(f"error: writing the log failed ({type(e).__name__}: {e})")

    def _drain(self) -> None:
        """Write what the queues hold: events as they were encoded, samples encoded now."""
        while True:
            try:
                self.log.write(*self._events.get_nowait())
            except queue.Empty:
                break
        written = 0
        for name, q in self._queues.items():
            stats = self.stats[name]
            for _ in range(len(q)):  # what is queued now: a fast device cannot hold the writer
                sequence, log_ns, sample = q.popleft()
                self._check_gap(stats, sample.taken_ns)
                stats.checked_ns = sample.taken_ns
                try:
                    record = to_record(sample.value)
                    data = record.encode(sample.taken_ns)
                except Exception as e:  # a driver bug: a reading the log has no record for
                    self._unloggable(name, e)
                    continue
                self.log.write(record.topic, sequence, log_ns, sample.taken_ns, data)
                written += 1
                if written % YIELD_EVERY == 0:
                    time.sleep(0)  # hands the GIL to a device thread waiting for it

    def _unloggable(self, device: str, error: Exception) -> None:
        """Stop the session once, naming the device; the log keeps everything else."""
        if device in self._unloggable_devices:
            return
        self._unloggable_devices.add(device)
        reason = (
            f"{device} handed over a sample the log cannot hold ({type(error).__name__}: {error})"
        )
        self.event("error", f"{reason}; each such sample is left out", device=device)
        self._fail(f"error: {reason}")

    def _report_notices(self) -> None:
        for name, board in self._boards:
            for n in board.drain():
                self.event(n.kind, f"{name}: {n.message}", device=name, **n.fields)

    def _report_drops(self) -> None:
        for name, stats in self.stats.items():
            new = stats.dropped - self._reported_drops[name]
            if new > 0:
                self._reported_drops[name] = stats.dropped
                self.event(
                    "drop",
                    f"{name}: queue full, {new} samples dropped ({stats.dropped} in all)",
                    device=name,
                    dropped=new,
                )
