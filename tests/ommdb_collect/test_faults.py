"""Faults a study day meets: a power cut (durable flushes), a full disk (before, during, at
the end), streams that stall, devices that drop out, and private files whatever the umask."""

from __future__ import annotations

import contextlib
import io
import os
import stat
import subprocess
import time
from dataclasses import asdict
from pathlib import Path

import pytest

from devices.belt import GoDirectBelt
from devices.fake.camera import FakeCamera
from devices.fake.motor import FakeBodyMotor
from devices.fake.vendor.bno055 import Bno055Registers, FakeI2C
from devices.fake.vendor.godirect import FakeGdxRb, FakeGoDirectLibrary
from devices.imu import Bno055Imu
from devices.simulated_time import SimulatedClock
from devices.simulation.scene import SyntheticScene
from ommdb_collect.log.reader import SessionLog
from ommdb_collect.log.records import EventRecord
from ommdb_collect.log.writer import SessionLogWriter, durable
from ommdb_collect.recorder import Recorder
from tests.conftest import collect, collect_popen, record_fake
from tests.ommdb_collect.mcap_read import read_raw

RUN = ("run", "--rig", "fake", "--yes", "--condition", "breathing-lap", "--cadence", "4444")


# -- durability -------------------------------------------------------------------------------


class RecordingFile(io.BytesIO):
    """A file object that records the calls the writer makes on it."""

    def __init__(self) -> None:
        super().__init__()
        self.calls: list[str] = []

    def write(self, data) -> int:
        self.calls.append("write")
        return super().write(data)

    def flush(self) -> None:
        self.calls.append("flush")


def test_each_flush_is_made_durable_after_its_chunk_is_written():
    f = RecordingFile()
    synced: list[int] = []
    log = SessionLogWriter(f, sync=lambda stream: synced.append(len(stream.getvalue())))
    assert synced == []  # the header alone is not synced
    log.write("/belt/force", 0, 1, 1, b'{"force_n":1.0}')
    size_before = len(f.getvalue())
    log.flush()
    assert synced == [len(f.getvalue())] and synced[0] > size_before  # the chunk, then sync
    log.finish()
    assert len(synced) == 2 and synced[-1] == len(f.getvalue())


def test_durable_flushes_python_then_fsyncs_the_descriptor(tmp_path, monkeypatch):
    order: list[str] = []
    monkeypatch.setattr(os, "fsync", lambda fd: order.append(f"fsync {fd}"))
    with (tmp_path / "x").open("wb") as f:
        f.write(b"data")
        real_flush = f.flush
        monkeypatch.setattr(f, "flush", lambda: (order.append("flush"), real_flush()))
        durable(f)
        assert order == ["flush", f"fsync {f.fileno()}"]


def test_the_recorder_syncs_on_the_flush_interval(tmp_path):
    """In simulated time a flush takes no time: the syncs are exactly a second apart from
    the writer's start; at the stop come the recorder's last flush, then `finish`'s."""
    clock = SimulatedClock()
    synced: list[int] = []
    with (tmp_path / "s.mcap").open("wb") as f:
        log = SessionLogWriter(f, sync=lambda stream: synced.append(clock.monotonic_ns()))
        recorder = Recorder(clock, log, [FakeBodyMotor(clock)], flush_interval_s=1.0)
        start = clock.monotonic_ns()
        recorder.start()
        clock.sleep_until(start + 10_500_000_000)
        recorder.stop()
        log.finish()
    every_second = [k * 10**9 for k in range(1, 11)]
    assert [t - start for t in synced] == [*every_second, 10_500_000_000, 10_500_000_000]


# -- disk space -------------------------------------------------------------------------------


@contextlib.contextmanager
def small_filesystem(folder: Path, megabytes: int):
    """A tmpfs of that size at `folder`; needs root, as on the robot's setup and in CI."""
    folder.mkdir(parents=True)
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={megabytes}m", "tmpfs", str(folder)],
        capture_output=True,
        text=True,
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here ({done.stderr.strip()})")
    try:
        yield folder
    finally:
        subprocess.run(["umount", "-l", str(folder)], check=False)


def fill(folder: Path, leave_bytes: int) -> Path:
    """Write a ballast file until only about `leave_bytes` are free (0: until ENOSPC)."""
    ballast = folder / "ballast"
    with ballast.open("wb") as f:
        while True:
            free = os.statvfs(folder).f_bavail * os.statvfs(folder).f_frsize
            if free <= leave_bytes:
                break
            try:
                f.write(b"\0" * min(1 << 20, max(4096, free - leave_bytes)))
                f.flush()
            except OSError:
                break
    return ballast


def test_too_little_space_refuses_before_anything_is_written(tmp_path):
    with small_filesystem(tmp_path / "tiny", 6) as fs:
        data = fs / "data"
        done = collect(*RUN, "--participant", "101", "--data", str(data), "--speed", "sim")
        assert done.returncode == 1
        lines = done.stderr.strip().splitlines()
        assert lines[-1].startswith(f"error: {data}: ") and "Traceback" not in done.stderr
        assert "MB free, a 100 s session needs about" in lines[-1]  # 90 s and the margins
        assert not data.exists()


def recording(data: Path):
    """A session at 10x, a second into recording: (the process, its log)."""
    proc = collect_popen(*RUN, "--participant", "101", "--data", str(data), "--speed", "10")
    log = data / "raw" / "101" / "101_breathing-lap_4444.mcap"
    deadline = time.monotonic() + 30
    while not log.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)
    return proc, log


