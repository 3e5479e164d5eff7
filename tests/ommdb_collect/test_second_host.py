"""`collect record` on a second host, and the reader merging both logs on realtime."""

import pytest

from ommdb_collect.log.errors import LogError
from ommdb_collect.log.layout import SessionId, session_files
from ommdb_collect.log.session import read_session
from tests.conftest import REPO_RIGS, collect, record_fake
from tests.ommdb_collect.mcap_read import read_raw

SESSION = "101_breathing-lap_4444"


def record_both(data_dir, env, rig="fake-host-chrony.toml", *extra):
    rig = str(REPO_RIGS / rig)
    record_fake(
        data_dir, "101", "breathing-lap", "4444", "--duration", "12", "--rig", rig, *extra, env=env
    )
    laptop = collect(
        "record",
        "--rig",
        rig,
        *extra,
        "--speed",
        "sim",
        "--session-id",
        SESSION,
        "--duration",
        "12",
        "--host",
        "laptop",
        "--data",
        str(data_dir),
        env=env,
    )
    assert laptop.returncode == 0, laptop.stderr
    return session_files(data_dir, SessionId.parse(SESSION))


def test_two_hosts_merge_into_one_timeline(data_dir, synced_env):
    paths = record_both(data_dir, synced_env)
    assert [p.name for p in paths] == [f"{SESSION}.mcap", f"{SESSION}.laptop.mcap"]
    session = read_session(paths)
    assert all(log.metadata.clock_synchronised for log in session.logs)
    laptop = session.logs[1].metadata
    assert laptop.protocol == {} and laptop.session_id == SESSION and laptop.host == "laptop"
    # one host per stream: the one that recorded most of it, counted with the plain reader
    counts = {log.host: len(read_raw(log.path)[0]["/belt/force"]) for log in session.logs}
    belt = session.streams["belt"]
    assert belt.host == max(counts, key=counts.get) and len(belt) == max(counts.values())
    assert len(belt) > 12 * 20 * 0.95
    assert list(belt.times_ns) == sorted(belt.times_ns)
    assert session.origin_ns == session.logs[0].metadata.started_ns


def test_a_host_file_is_never_overwritten(data_dir, synced_env):
    record_both(data_dir, synced_env)
    again = collect(
        "record",
        "--rig",
        "fake",
        "--speed",
        "sim",
        "--session-id",
        SESSION,
        "--duration",
        "2",
        "--host",
        "laptop",
        "--data",
        str(data_dir),
        env=synced_env,
    )
    assert again.returncode == 1
    assert f"{SESSION}.laptop.mcap exists" in again.stderr.strip().splitlines()[-1]


def test_unsynchronised_logs_are_not_merged(data_dir, tmp_path):
    paths = record_both(data_dir, None, "fake-unsynced.toml", "--allow-unsynced")
    with pytest.raises(LogError, match="unsynchronised clock"):
        read_session(paths)
    assert len(read_session(paths[:1]).cues) == 3  # a single host needs no agreement


def test_a_bad_session_id_is_a_usage_error(data_dir):
    done = collect(
        "record",
        "--rig",
        "fake",
        "--session-id",
        "101-lap",
        "--duration",
        "1",
        "--data",
        str(data_dir),
    )
    assert done.returncode == 2 and "malformed session id '101-lap'" in done.stderr


def test_a_recovered_copy_stands_in_for_its_damaged_log(data_dir, synced_env):
    paths = record_both(data_dir, synced_env)
    robot = paths[0]
    whole = robot.read_bytes()
    robot.write_bytes(whole[: len(whole) // 2])  # cut off, as by a power cut
    assert collect("recover", str(robot)).returncode == 0
    files = session_files(data_dir, SessionId.parse(SESSION))
    assert [p.name for p in files] == [f"{SESSION}.recovered.mcap", f"{SESSION}.laptop.mcap"]
    belt = read_session(files).streams["belt"]
    # the laptop's whole 12 s, more than the recovered half of the robot's 17 s
    assert belt.host == "laptop" and len(belt) == 12 * 20


def test_logs_of_different_sessions_are_not_merged(data_dir, synced_env):
    from tests.log_surgery import copy_log, renamed

    robot, laptop = record_both(data_dir, synced_env)
    other = "101_breathing-lap_323"
    laptop.unlink()
    copy_log(robot, laptop, metadata=renamed(other, "101", host="laptop"))
    with pytest.raises(LogError) as e:
        read_session([robot, laptop])
    assert str(e.value) == (f"logs of different sessions cannot be merged: {other}, {SESSION}")
