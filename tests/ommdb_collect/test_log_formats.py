"""Readers keep reading logs of the first format (tests/fixtures/log-format-1.mcap)."""

from pathlib import Path

from ommdb_collect.log.session import read_session
from ommdb_collect.log.vocabulary import NO_CUE, PHASES

FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "log-format-1.mcap"
START = 1_765_000_000_000_000_000


def test_a_first_format_log_loads_with_its_cues_and_events():
    session = read_session([FIXTURE], frames=True)
    assert str(session.id) == "900_breathing-table_4444" and session.metadata.completed
    assert {name: len(s) for name, s in session.streams.items()} == {
        "belt": 200,
        "imu": 20,
        "motor": 20,
        "camera": 6,
    }
    assert len(session.frames) == 6 and all(f.startswith(b"\xff\xd8") for f in session.frames)
    first, second = session.cues
    assert second.phase == "top-hold"
    assert (first.phase, first.planned_start_ns, first.actual_start_ns) == (
        "inhale",
        START + 10**9,
        START + 10**9 + 1000,
    )
    timeline = session.cue_timeline()
    at = [START + 2 * 10**9, START + 6 * 10**9, START + 9 * 10**9 + 2000]
    assert [PHASES[c] if c != NO_CUE else None for c in timeline.at(at)] == [
        "inhale",
        "top-hold",
        None,
    ]
    kinds = [(e.event.kind, e.event.fields) for e in session.events]
    assert kinds[1] == ("stall", {"device": "belt", "duration_s": 0.8})
    assert kinds[2][1]["planned_ns"] == START + 9 * 10**9
