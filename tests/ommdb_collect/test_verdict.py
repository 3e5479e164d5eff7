"""The post-session verdict: each reason is produced by a fake-rig fault and said in one
line; a clean fake session is usable."""

from __future__ import annotations

import json
import re
from dataclasses import replace

import numpy as np
import pytest

from ommdb_collect.log.layout import SessionId
from ommdb_collect.log.records import EventRecord
from ommdb_collect.log.session import TimedEvent, load_session
from ommdb_collect.verdict import judge
from tests.conftest import REPO_RIGS, record_fake
from tests.ommdb_collect.mcap_read import read_raw


def profile(tmp_path, body: str) -> str:
    path = tmp_path / "fault.toml"
    path.write_text(f"[fake]\n{body}\n")
    return str(path)


@pytest.mark.parametrize(
    ("condition", "fault", "extra", "reason"),
    [
        ("breathing-lap", None, (), None),
        ("not-breathing-table", None, (), None),
        (
            "breathing-table",
            "participant_in_frame = false",
            (),
            "camera does not see breathing motion (r = 0.0",
        ),
        (
            "breathing-lap",
            "participant_in_frame = false\nfollows_cue = 0.0",
            (),
            "camera does not see breathing motion (r = ",
        ),  # judged against the belt, not the cue: off the cue and out of frame
        ("not-breathing-lap", "belt_worn = false", (), "belt shows no breathing (sd 0.0"),
        (
            "not-breathing-table",
            "camera_stall_s = [10.0, 12.0]",
            (),
            "camera at 9",
        ),  # 2 s of 35 s missing
        ("not-breathing-table", "camera_stall_s = [10.0, 12.0]", (), "camera stalled for 2.0 s"),
        (
            "not-breathing-lap",
            "clock_synchronised = false",
            ("--allow-unsynced",),
            "clock not synchronised",
        ),
    ],
    ids=[
        "clean-lap",
        "clean-table",
        "out-of-frame",
        "out-of-frame-off-cue",
        "belt-off",
        "rate",
        "stall",
        "clock",
    ],
)
def test_each_fault_gives_its_reason_and_a_clean_session_is_usable(
    tmp_path, condition, fault, extra, reason
):
    data = tmp_path / "data"
    rig = ("--rig", profile(tmp_path, fault)) if fault else ()
    done = record_fake(data, "101", condition, "4444", "--duration", "30", *rig, *extra)
    line = done.stdout.strip().splitlines()[-1]
    _, metadata, _ = read_raw(data / "raw" / "101" / f"101_{condition}_4444.mcap")
    stored = metadata[-1]["verdict"]
    if reason is None:
        assert line.startswith("verdict: usable (on the cue for ")
        assert '"usable": true' in stored
        # not 0.39-0.53, as when the body's motion was regressed out of the belt too
        assert json.loads(stored)["measures"]["camera_belt_r"] > 0.6
    else:
        assert line.startswith("verdict: retake advised: ") and reason in line
        assert '"usable": false' in stored and reason in stored
    if "camera does not see" in (reason or ""):  # the lap's sway alone reads up to 0.15
        assert json.loads(stored)["measures"]["camera_belt_r"] < 0.2


def test_a_shipped_fault_profile_records_its_fault(tmp_path):
    data = tmp_path / "data"
    rig = str(REPO_RIGS / "fake-camera-stall.toml")
    done = record_fake(data, "101", "breathing-table", "323", "--duration", "30", "--rig", rig)
    assert "camera stalled for 2.0 s" in done.stdout


