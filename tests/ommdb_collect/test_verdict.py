"""The post-session verdict: each reason is produced by a fake-rig fault and said in one
line; a clean fake session is usable."""

from __future__ import annotations

import pytest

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
        ("not-breathing-lap", "belt_worn = false", (), "belt not following the cues (r = 0.0"),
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
    ids=["clean-lap", "clean-table", "out-of-frame", "belt-off", "rate", "stall", "clock"],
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
        assert line == "verdict: usable"
        assert '"usable": true' in stored
    else:
        assert line.startswith("verdict: retake advised: ") and reason in line
        assert '"usable": false' in stored and reason in stored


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
