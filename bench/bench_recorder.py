"""The recorder's own cost at real speed: a session's samples replayed at their real rates
through the real `Recorder` and `SessionLogWriter`, by devices that hand over prepared samples
(taken beforehand from the fake rig on a manual clock), against the bare `mcap.Writer` writing
the same messages with nothing else. CPU is the process's, so the replaying devices' sleeps
and wake-ups count against the recorder, as a real driver's would.

.venv/bin/python bench/bench_recorder.py [--seconds 20] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from devices.base import DeviceInfo, NoticeBoard, Sample
from devices.clock import ManualClock, SystemClock
from ommdb_collect.fake_rig import fake_rig
from ommdb_collect.log.channels import channel_specs
from ommdb_collect.log.writer import CHUNK_SIZE, SessionLogWriter, durable
from ommdb_collect.recorder import Recorder
from protocols.conditions import parse_condition


class ReplayDevice:
    """Hands over prepared samples at their times (offsets from `start`) on the real clock."""

    def __init__(self, name: str, rate_hz: float, samples: list[tuple[int, object]]) -> None:
        self.name, self.nominal_rate_hz, self._samples = name, rate_hz, samples
        self.notices = NoticeBoard()
        self.bytes_per_sample = getattr(samples[0][1], "bytes_per_sample", 0) if samples else 0
        self._clock = SystemClock()
        self._start_mono = self._start_real = 0
        self._next = 0

    def begin(self, start_mono: int, start_real: int) -> None:
        self._start_mono, self._start_real, self._next = start_mono, start_real, 0

    def open(self) -> DeviceInfo:
        return DeviceInfo(f"replay {self.name}", "0")

    def read(self, stop: threading.Event) -> Sample | None:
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


def prepared(seconds: float) -> list[ReplayDevice]:
    """`seconds` of every fake sensor's samples of a breathing-lap session, each sensor on its
    own manual clock (a clock that jumps to each sample at once)."""
    devices = []
    for index in range(5):
        clock = ManualClock()
        rig = fake_rig(clock, parse_condition("breathing-lap"), "301", 7)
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


def record(
    devices: list[ReplayDevice], seconds: float, sync: Callable
) -> tuple[float, float, Path, dict[str, float]]:
    """(CPU seconds, wall seconds) of recording, the log, and each recorder thread's CPU
    seconds up to the stop."""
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
        recorder.stop()
        log.finish()
        return time.process_time() - cpu, time.perf_counter() - wall, path, threads


def devices_alone(devices: list[ReplayDevice], seconds: float) -> tuple[float, float]:
    """CPU seconds of the replaying devices read by one thread each, their samples dropped:
    what handing over samples costs without any recorder, to take from the recorder's; and
    of those threads alone, up to the stop."""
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
    readers = sum(thread_cpu(threads).values())
    stop.set()
    for t in threads:
        t.join()
    return time.process_time() - cpu, readers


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


def probed(devices: list[ReplayDevice], seconds: float) -> tuple[str, str]:
    """The probe's lateness beside the recorder, and beside the devices alone (baseline)."""
    with Probe() as beside_recorder:
        record(devices, seconds, lambda s: s.flush())
    with Probe() as beside_devices:
        devices_alone(devices, seconds)
    return beside_recorder.summary(), beside_devices.summary()