def test_the_rate_window_is_where_the_streams_delivered():
    """The readers' start and stop are not the streams' fault; a stream late or dead inside
    the window still counts against itself, since the others delivered."""
    import numpy as np

    from ommdb_collect.verdict import delivering_window

    s = 1_000_000_000
    window = (0, 100 * s)
    all_late = [np.arange(2 * s, 99 * s, s // 10), np.arange(3 * s, 98 * s, s // 20)]
    assert delivering_window(window, all_late) == (2 * s, 99 * s - s // 10)
    one_dead = [np.arange(0, 100 * s, s), np.arange(0, 50 * s, s)]
    assert delivering_window(window, one_dead) == (0, 99 * s)
    all_dead = [np.arange(0, 50 * s, s), np.arange(10 * s, 50 * s, s)]
    assert delivering_window(window, all_dead) == (0, 95 * s)  # trimmed 5% at most
    assert delivering_window(window, [np.array([-5 * s, 200 * s])]) == window
    assert delivering_window(window, []) == window


def _verdict(data, participant, condition):
    _, metadata, _ = read_raw(data / "raw" / participant / f"{participant}_{condition}_4444.mcap")
    return json.loads(metadata[-1]["verdict"])


def test_a_participant_off_the_cue_is_usable_and_the_verdict_says_how_much_they_followed(
    tmp_path,
):
    """Clear breathing off the cue is the participant's data, not a fault: usable, with the
    share on the cue, which is lower than for one who follows it."""
    data = tmp_path / "data"
    rig = str(REPO_RIGS / "fake-off-cue.toml")
    shares = {}
    for participant, extra in (("101", ()), ("304", ("--rig", rig)), ("302", ("--rig", rig))):
        done = record_fake(data, participant, "breathing-lap", "4444", "--duration", "60", *extra)
        line = done.stdout.strip().splitlines()[-1]
        assert line.startswith("verdict: usable (on the cue for "), line
        verdict = _verdict(data, participant, "breathing-lap")
        assert verdict["usable"] and verdict["reasons"] == [] and verdict["not_judged"] == []
        shares[participant] = verdict["measures"]["on_cue_share"]
        assert f"{shares[participant]:.0%}" in line
    assert shares["101"] > 0.9
    assert shares["302"] < shares["101"] - 0.1 and shares["304"] < shares["101"] - 0.1, shares


def test_a_belt_off_advises_a_retake_for_the_belt_and_leaves_the_camera_not_judged(tmp_path):
    data = tmp_path / "data"
    rig = ("--rig", profile(tmp_path, "belt_worn = false"))
    record_fake(data, "101", "breathing-table", "4444", "--duration", "30", *rig)
    verdict = _verdict(data, "101", "breathing-table")
    assert len(verdict["reasons"]) == 1 and verdict["reasons"][0].startswith("belt shows no")
    assert verdict["not_judged"] == ["camera (no breathing on the belt to compare it with)"]
    assert "on_cue_share" not in verdict["measures"]


def test_too_few_frames_leave_the_camera_not_judged_not_retaken(tmp_path):
    data = tmp_path / "data"
    done = record_fake(data, "101", "breathing-lap", "4444", "--duration", "8")
    line = done.stdout.strip().splitlines()[-1]
    assert line.startswith("verdict: usable (on the cue for ")
    assert re.search(r"not judged: camera \(1\d s of frames, under 20\)\)$", line), line
    assert "camera_belt_r" not in _verdict(data, "101", "breathing-lap")["measures"]


@pytest.fixture(scope="module")
def follower(tmp_path_factory):
    data = tmp_path_factory.mktemp("follower") / "data"
    record_fake(data, "101", "not-breathing-table", "4444", "--duration", "60")
    return load_session(data, SessionId.parse("101_not-breathing-table_4444"))


def with_belt(session, force):
    belt = session.stream("belt")
    stream = replace(belt, values=force(session.seconds(belt.times_ns))[:, None])
    return replace(session, streams={**session.streams, "belt": stream}, frames=None)


def test_breathing_at_ones_own_pace_all_session_is_usable_and_a_flat_belt_is_not(follower):
    """The same session with the belt replaced: a person who never follows the chimes and
    breathes at 8 breaths a minute throughout (their data: usable, hardly on the cue), and a
    belt that reads flat (a fault: a belt retake). The cue correlation that the verdict used
    to judge the belt by reads near 0 for the first too."""
    own_pace = with_belt(follower, lambda t: 5 + 3 * np.sin(2 * np.pi * t / 7.5))
    verdict = judge(own_pace, {}, (0, 0), True)
    assert verdict.usable and verdict.reasons == []
    assert verdict.measures["on_cue_share"] < 0.5 and verdict.measures["belt_cue_r"] < 0.3
    following = judge(replace(follower, frames=None), {}, (0, 0), True)
    assert following.measures["on_cue_share"] > 0.9
    flat = judge(with_belt(follower, lambda t: 0.3 + 0 * t), {}, (0, 0), True)
    assert not flat.usable and flat.reasons[0].startswith("belt shows no breathing")


def test_missed_body_moves_and_a_servo_fault_advise_a_retake_by_name(follower):
    def event(kind, message, **fields):
        return TimedEvent(0, "ommie", EventRecord(kind, message, fields))

    outages = [
        event("dropout", "body move missed: motor: write failed", device="motor", missed="move"),
        event("dropout", "body move missed: motor: write failed", device="motor", missed="move"),
        event("dropout", "motor: read of 132 failed", device="motor"),  # the rates show it
        event("fault", "motor: hardware error (overload): torque off", device="motor"),
    ]
    session = replace(follower, frames=None, events=[*follower.events, *outages])
    verdict = judge(session, {}, (0, 0), True)
    assert not verdict.usable
    assert verdict.reasons == [
        "robot missed 2 body move(s) (body move missed: motor: write failed)",
        "motor: hardware error (overload): torque off",
    ]
    assert judge(replace(follower, frames=None), {}, (0, 0), True).usable
