"""Fake sessions for the benches, recorded in simulated time by `collect run`, a few at a time."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterable
from pathlib import Path


def record(
    folder: Path,
    sessions: Iterable[tuple[str, str, str]],
    rig: str = "fake",
    at_once: int = 4,
    extra: tuple[str, ...] = (),
) -> None:
    """Record (participant, condition, cadence) sessions into the data folder `folder`."""
    pending = list(sessions)
    while pending:
        batch, pending = pending[:at_once], pending[at_once:]
        jobs = [
            subprocess.Popen(
                [
                    *(sys.executable, "-m", "ommdb_collect", "run", "--rig", rig),
                    *("--speed", "sim", "--yes", "--condition", condition, "--cadence", cadence),
                    *("--participant", participant, "--data", str(folder), *extra),
                ],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
                text=True,
            )
            for participant, condition, cadence in batch
        ]
        for job, session in zip(jobs, batch, strict=True):
            _, err = job.communicate()
            if job.returncode != 0:
                raise SystemExit(f"recording {session} failed: {err.strip().splitlines()[-1:]}")
