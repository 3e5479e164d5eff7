"""A log cut off by a crash: `collect recover` makes a valid, indexed copy of what it holds."""

import signal
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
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


def stream_read(path) -> list[tuple[str, int, int]]:
    """(topic, sequence, log time) of every message the plain mcap stream reader finds
    before the file ends or breaks: what a recovery must keep, no more and no less."""
    from mcap.records import Channel, Message
    from mcap.stream_reader import StreamReader

    topics, found = {}, []
    with path.open("rb") as f:
        try:
            for record in StreamReader(f, validate_crcs=True).records:
                if isinstance(record, Channel):
                    topics[record.id] = record.topic
                elif isinstance(record, Message):
                    found.append((topics[record.channel_id], record.sequence, record.log_time))
        except Exception:  # the cut: the stream reader stops here
            pass
    return sorted(found)


@pytest.mark.parametrize("share", [0.3, 0.6, 0.9])
def test_recovery_keeps_every_message_up_to_the_cut(complete_log, tmp_path, share):
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(complete_log.read_bytes()[: int(complete_log.stat().st_size * share)])
    assert collect("recover", str(cut)).returncode == 0
    recovered, _, _ = read_raw(tmp_path / "cut.recovered.mcap")
    kept = sorted((t, r[0], r[1]) for t, rows in recovered.items() for r in rows)
    expected = stream_read(cut)
    assert len(expected) > share * 0.8 * sum(1 for _ in stream_read(complete_log))
    assert kept == expected  # every message of every whole chunk before the cut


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


STREAMS = ("/camera/image", "/imu", "/motor/body", "/belt/force")


def kill_and_recover(tmp_path, participant: str, after_s: float) -> dict[str, float]:
    """SIGKILL a real-speed session `after_s` into recording; ms lost per stream on recovery."""
    data = tmp_path / participant
    proc = collect_popen(
        "run",
        "--rig",
        "fake",
        "--yes",
        "--condition",
        "breathing-lap",
        "--cadence",
        "4444",
        "--participant",
        participant,
        "--data",
        str(data),
    )
    path = data / "raw" / participant / f"{participant}_breathing-lap_4444.mcap"
    deadline = time.monotonic() + 60
    while not path.exists():
        assert time.monotonic() < deadline, "the session never started"
        time.sleep(0.02)
    time.sleep(after_s)
    killed_ns = time.time_ns()
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=30)
    assert collect("recover", str(path)).returncode == 0
    recovered, metadata, _ = read_raw(path.with_name(path.stem + ".recovered.mcap"))
    assert metadata[-1]["completed"] == "false"
    return {topic: (killed_ns - max(r[1] for r in recovered[topic])) / 1e6 for topic in STREAMS}


@pytest.mark.slow
@pytest.mark.realtime
def test_ten_random_kills_lose_at_most_a_second_and_a_half(tmp_path):
    """kill -9 at 10 random times at real speed: what was flushed (and fsynced) survives.
    Two sessions at a time, each in a data folder of its own: one after the other they took
    69 s of the 110 s that CI's realtime phase took."""
    times = np.random.default_rng(2026).uniform(2.0, 9.0, 10)
    with ThreadPoolExecutor(max_workers=2) as pool:
        losses = list(
            pool.map(kill_and_recover, [tmp_path] * 10, [f"9{k}" for k in range(10)], times)
        )
    lines = []
    for topic in STREAMS:
        per_kill = np.array([loss[topic] for loss in losses])
        lines.append(f"{topic}: median {np.median(per_kill):.0f} ms, max {per_kill.max():.0f} ms")
    print("\nloss on recovery after kill -9, 10 kills:\n" + "\n".join(lines))
    worst = max(loss for kill in losses for loss in kill.values())
    assert worst <= 1500, lines


def test_a_kill_at_a_session_time_loses_exactly_what_came_after_the_last_flush(tmp_path):
    """SIGKILL 20.5 s into a simulated session: the recovered log holds every sample of the
    first 20 s (the flushes come each second from recording start) and nothing after."""
    profile = tmp_path / "kill.toml"
    profile.write_text('name = "fake"\n[fake]\nkill_at_s = 20.5\n')
    data = tmp_path / "data"
    done = collect(
        *("run", "--rig", str(profile), "--speed", "sim", "--yes", "--participant", "101"),
        *("--condition", "breathing-lap", "--cadence", "4444", "--data", str(data)),
    )
    assert done.returncode == -signal.SIGKILL
    path = data / "raw" / "101" / "101_breathing-lap_4444.mcap"
    assert collect("recover", str(path)).returncode == 0
    recovered, metadata, _ = read_raw(path.with_name(path.stem + ".recovered.mcap"))
    started = int(metadata[-1]["started_ns"])
    assert metadata[-1]["completed"] == "false"
    counts = {topic: len(recovered[topic]) for topic in STREAMS}
    # 30, 24, 21 and 20 Hz for 20 s; a 33333333 ns frame period puts frame 600 just inside
    assert counts == {"/camera/image": 601, "/imu": 480, "/motor/body": 420, "/belt/force": 400}
    newest = max(r[2] for topic in STREAMS for r in recovered[topic])
    assert 19.9 * 10**9 < newest - started < 20 * 10**9
