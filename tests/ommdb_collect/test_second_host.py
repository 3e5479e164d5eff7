"""`collect record` on a second host, and the reader merging both logs on realtime."""

import os
import sys

import pytest

from ommdb_collect.log.merge import MergedSession, session_files
from ommdb_collect.log.reader import LogError
from ommdb_collect.session import SessionId
from tests.conftest import collect, record_fake

SESSION = "101_breathing-lap_4444"


def record_both(data_dir, env):
    record_fake(data_dir, "101", "breathing-lap", "4444", "--duration", "12", env=env)
    laptop = collect(
        "record",
        "--rig",
        "fake",
        "--speed",
        "50",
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
    with MergedSession(paths) as merged:
        assert all(m.clock_synchronised for m in merged.metadata)
        assert merged.metadata[1].protocol == {} and merged.metadata[1].session_id == SESSION
        belt = list(merged.messages(["/belt/force"]))
    times = [hm.message.log_time_ns for hm in belt]
    assert times == sorted(times)
    per_file = {}
    for hm in belt:
        per_file[hm.message.sequence] = per_file.get(hm.message.sequence, 0) + 1
    assert max(per_file.values()) == 2  # both hosts' belts are in the one timeline
    assert len(belt) > 2 * 12 * 20 * 0.95


def test_a_host_file_is_never_overwritten(data_dir, synced_env):
    record_both(data_dir, synced_env)
    again = collect(
        "record",
        "--rig",
        "fake",
        "--speed",
        "50",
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
    # no chronyc on this PATH: the fake rig records with clock_synchronised = false
    env = {**os.environ, "PATH": f"{os.path.dirname(sys.executable)}:/usr/bin:/bin"}
    paths = record_both(data_dir, env)
    with pytest.raises(LogError, match="unsynchronised clock"):
        MergedSession(paths)
    with MergedSession(paths[:1]) as one:  # a single host needs no agreement
        assert len(list(one.messages(["/protocol/cue"]))) == 3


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
    with MergedSession(files) as merged:
        assert len(list(merged.messages(["/belt/force"]))) > 12 * 20