@pytest.mark.realtime
def test_a_disk_filling_during_a_session_stops_it_cleanly(tmp_path):
    with small_filesystem(tmp_path / "small", 40) as fs:
        data = fs / "data"
        proc, log = recording(data)
        fill(fs, leave_bytes=3_000_000)  # below the 5 MB margin, not yet full
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 1 and "Traceback" not in err
        assert "disk almost full" in err.strip().splitlines()[-1]
        _, metadata, _ = read_raw(log)  # finished, indexed, readable
        assert metadata[-1]["completed"] == "false"
        assert metadata[-1]["end_reason"].startswith("disk almost full")


@pytest.mark.realtime
def test_a_full_disk_is_one_line_and_the_log_recovers_once_there_is_room(tmp_path):
    with small_filesystem(tmp_path / "small", 40) as fs:
        data = fs / "data"
        proc, log = recording(data)
        ballast = fill(fs, leave_bytes=0)  # the very next write fails with ENOSPC
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 1 and "Traceback" not in err
        last = err.strip().splitlines()[-1]
        assert "No space left on device" in last and f"collect recover {log}" in last
        no_room = collect("recover", str(log))
        assert no_room.returncode == 1 and "Traceback" not in no_room.stderr
        assert no_room.stderr.strip().splitlines() == [
            f"error: {log.with_name(log.stem + '.recovered.mcap')}: cannot write the recovered "
            "copy (No space left on device); free disk space and run `collect recover` again "
            "(the original is untouched)"
        ]
        assert not log.with_name(log.stem + ".recovered.mcap").exists()
        ballast.unlink()
        assert collect("recover", str(log)).returncode == 0
        recovered, _, _ = read_raw(log.with_name(log.stem + ".recovered.mcap"))
        assert len(recovered["/belt/force"]) > 20  # what was flushed before the disk filled


# -- stalls and dropouts ----------------------------------------------------------------------


def test_stalls_and_dropouts_leave_the_other_streams_recording(tmp_path):
    """A camera that delivers nothing for 2 s, a belt cable pulled for 3 s, an IMU whose I2C
    fails for 1 s: each is a logged stall or dropout, and the motor records throughout. In
    simulated time each stall is exactly its gap: the window plus one sample period (the
    camera's 1/30 s, the IMU's 1/24 s); the belt's also takes its reconnect attempts."""
    clock = SimulatedClock()
    camera = FakeCamera(clock, SyntheticScene(), lambda _t: (0, 0, 0), stall_s=(2.0, 4.0))
    camera.open()
    belt = GoDirectBelt(clock, library=FakeGoDirectLibrary([FakeGdxRb(clock, unplug_at=(40, 3.0))]))
    bus = FakeI2C(Bno055Registers(lambda: ((0.1, 0.0, 0.2), (0.0, 0.01, 0.0))))
    imu = Bno055Imu(clock, bus=bus)
    imu.open()
    belt.open()
    motor = FakeBodyMotor(clock)
    start = clock.monotonic_ns()
    bus.failing = lambda: 3.0 <= (clock.monotonic_ns() - start) / 1e9 < 4.0
    path = tmp_path / "faults.mcap"
    with path.open("wb") as f:
        log = SessionLogWriter(f)
        recorder = Recorder(clock, log, [camera, belt, imu, motor])
        recorder.start()
        clock.sleep_until(start + 12_000_000_000)
        recorder.stop()
        log.finish()
    with SessionLog(path) as read:
        events = [
            asdict(EventRecord.from_payload(m.data)) for m in read.messages(["/session/event"])
        ]
        counts = read.message_counts()
    stalls = {
        e["fields"]["device"]: e["fields"]["duration_s"] for e in events if e["kind"] == "stall"
    }
    assert stalls == {"camera": 2.033, "imu": 1.042, "belt": 6.0}
    kinds = {(e["fields"].get("device"), e["kind"]) for e in events}
    assert {("belt", "dropout"), ("belt", "reconnect"), ("imu", "dropout")} <= kinds
    assert counts["/motor/body"] == 21 * 12
    assert counts["/camera/image"] == 30 * 10 + 1  # 12 s less the 2 s stall, both ends in
    assert recorder.stats["camera"].stalls == 1
    assert round(recorder.stats["camera"].longest_stall_s, 3) == 2.033


def test_a_clean_fake_session_has_no_stalls_and_inspect_counts_them(tmp_path):
    data = tmp_path / "data"
    record_fake(data, "101", "breathing-table", "323", "--duration", "10")
    log = data / "raw" / "101" / "101_breathing-table_323.mcap"
    _, metadata, _ = read_raw(log)
    assert metadata[-1]["stalls"] == "{}"
    shown = collect("inspect", str(log))
    assert "stalls: none" in shown.stdout


# -- permissions ------------------------------------------------------------------------------


def test_logs_labels_and_recovered_copies_are_private_whatever_the_umask(tmp_path):
    from ommdb_label.cleaning import Cleaned
    from ommdb_label.label_store import write_labels, write_overlap
    from ommdb_label.phases import Region

    data = tmp_path / "data"
    previous = os.umask(0o022)
    try:
        record_fake(data, "101", "breathing-table", "323", "--duration", "5")
        log = data / "raw" / "101" / "101_breathing-table_323.mcap"
        assert collect("recover", str(log)).returncode == 0
        written = write_labels(data, log.stem, "a@lab", 1, Cleaned([Region(0, 3, "inhale")]))
        overlap = write_overlap(data, [log.stem], 0.1, 0)
    finally:
        os.umask(previous)

    def mode(p: Path) -> int:
        return stat.S_IMODE(p.stat().st_mode)

    for folder in (data, data / "raw", data / "raw" / "101", data / "labels", written.parent):
        assert mode(folder) == 0o700, folder
    for file in (log, log.with_name(log.stem + ".recovered.mcap"), written, overlap):
        assert mode(file) == 0o600, file
