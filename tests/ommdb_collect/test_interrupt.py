"""Ctrl+C, SIGTERM or SIGHUP (a dropped ssh connection) mid-session: the session stops at
that instant, the log is finished and readable."""

import signal
import time
from pathlib import Path

import pytest
from mcap.reader import SeekingReader

from tests.conftest import collect, collect_popen
from tests.ommdb_collect.mcap_read import read_raw


def fake_profile(folder: Path, text: str) -> Path:
    path = folder / "faults.toml"
    path.write_text(f'name = "fake"\n[fake]\n{text}\n')
    return path


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_a_signal_at_a_session_time_finishes_an_incomplete_log_cut_at_that_instant(
    tmp_path, signum
):
    """The fake rig signals itself 10 s into the session, in simulated time: the log ends at
    exactly 10 s, with every stream's samples up to then and the cues played by then."""
    name = signal.Signals(signum).name
    profile = fake_profile(tmp_path, f'signal_at_s = 10.0\nsignal = "{name}"')
    data = tmp_path / "data"
    done = collect(
        *("run", "--rig", str(profile), "--speed", "sim", "--yes", "--participant", "42"),
        *("--condition", "breathing-table", "--cadence", "535", "--data", str(data)),
    )
    assert done.returncode == 1
    assert name in done.stderr and "incomplete" in done.stderr
    path = data / "raw" / "42" / "42_breathing-table_535.mcap"
    with path.open("rb") as f:  # the plain seeking reader needs the summary and index
        summary = SeekingReader(f).get_summary()
    assert summary is not None and summary.statistics.message_count > 0
    topics, metadata, _ = read_raw(path)
    final = metadata[-1]
    assert final["completed"] == "false"
    assert final["end_reason"] == f"interrupted by {name}"
    assert int(final["ended_ns"]) - int(final["started_ns"]) == 10 * 10**9
    # 3 s of countdown, then 535 from 3 s: inhale 3, hold 8, exhale 13 (the one 10 s cut)
    assert len(topics["/protocol/cue"]) == 2
    # every sample before the instant; the stop comes first at 10 s (its wait began first)
    assert len(topics["/belt/force"]) == 10 * 20
    assert len(topics["/motor/body"]) == 10 * 21


@pytest.mark.realtime
def test_a_real_signal_stops_a_session_within_a_second(data_dir):
    """What only the host's clock shows: a signal from outside ends a session at 5x within a
    second of wall time, however loaded the host (the bound has 2-3 times the margin a
    loaded CI run measured)."""
    proc = collect_popen(
        *("run", "--rig", "fake", "--speed", "5", "--yes", "--participant", "42"),
        *("--condition", "breathing-table", "--cadence", "535", "--data", str(data_dir)),
    )
    path = data_dir / "raw" / "42" / "42_breathing-table_535.mcap"
    deadline = time.monotonic() + 20
    while not path.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(2.0)  # about 10 s of session at 5x
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    _out, err = proc.communicate(timeout=10)
    assert time.monotonic() - sent < 1.0
    assert proc.returncode == 1 and "interrupted by SIGINT" in err
    topics, metadata, _ = read_raw(path)
    assert metadata[-1]["end_reason"] == "interrupted by SIGINT"
    assert 0 < len(topics["/protocol/cue"]) < 24


@pytest.mark.realtime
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
