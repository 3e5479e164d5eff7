"""A real Label Studio on 127.0.0.1 for the labeling tests, from the separate venv that
scripts/setup makes (the server pins many packages of its own)."""

from __future__ import annotations

import os
import secrets
import socket
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import httpx
import pytest

from tests import cli_process

REPO = Path(__file__).resolve().parents[2]
LS_EXE = REPO / ".venv-ls" / "bin" / "label-studio"
START_SCRIPT = REPO / "scripts" / "label-studio"  # the demo's and the benchmark's start too
START_TIMEOUT_S = 240


@dataclass(frozen=True)
class Server:
    url: str
    token: str
    home: Path
    admin: str
    password: str

    def env(self, **extra: str) -> dict[str, str]:
        return {
            **os.environ,
            "LABEL_STUDIO_URL": self.url,
            "LABEL_STUDIO_API_KEY": self.token,
            **extra,
        }


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="session")
def label_studio(tmp_path_factory) -> Server:
    if not LS_EXE.exists():
        pytest.fail(f"{LS_EXE} is missing: run scripts/setup (it installs Label Studio)")
    home = tmp_path_factory.mktemp("label-studio")
    port, token, password = free_port(), secrets.token_hex(20), secrets.token_hex(8)
    env = {**os.environ, "LABEL_STUDIO_API_KEY": token, "LABEL_STUDIO_PASSWORD": password}
    proc = subprocess.Popen(
        [str(START_SCRIPT), str(home), str(port)], env=env, stdin=subprocess.DEVNULL
    )
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + START_TIMEOUT_S
    while True:
        if proc.poll() is not None:
            pytest.fail(f"Label Studio exited ({proc.returncode}); see {home / 'server.log'}")
        try:
            if httpx.get(f"{url}/health", timeout=2).status_code == 200:
                break
        except httpx.HTTPError:
            pass
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail(
                f"Label Studio did not start in {START_TIMEOUT_S} s; see {home / 'server.log'}"
            )
        time.sleep(0.25)
    yield Server(url, token, home, "admin@ommdb.local", password)
    proc.terminate()
    try:
        proc.wait(30)
    except subprocess.TimeoutExpired:
        proc.kill()


def label(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    """`python -m ommdb_label ARGS`, forked from a process that imported it once."""
    return cli_process.run("label", *args, timeout=300, env=env)
