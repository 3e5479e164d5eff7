"""Ctrl+C, SIGTERM or SIGHUP (a dropped ssh connection) mid-session: stops within a second,
the log is finished and readable."""

import signal
import time

import pytest
from mcap.reader import SeekingReader

from tests.conftest import collect_popen
from tests.ommdb_collect.mcap_read import read_raw


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_signal_finishes_an_incomplete_log(data_dir, signum):
    proc = collect_popen(
        "run",
        "--rig",
        "fake",
        "--speed",
        "5",
        "--yes",
        "--condition",
        "breathing-table",
        "--cadence",
        "535",
        "--participant",
        "42",
        "--data",
        str(data_dir),
    )
    path = data_dir / "raw" / "42" / "42_breathing-table_535.mcap"
    deadline = time.monotonic() + 20
    while not path.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(2.0)  # about 10 s of session at 5x
    sent = time.monotonic()
    proc.send_signal(signum)
    _out, err = proc.communicate(timeout=10)
    assert time.monotonic() - sent < 1.0
    assert proc.returncode == 1
    assert signal.Signals(signum).name in err and "incomplete" in err
    with path.open("rb") as f:  # the plain seeking reader needs the summary and index
        summary = SeekingReader(f).get_summary()
    assert summary is not None and summary.statistics.message_count > 0
    topics, metadata, _ = read_raw(path)
    final = metadata[-1]
    assert final["completed"] == "false"
    assert final["end_reason"] == f"interrupted by {signal.Signals(signum).name}"
    assert 0 < len(topics["/protocol/cue"]) < 24
    assert len(topics["/belt/force"]) > 100


def test_interrupt_before_recording_starts_writes_nothing(data_dir):
    proc = collect_popen(
        "run",
        "--rig",
        "fake",
        "--speed",
        "5",
        "--yes",
        "--condition",
        "breathing-lap",
        "--cadence",
        "4444",
        "--participant",
        "43",
        "--data",
        str(data_dir),
    )
    for _ in range(20):  # a bounded wait: a process that dies early ends the loop too
        line = proc.stderr.readline()
        if not line or "opening the fake rig's devices" in line:
            break  # the handlers are in place; the camera's prewarm takes most of a second
    assert "opening the fake rig's devices" in line
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    _out, err = proc.communicate(timeout=10)
    assert time.monotonic() - sent < 1.0
    assert proc.returncode == 1
    assert "Traceback" not in err
    raw = data_dir / "raw" / "43"
    assert not raw.exists() or list(raw.iterdir()) == []
