"""Fake sessions for the benches, recorded in simulated time by `collect run`, a few at a time.

Each session is its own `collect` process, forked from the tests' fork server, which imported
the command line once (tests/cli_process.py): a bench that records 24 sessions no longer pays
24 times for Python importing the same modules (0.5-0.8 s of CPU each)."""

from __future__ import annotations

import sys
from collections.abc import Iterable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the repo, for tests/
from tests import cli_process

SESSION_TIMEOUT_S = 1800  # a 10-minute session in simulated time takes about a minute here


def record(
    folder: Path,
    sessions: Iterable[tuple[str, str, str]],
    rig: str = "fake",
    at_once: int = 4,
    extra: tuple[str, ...] = (),
) -> None:
    """Record (participant, condition, cadence) sessions into the data folder `folder`."""

    def one(session: tuple[str, str, str]) -> None:
        participant, condition, cadence = session
        done = cli_process.run(
            *("collect", "run", "--rig", rig, "--speed", "sim", "--yes"),
            *("--condition", condition, "--cadence", cadence),
            *("--participant", participant, "--data", str(folder), *extra),
            timeout=SESSION_TIMEOUT_S,
        )
        if done.returncode != 0:
            raise SystemExit(f"recording {session} failed: {done.stderr.strip().splitlines()[-1:]}")

    with ThreadPoolExecutor(at_once) as pool:
        list(pool.map(one, sessions))