def bare(path: Path, paced: bool) -> tuple[float, int]:
    """CPU seconds of a bare mcap Writer writing the log's messages again, nothing else: in a
    tight loop, or `paced`, one thread sleeping until each message's time as it would have
    to at real rates."""
    with path.open("rb") as f:
        messages = sorted(
            ((c.topic, m) for _s, c, m in make_reader(f).iter_messages(log_time_order=False)),
            key=lambda tm: tm[1].log_time,
        )
    clock = SystemClock()
    first = messages[0][1].log_time
    start = clock.monotonic_ns()
    with tempfile.TemporaryFile() as out:
        cpu = time.process_time()
        w = Writer(out, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
        w.start()
        ids = {}
        for spec in channel_specs():
            schema = w.register_schema(spec.schema_name, spec.schema_encoding, spec.schema_data)
            ids[spec.topic] = w.register_channel(spec.topic, spec.message_encoding, schema)
        for topic, m in messages:
            if paced:
                clock.sleep_until(start + m.log_time - first)
            w.add_message(ids[topic], m.log_time, m.data, m.publish_time, m.sequence)
        w.finish()
        out.flush()
        return time.process_time() - cpu, len(messages)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--repeat", type=int, default=3, help="runs of each; the least CPU counts")
    args = parser.parse_args()
    devices = prepared(args.seconds)
    counts = ", ".join(f"{d.name} {len(d._samples)}" for d in devices)
    print(f"recorder: {args.seconds:g} s of a breathing-lap session at real rates ({counts})")
    synced = {"n": 0, "s": 0.0}

    def timed_sync(stream) -> None:
        start = time.perf_counter()
        durable(stream)
        synced["n"] += 1
        synced["s"] += time.perf_counter() - start

    # CPU time on a shared VM varies by up to 2x from run to run: the least of a few is the cost
    runs = [record(devices, args.seconds, timed_sync) for _ in range(args.repeat)]
    cpu, wall, path, _ = min(runs, key=lambda r: r[0])
    nosync = [record(devices, args.seconds, lambda s: s.flush()) for _ in range(args.repeat)]
    nosync_cpu = min(r[0] for r in nosync)
    bare_cpu, n = min(bare(path, paced=False) for _ in range(args.repeat))
    paced_cpu = min(bare(path, paced=True)[0] for _ in range(args.repeat))
    alone = [devices_alone(devices, args.seconds) for _ in range(args.repeat)]
    device_cpu, alone_readers = min(a[0] for a in alone), min(a[1] for a in alone)
    share = cpu / wall
    print(f"recorder: {n} messages, {path.stat().st_size / 1e6:.1f} MB, {wall:.1f} s wall")
    print(f"recorder: bare mcap.Writer, tight loop:    {bare_cpu * 1e3:7.1f} ms CPU (baseline)")
    print(
        f"recorder: bare mcap.Writer, paced:         {paced_cpu * 1e3:7.1f} ms CPU (baseline), "
        f"{paced_cpu / wall:.2%} of one core"
    )
    print(
        f"recorder: Recorder + SessionLogWriter:     {cpu * 1e3:7.1f} ms CPU  "
        f"ratio {cpu / bare_cpu:5.2f}x tight, {cpu / paced_cpu:5.2f}x paced; "
        f"{share:.2%} of one core"
    )
    print(
        f"recorder: the same without fsync:          {nosync_cpu * 1e3:7.1f} ms CPU  "
        f"ratio {nosync_cpu / bare_cpu:5.2f}x tight, {nosync_cpu / paced_cpu:5.2f}x paced"
    )
    own = cpu - device_cpu
    print(
        f"recorder: the replaying devices alone:     {device_cpu * 1e3:7.1f} ms CPU; the "
        f"recorder's own {own * 1e3:.1f} ms is {own / bare_cpu:5.2f}x the tight bare writer, "
        f"{own / wall:.2%} of one core"
    )
    # the same from each thread's own clock: the harness's main thread and the interpreter's
    # start-up noise drop out, and the writer's CPU is read exactly
    for label, measured in (("with fsync", runs), ("without fsync", nosync)):
        writer = min(r[3]["writer"] for r in measured)
        readers = min(sum(v for k, v in r[3].items() if k != "writer") for r in measured)
        own_threads = writer + readers - alone_readers
        print(
            f"recorder: by thread, {label}: writer {writer * 1e3:.1f} ms, readers "
            f"{readers * 1e3:.1f} ms against the devices' own threads' {alone_readers * 1e3:.1f} "
            f"ms: own {own_threads * 1e3:.1f} ms, {own_threads / bare_cpu:.2f}x the tight bare "
            "writer"
        )
    with_recorder, without = probed(devices, args.seconds)
    print(
        "recorder: a thread sleeping 2 ms at a time, how late it wakes beside the recorder: "
        f"{with_recorder}"
    )
    print(f"recorder: the same beside the devices alone (baseline): {without}")
    print(
        f"recorder: fsync: {synced['n'] // args.repeat} calls a run, "
        f"{synced['s'] / synced['n'] * 1e3:.2f} ms each, "
        f"{(cpu - nosync_cpu) / cpu:.0%} of the recorder's CPU"
    )
    for log in [r[2] for r in runs + nosync]:
        os.remove(log)


if __name__ == "__main__":
    main()
