"""`scripts/fake-study` (the study the model is measured on) refuses a bad argument in one
line and exit 2, before it records or creates anything."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "fake-study"


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["--first", "0x"], "--first 0x: give a participant id of digits, such as 301"),
        (["--first", "030"], "--first 030: give a participant id of digits, such as 301"),
        (["--first"], "--first needs a participant id, such as 301"),
        (["--off-cue", "2"], "--off-cue 2: give a share from 0 to 1, such as 0.5"),
    ],
)
def test_a_bad_argument_is_one_line_and_creates_nothing(tmp_path, args, says):
    out = tmp_path / "study"
    done = subprocess.run([SCRIPT, out, "2", *args], capture_output=True, text=True, timeout=30)
    assert done.returncode == 2
    assert done.stderr.splitlines() == [f"scripts/fake-study: {says}"]
    assert not out.exists()
