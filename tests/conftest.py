import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests import cli_process

REPO_RIGS = Path(__file__).resolve().parents[1] / "rigs"


def collect(
    *args: str, timeout: float = 120, env: dict | None = None
) -> subprocess.CompletedProcess:
    """`python -m ommdb_collect ARGS`, forked from a process that imported it once."""
    return cli_process.run("collect", *args, timeout=timeout, env=env)


def collect_popen(*args: str) -> subprocess.Popen:
    """`collect` as a process to signal or kill mid-session."""
    return subprocess.Popen(
        [sys.executable, "-m", "ommdb_collect", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def record_fake(
    data: Path, participant: str, condition: str, cadence: str, *extra: str, env: dict | None = None
) -> subprocess.CompletedProcess:
    """One fake session in simulated time (`extra`: e.g. --duration 20); it must succeed."""
    done = collect(
        "run",
        "--rig",
        "fake",
        "--speed",
        "sim",
        "--yes",
        "--condition",
        condition,
        "--cadence",
        cadence,
        "--participant",
        participant,
        "--data",
        str(data),
        *extra,
        env=env,
    )
    assert done.returncode == 0, done.stderr
    return done


SYNCED = (
    "C0A80001,laptop.local,3,1765630000.123456789,-0.000042000,0.000010000,0.000051000,"
    "-12.345,0.001,0.050,0.000300000,0.000200000,64.2,Normal"
)
UNSYNCED = (
    "00000000,,0,0.000000000,0.000000000,0.000000000,0.000000000,0.000,0.000,0.000,"
    "1.000000000,1.000000000,0.0,Not synchronised"
)


def fake_chronyc(folder: Path, line: str | None, exit_code: int = 0, stderr: str = "") -> dict:
    """A `chronyc` on PATH that prints one `-c tracking` line; returns the env to use."""
    folder.mkdir(parents=True, exist_ok=True)
    script = folder / "chronyc"
    body = f"echo '{line}'\n" if line is not None else ""
    err = f"echo '{stderr}' >&2\n" if stderr else ""
    script.write_text(f"#!/bin/sh\n{body}{err}exit {exit_code}\n")
    script.chmod(0o755)
    return {**os.environ, "PATH": f"{folder}{os.pathsep}{os.environ['PATH']}"}


@pytest.fixture
def synced_env(tmp_path: Path) -> dict:
    return fake_chronyc(tmp_path / "bin", SYNCED)


@pytest.fixture
def data_dir(tmp_path: Path) -> Path:
    return tmp_path / "data"
