"""The recorder's own cost at real speed: a session's samples replayed at their real rates
through the real `Recorder` and `SessionLogWriter`, by devices that hand over prepared samples
(taken beforehand from the fake rig on a manual clock), against the bare `mcap.Writer` writing
the same messages with nothing else (mcap's defaults: zstd, 1 MiB chunks).

Two comparisons, each like for like. At real rates, the recorder's own CPU (its threads, less
what the devices' reads take on them) against the bare writer woken on the recorder's
schedule, once a flush interval, to write what has come: on this VM the same writing costs
2-3x more done in wake-ups than in a tight loop, so a tight baseline would charge the
machine's wake-ups to the recorder. In a tight loop, the writer's work (encode, write, close
a chunk each second of samples) against the bare writer's tight loop. The cross figure, real
rates against the tight loop, is printed too, and the bare writer with the log's 8 MiB chunks
(one chunk a run, where the log must close one a second).

.venv/bin/python bench/bench_recorder.py [--seconds 20] [--repeat 5]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from mcap.records import Message
from mcap.writer import CompressionType, Writer

from devices.base import DeviceInfo, NoticeBoard, Sample
from devices.clock import ManualClock, SystemClock, seconds_to_ns
from ommdb_collect.fake_rig import FakeSettings, fake_rig
from ommdb_collect.log.channels import channel_specs
from ommdb_collect.log.writer import CHUNK_SIZE, SessionLogWriter, durable
from ommdb_collect.recorder import FLUSH_INTERVAL_S, Recorder
from ommdb_collect.samples import to_record
from protocols.conditions import parse_condition


class ReplayDevice:
    """Hands over prepared samples at their times (offsets from `start`) on the real clock,
    and counts the CPU its reads take on the reading thread's clock, so that a reader's own
    cost is its thread's CPU less that, within one run."""

    def __init__(self, name: str, rate_hz: float, samples: list[tuple[int, object]]) -> None:
        self.name, self.nominal_rate_hz, self._samples = name, rate_hz, samples
        self.notices = NoticeBoard()
        self.bytes_per_sample = getattr(samples[0][1], "bytes_per_sample", 0) if samples else 0
        self._clock = SystemClock()
        self._start_mono = self._start_real = 0
        self._next = 0
        self.read_cpu_s = 0.0

    def begin(self, start_mono: int, start_real: int) -> None:
        self._start_mono, self._start_real, self._next = start_mono, start_real, 0
        self.read_cpu_s = 0.0

    def open(self) -> DeviceInfo:
        return DeviceInfo(f"replay {self.name}", "0")

    def read(self, stop: threading.Event) -> Sample | None:
        cpu = time.thread_time()
        try:
            return self._next_sample(stop)
        finally:
            self.read_cpu_s += time.thread_time() - cpu

    def _next_sample(self, stop: threading.Event) -> Sample | None:
        if self._next >= len(self._samples):
            stop.wait()
            return None
        offset, value = self._samples[self._next]
        if not self._clock.sleep_until(self._start_mono + offset, stop):
            return None
        self._next += 1
        return Sample(self._start_real + offset, value)

    def close(self) -> None:
        pass


def prepared(seconds: float, scene: str = "light") -> list[ReplayDevice]:
    """`seconds` of every fake sensor's samples of a breathing-lap session, each sensor on its
    own manual clock (a clock that jumps to each sample at once); `scene` the camera's."""
    devices = []
    settings = FakeSettings(scene=scene)
    for index in range(5):
        clock = ManualClock()
        rig = fake_rig(clock, parse_condition("breathing-lap"), "301", 7, settings=settings)
        sensor = rig.sensors[index]
        sensor.open()
        start = clock.realtime_ns()
        samples, stop = [], threading.Event()
        while clock.realtime_ns() - start < seconds * 1e9:
            sample = sensor.read(stop)
            samples.append((sample.taken_ns - start, sample.value))
        devices.append(ReplayDevice(sensor.name, sensor.nominal_rate_hz, samples))
    return devices


