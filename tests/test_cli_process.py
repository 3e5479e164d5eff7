"""The tests' forked command lines (tests/cli_process.py) behave as a new interpreter does:
the same exit code, stdout and stderr, with the caller's environment and working folder."""

from __future__ import annotations

import os
import subprocess

import pytest

from tests import cli_process

CASES = [  # tool, arguments, exit code
    ("label", ("--version",), 0),
    ("collect", ("run", "--cadence", "12"), 2),  # the usage error names `python -m ommdb_collect`
    ("collect", ("status", "--help"), 0),
    # found in the working folder: the plot that is never overwritten
    ("label", ("preview", "101_breathing-lap_4444", "--plot", "kept.png"), 2),
    ("label", ("build", "--out", "o", "--version", "1"), 2),
    ("model", ("train", "no-release", "--folds", "random", "--out", "o"), 2),
]


@pytest.mark.parametrize(("tool", "args", "code"), CASES, ids=[" ".join(c[1]) for c in CASES])
def test_a_forked_run_exits_and_prints_as_a_spawned_one(tool, args, code, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "kept.png").write_bytes(b"a plot")
    forked = cli_process.run(tool, *args)
    spawned = cli_process.spawned(tool, *args)
    assert forked.returncode == spawned.returncode == code, forked.stderr
    assert (forked.stdout, forked.stderr) == (spawned.stdout, spawned.stderr)
    assert "Traceback" not in forked.stderr


def test_the_run_works_in_the_callers_folder_not_the_servers(tmp_path, monkeypatch):
    assert cli_process.run("label", "--version").returncode == 0  # the server has started
    monkeypatch.chdir(tmp_path)
    (tmp_path / "mine.png").write_bytes(b"a plot")
    done = cli_process.run("label", "preview", "101_breathing-lap_4444", "--plot", "mine.png")
    assert done.returncode == 2 and "mine.png exists; nothing is overwritten" in done.stderr


def test_the_run_sees_the_environment_it_is_given_and_no_other(tmp_path, monkeypatch):
    """`label build` asks for the pseudonym key before it reads the data folder."""
    monkeypatch.delenv("OMMDB_PSEUDONYM_KEY", raising=False)
    (tmp_path / "data").mkdir()
    args = ("build", "--data", str(tmp_path / "data"), "--out", str(tmp_path / "o"))
    args += ("--version", "1.0.0")
    without = cli_process.run("label", *args)
    assert without.returncode == 1 and "set OMMDB_PSEUDONYM_KEY" in without.stderr
    keyed = cli_process.run("label", *args, env={**os.environ, "OMMDB_PSEUDONYM_KEY": "ab" * 32})
    assert keyed.returncode == 1 and "participants.tsv: cannot read" in keyed.stderr
    monkeypatch.setenv("OMMDB_PSEUDONYM_KEY", "cd" * 32)  # set here, after the server started
    assert "participants.tsv" in cli_process.run("label", *args).stderr
    assert not (tmp_path / "o").exists()


def test_a_run_past_its_timeout_is_killed(tmp_path):
    """Killed, not waited for: a 90 s session at real speed is stopped at 1 s, so its log
    never gets the closing magic bytes that a finished MCAP file ends with."""
    with pytest.raises(subprocess.TimeoutExpired):
        cli_process.run(
            *("collect", "run", "--rig", "fake", "--speed", "1", "--yes", "--participant", "901"),
            *("--condition", "breathing-lap", "--cadence", "4444", "--data", str(tmp_path)),
            timeout=1,
        )
    (log,) = tmp_path.glob("raw/901/*.mcap")
    assert not log.read_bytes().endswith(b"\x89MCAP0\r\n")
