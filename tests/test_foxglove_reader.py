"""A session log read by Foxglove's own TypeScript MCAP library (@mcap/core, @mcap/support,
protobufjs, pinned in tests/foxglove/package.json), as the viewer reads it: every channel's
schema passes the viewer's JSON-schema rules, every message decodes, no JSON integer is
beyond 2^53. The same reader finds exactly the problems of the first log format."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from tests.conftest import record_fake

HERE = Path(__file__).resolve().parent
CHECKER = HERE / "foxglove" / "check_log.mjs"
FIXTURE = HERE / "fixtures" / "log-format-1.mcap"


def foxglove_read(log: Path) -> tuple[int, dict]:
    node = shutil.which("node")
    if node is None or not (HERE / "foxglove" / "node_modules" / "@mcap" / "core").exists():
        pytest.fail(
            "needs Node.js and the pinned reader: npm install --prefix tests/foxglove "
            "(scripts/setup does both)"
        )
    done = subprocess.run(
        [node, str(CHECKER), str(log)], capture_output=True, text=True, timeout=120
    )
    return done.returncode, json.loads(done.stdout)


def test_a_fresh_session_opens_whole_in_foxglove(tmp_path):
    data = tmp_path / "data"
    record_fake(data, "101", "breathing-lap", "4444", "--duration", "20")
    code, report = foxglove_read(data / "raw" / "101" / "101_breathing-lap_4444.mcap")
    assert report["problems"] == [] and code == 0
    channels = report["channels"]
    assert set(channels) == {
        "/camera/image",
        "/imu",
        "/motor/body",
        "/belt/force",
        "/protocol/cue",
        "/clock/tracking",
        "/session/event",
    }
    assert channels["/camera/image"]["schema"] == "foxglove.CompressedImage"
    assert channels["/session/event"]["schema"] == "foxglove.Log"
    assert channels["/camera/image"]["messages"] > 20 * 30 * 0.98
    assert all(c["messages"] > 0 for c in channels.values())


def test_the_first_log_format_is_what_the_viewer_rejected():
    code, report = foxglove_read(FIXTURE)
    assert code == 1
    assert report["problems"] == [
        '/protocol/cue: ommdb.Cue.phase: no usable "type" (undefined)',
        "/protocol/cue: integer beyond 2^53 in planned_start_ns, actual_start_ns",
        '/session/event: ommdb.SessionEvent.fields: an object without "properties"',
        "/session/event: integer beyond 2^53 in planned_ns",
    ]