def thread_cpu(threads: list[threading.Thread]) -> dict[str, float]:
    """CPU seconds each running thread has used, by name (its own clock, to the ns)."""
    return {t.name: time.clock_gettime(time.pthread_getcpuclockid(t.ident)) for t in threads}


@dataclass
class Recorded:
    """One recording's CPU seconds: the process's, and the recorder's threads' own."""

    process_s: float
    wall_s: float
    writer_s: float
    readers_s: float  # the reader threads', less what the devices' reads took on them
    path: Path

    @property
    def own_s(self) -> float:
        return self.writer_s + self.readers_s


def record(devices: list[ReplayDevice], seconds: float, sync: Callable) -> Recorded:
    """Record `seconds` of the devices' samples; each thread's CPU is read just before the
    stop, from its own clock, so the harness's main thread and start-up noise drop out."""
    clock = SystemClock()
    path = Path(tempfile.mkdtemp()) / "replay.mcap"
    with path.open("wb") as f:
        log = SessionLogWriter(f, sync=sync)
        recorder = Recorder(clock, log, devices)
        for d in devices:
            d.begin(clock.monotonic_ns() + 100_000_000, clock.realtime_ns() + 100_000_000)
        cpu, wall = time.process_time(), time.perf_counter()
        recorder.start()
        clock.sleep_until(clock.monotonic_ns() + round((seconds + 0.1) * 1e9))
        threads = thread_cpu(recorder.threads)
        reads = sum(d.read_cpu_s for d in devices)
        recorder.stop()
        log.finish()
    readers = sum(v for k, v in threads.items() if k != "writer") - reads
    return Recorded(
        time.process_time() - cpu, time.perf_counter() - wall, threads["writer"], readers, path
    )


def devices_alone(devices: list[ReplayDevice], seconds: float) -> float:
    """CPU seconds of the replaying devices read by one thread each, their samples dropped:
    what handing over samples costs without any recorder."""
    clock = SystemClock()
    for d in devices:
        d.begin(clock.monotonic_ns() + 100_000_000, clock.realtime_ns() + 100_000_000)
    stop = threading.Event()

    def drain(device: ReplayDevice) -> None:
        while device.read(stop) is not None:
            pass

    threads = [threading.Thread(target=drain, args=(d,)) for d in devices]
    cpu = time.process_time()
    for t in threads:
        t.start()
    clock.sleep_until(clock.monotonic_ns() + round((seconds + 0.1) * 1e9))
    stop.set()
    for t in threads:
        t.join()
    return time.process_time() - cpu


class Probe:
    """A thread that asks for the GIL every 2 ms, as a driver stamping a sample in Python
    does, and notes how late it got it: what the writer's batches cost a driver's stamps."""

    def __init__(self) -> None:
        self.late_ns: list[int] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="probe")

    def _run(self) -> None:
        while not self._stop.is_set():
            due = time.monotonic_ns() + 2_000_000
            time.sleep(0.002)
            self.late_ns.append(time.monotonic_ns() - due)

    def __enter__(self) -> Probe:
        self._thread.start()
        return self

    def __exit__(self, *_exc: object) -> None:
        self._stop.set()
        self._thread.join()

    def summary(self) -> str:
        late = np.array(self.late_ns) / 1e3
        return (
            f"median {np.median(late):.0f} us, p99 {np.percentile(late, 99):.0f} us, "
            f"max {late.max():.0f} us over {len(late)} wakes"
        )


def probed(devices: list[ReplayDevice], seconds: float) -> tuple[str, str, float]:
    """The probe's lateness beside the recorder, and beside the devices alone (baseline);
    and the devices' CPU alone."""
    with Probe() as beside_recorder:
        os.remove(record(devices, seconds, lambda s: s.flush()).path)
    with Probe() as beside_devices:
        device_cpu = devices_alone(devices, seconds)
    return beside_recorder.summary(), beside_devices.summary(), device_cpu


MCAP_CHUNK_SIZE = 1024 * 1024  # mcap.Writer's default
Logged = list[tuple[str, Message]]  # topic, and the message as the log holds it


