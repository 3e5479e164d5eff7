"""A log cut off by a crash: `collect recover` makes a valid, indexed copy of what it holds."""

import signal
import time

import pytest
from mcap.reader import SeekingReader

from tests.conftest import collect, collect_popen, record_fake
from tests.ommdb_collect.mcap_read import read_raw


@pytest.fixture(scope="module")
def complete_log(tmp_path_factory):
    data = tmp_path_factory.mktemp("recover") / "data"
    record_fake(data, "8", "breathing-table", "323", "--duration", "30")
    return data / "raw" / "8" / "8_breathing-table_323.mcap"


def test_a_truncated_log_is_recovered_without_holes(complete_log, tmp_path):
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(complete_log.read_bytes()[: int(complete_log.stat().st_size * 0.6)])
    broken = collect("inspect", str(cut))
    assert broken.returncode == 1 and len(broken.stderr.strip().splitlines()) == 1
    assert "collect recover" in broken.stderr
    done = collect("recover", str(cut))
    assert done.returncode == 0, done.stderr
    fixed = tmp_path / "cut.recovered.mcap"
    assert str(fixed) in done.stdout
    with fixed.open("rb") as f:
        assert SeekingReader(f).get_summary().statistics.message_count > 0
    original, _, _ = read_raw(complete_log)
    recovered, metadata, _ = read_raw(fixed)
    for topic, rows in recovered.items():
        last = max(r[1] for r in rows)
        expected = sorted(r for r in original[topic] if r[1] <= last)
        assert sorted(rows) == expected, topic  # a prefix of the original, no holes
    assert metadata[-1]["completed"] == "false"
    assert metadata[-1]["end_reason"] == "recording; log cut off, recovered"
    assert collect("inspect", str(fixed)).returncode == 0
    again = collect("recover", str(cut))
    assert again.returncode == 1 and "exists; nothing is overwritten" in again.stderr


def test_recovering_a_whole_log_keeps_everything(complete_log, tmp_path):
    copy = tmp_path / "whole.mcap"
    copy.write_bytes(complete_log.read_bytes())
    assert collect("recover", str(copy)).returncode == 0
    original, meta_a, _ = read_raw(complete_log)
    recovered, meta_b, _ = read_raw(tmp_path / "whole.recovered.mcap")
    assert {t: sorted(r) for t, r in original.items()} == {
        t: sorted(r) for t, r in recovered.items()
    }
    assert meta_a == meta_b


def test_not_an_mcap_file(tmp_path):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"\x00" * 100)
    done = collect("recover", str(junk))
    assert done.returncode == 1 and len(done.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_a_killed_recorder_loses_about_a_second(tmp_path):
    """SIGKILL at real speed: what was flushed survives, at most about 1 s is lost."""
    data = tmp_path / "data"
    proc = collect_popen(
        "run",
        "--rig",
        "fake",
        "--yes",
        "--condition",
        "not-breathing-lap",
        "--cadence",
        "4444",
        "--participant",
        "9",
        "--data",
        str(data),
    )
    path = data / "raw" / "9" / "9_not-breathing-lap_4444.mcap"
    while not path.exists():
        time.sleep(0.05)
    time.sleep(4.0)
    killed_ns = time.time_ns()
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert collect("recover", str(path)).returncode == 0
    recovered, metadata, _ = read_raw(
        tmp_path / "data" / "raw" / "9" / "9_not-breathing-lap_4444.recovered.mcap"
    )
    last = max(r[1] for rows in recovered.values() for r in rows)
    assert killed_ns - last < 1.5e9
    assert metadata[-1]["completed"] == "false"
    assert len(recovered["/belt/force"]) > 2 * 20  # 4 s recorded, about 1 s unflushed
