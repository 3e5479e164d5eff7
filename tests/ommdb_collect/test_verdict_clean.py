"""No false retake: 40 clean fake sessions, every condition, 20 s and 90 s, participants who
follow the cue and participants who depart from it, are all judged usable (the figures per
condition: bench/bench_verdict.py, docs/study-day.md)."""

from __future__ import annotations

import json

import pytest

from tests.conftest import REPO_RIGS, record_fake
from tests.ommdb_collect.mcap_read import read_raw

CONDITIONS = ("breathing-lap", "breathing-table", "not-breathing-lap", "not-breathing-table")
PEOPLE = {"501": (), "502": (), "503": ()}
PEOPLE |= {p: ("--rig", str(REPO_RIGS / "fake-off-cue.toml")) for p in ("551", "552")}


@pytest.mark.slow
@pytest.mark.parametrize("seconds", [20, 90])
def test_clean_sessions_are_never_told_to_retake(tmp_path, seconds):
    data = tmp_path / "data"
    retakes, camera_r = [], {c: [] for c in CONDITIONS}
    for participant, rig in PEOPLE.items():
        for condition in CONDITIONS:
            record_fake(data, participant, condition, "4444", "--duration", str(seconds), *rig)
            path = data / "raw" / participant / f"{participant}_{condition}_4444.mcap"
            verdict = json.loads(read_raw(path)[1][-1]["verdict"])
            if not verdict["usable"]:
                retakes.append((path.stem, verdict["reasons"]))
            camera_r[condition].append(verdict["measures"].get("camera_belt_r"))
    assert retakes == []
    judged = [r for rs in camera_r.values() for r in rs if r is not None]
    assert len(judged) >= (20 if seconds == 90 else 0)  # 20 s sessions have too few frames