def logged(path: Path) -> Logged:
    """The log's messages in time order, as a bare writer would be handed them."""
    with path.open("rb") as f:
        reader = make_reader(f)
        messages = [(c.topic, m) for _s, c, m in reader.iter_messages(log_time_order=False)]
    return sorted(messages, key=lambda tm: tm[1].log_time)


def bare(messages: Logged, wake_every_s: float, chunk_size: int = MCAP_CHUNK_SIZE) -> float:
    """CPU seconds (this thread's) of a bare mcap Writer writing `messages`, nothing else, with
    mcap's defaults (zstd) but for `chunk_size`: in a tight loop (`wake_every_s` 0), or at
    real rates, woken every `wake_every_s` to write what has come by then, as a writer must
    that is handed messages as they happen."""
    clock = SystemClock()
    first = messages[0][1].log_time
    start = clock.monotonic_ns()
    period = seconds_to_ns(wake_every_s)
    with tempfile.TemporaryFile() as out:
        cpu = time.thread_time()
        w = Writer(out, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        w.start()
        ids = {}
        for spec in channel_specs():
            schema = w.register_schema(spec.schema_name, spec.schema_encoding, spec.schema_data)
            ids[spec.topic] = w.register_channel(spec.topic, spec.message_encoding, schema)
        due = start
        for topic, m in messages:
            while period and m.log_time - first > due - start:
                due += period
                clock.sleep_until(due)
            w.add_message(ids[topic], m.log_time, m.data, m.publish_time, m.sequence)
        w.finish()
        out.flush()
        return time.thread_time() - cpu


def writer_work(devices: list[ReplayDevice]) -> float:
    """CPU seconds (this thread's) of the recorder's writing with no waiting: every sample
    encoded by the recorder's adapters and written through `SessionLogWriter`, a chunk closed
    every flush interval of sample time, as the writer thread does at real rates."""
    samples = sorted(
        ((offset, value) for d in devices for offset, value in d._samples), key=lambda s: s[0]
    )
    base = 1_000_000_000_000_000_000  # offsets are from the session's start, and may be < 0
    interval = seconds_to_ns(FLUSH_INTERVAL_S)
    with tempfile.TemporaryFile() as f:
        cpu = time.thread_time()
        log = SessionLogWriter(f, sync=lambda s: s.flush())
        next_flush = samples[0][0] + interval
        for sequence, (offset, value) in enumerate(samples):
            if offset >= next_flush:
                log.flush()
                next_flush += interval
            record = to_record(value)
            stamp = base + offset
            log.write(record.topic, sequence, stamp, stamp, record.encode(stamp))
        log.finish()
        return time.thread_time() - cpu


def ratios(pairs: list[tuple[float, float]]) -> str:
    """Each run's figure over its baseline from the same run: their median and range."""
    r = sorted(a / b for a, b in pairs)
    return f"{np.median(r):.2f}x (runs {r[0]:.2f}-{r[-1]:.2f}x)"


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--repeat", type=int, default=5, help="runs of each, interleaved")
    parser.add_argument(
        "--scenes", default="light,real-weight", help="the camera's scenes, each in turn"
    )
    args = parser.parse_args()
    for scene in args.scenes.split(","):
        measure(scene, args)


def measure(scene: str, args: argparse.Namespace) -> None:
    devices = prepared(args.seconds, scene)
    print(f"\nrecorder: the camera's scene: {scene}")
    counts = ", ".join(f"{d.name} {len(d._samples)}" for d in devices)
    print(f"recorder: {args.seconds:g} s of a breathing-lap session at real rates ({counts})")
    fsync = {"n": 0, "wall": 0.0, "cpu": 0.0}

    def timed_sync(stream) -> None:  # called on the writer thread: its clock is the writer's
        wall, cpu = time.perf_counter(), time.thread_time()
        durable(stream)
        fsync["n"] += 1
        fsync["wall"] += time.perf_counter() - wall
        fsync["cpu"] += time.thread_time() - cpu

    first = record(devices, args.seconds, lambda s: s.flush())
    messages = logged(first.path)
    print(
        f"recorder: {len(messages)} messages, {first.path.stat().st_size / 1e6:.1f} MB a run; "
        f"{args.repeat} runs, each figure beside its baseline from the same run"
    )
    os.remove(first.path)
    # at real rates: one recording, then the bare writer on the same schedule, run by run, so
    # that the host's load, which moves CPU time by up to 2x on this VM, moves both alike
    at_rate: list[tuple[Recorded, float, float]] = []
    one_chunk: list[float] = []  # the bare writer with the log's chunk size: one chunk a run
    for _ in range(args.repeat):
        synced_before = fsync["cpu"]
        run = record(devices, args.seconds, timed_sync)
        os.remove(run.path)
        at_rate.append((run, fsync["cpu"] - synced_before, bare(messages, FLUSH_INTERVAL_S)))
        one_chunk.append(bare(messages, FLUSH_INTERVAL_S, CHUNK_SIZE))
    tight = [(writer_work(devices), bare(messages, 0)) for _ in range(args.repeat * 3)]
    runs, _, bare_at_rate = zip(*at_rate, strict=True)
    least = min(runs, key=lambda r: r.own_s)
    print(
        f"recorder: Recorder + SessionLogWriter with fsync, devices included: "
        f"{min(r.process_s for r in runs) * 1e3:.1f} ms CPU in {least.wall_s:.1f} s, "
        f"{min(r.process_s / r.wall_s for r in runs):.2%} of one core"
    )
    print(
        f"recorder: at real rates: bare mcap.Writer woken every {FLUSH_INTERVAL_S:g} s, its "
        f"default {MCAP_CHUNK_SIZE >> 20} MiB chunks (baseline) {min(bare_at_rate) * 1e3:.1f} "
        f"ms; with the log's {CHUNK_SIZE >> 20} MiB, one chunk a run: "
        f"{min(one_chunk) * 1e3:.1f} ms"
    )
    print(
        f"recorder: at real rates: the recorder's own (writer "
        f"{least.writer_s * 1e3:.1f} ms + readers {least.readers_s * 1e3:.1f} ms, their "
        f"devices' reads left out) {least.own_s * 1e3:.1f} ms, "
        f"{least.own_s / least.wall_s:.2%} of one core"
    )
    print(
        "recorder: at real rates, the recorder's own over the bare writer: "
        f"{ratios([(r.own_s, b) for r, _, b in at_rate])}; without fsync "
        f"{ratios([(r.own_s - s, b) for r, s, b in at_rate])}; over the one-chunk writer "
        f"{ratios([(r.own_s, b) for (r, _, _), b in zip(at_rate, one_chunk, strict=True)])}"
    )
    synced = [s for _, s, _ in at_rate]
    print(
        f"recorder: fsync: {fsync['n'] // args.repeat} calls a run, "
        f"{fsync['wall'] / fsync['n'] * 1e3:.2f} ms each; its CPU {min(synced) * 1e3:.1f}-"
        f"{max(synced) * 1e3:.1f} ms a run, "
        f"{np.median([s / r.own_s for r, s, _ in at_rate]):.0%} of the recorder's own"
    )
    print(
        f"recorder: in a tight loop: bare mcap.Writer (baseline) "
        f"{min(b for _, b in tight) * 1e3:.1f} ms; the writer's work (encode, write, a chunk "
        f"a second) {min(w for w, _ in tight) * 1e3:.1f} ms: {ratios(tight)}"
    )
    print(
        "recorder: across: the recorder's own at real rates over the tight bare writer: "
        f"{least.own_s / min(b for _, b in tight):.2f}x; the bare writer woken every "
        f"{FLUSH_INTERVAL_S:g} s over itself in a tight loop: "
        f"{min(bare_at_rate) / min(b for _, b in tight):.2f}x"
    )
    with_recorder, without, device_cpu = probed(devices, args.seconds)
    print(f"recorder: the replaying devices alone: {device_cpu * 1e3:.1f} ms CPU")
    print(
        "recorder: a thread sleeping 2 ms at a time, how late it wakes beside the recorder: "
        f"{with_recorder}"
    )
    print(f"recorder: the same beside the devices alone (baseline): {without}")


if __name__ == "__main__":
    main()
