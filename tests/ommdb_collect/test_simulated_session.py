"""`collect run --speed sim`: one session id recorded twice, in two data folders, gives the
same messages, read back with the mcap package's own reader (not the toolkit's)."""

from __future__ import annotations

import hashlib
from datetime import UTC, datetime
from pathlib import Path

from mcap.reader import make_reader

from devices.clock import NS_PER_S, ScaledClock
from devices.simulated_time import SimulatedClock, realtime_origin_ns
from ommdb_collect.fake_rig import fake_rig
from ommdb_collect.rig_choice import session_seed
from protocols.conditions import parse_condition
from tests.conftest import collect

SESSION = ("--condition", "breathing-lap", "--cadence", "4444", "--duration", "30")


def messages(path: Path) -> list[tuple[str, int, int, int, str]]:
    """Every message in file order: topic, sequence, log time, publish time, payload hash."""
    with path.open("rb") as f:
        return [
            (
                channel.topic,
                m.sequence,
                m.log_time,
                m.publish_time,
                hashlib.sha256(m.data).hexdigest(),
            )
            for _schema, channel, m in make_reader(f).iter_messages(log_time_order=False)
        ]


def record(data: Path, participant: str, *extra: str) -> Path:
    done = collect(
        *("run", "--rig", "fake", "--speed", "sim", "--yes", "--participant", participant),
        *SESSION,
        *("--data", str(data)),
        *extra,
    )
    assert done.returncode == 0, done.stderr
    return data / "raw" / participant / f"{participant}_breathing-lap_4444.mcap"


def test_one_session_recorded_twice_gives_identical_message_streams(tmp_path):
    first = messages(record(tmp_path / "a", "101"))
    again = messages(record(tmp_path / "b", "101"))
    assert len(first) > 3000
    assert {m[0] for m in first} >= {"/camera/image", "/imu", "/belt/force", "/session/event"}
    assert first == again
    other = messages(record(tmp_path / "c", "102"))  # another participant: another session
    assert [m[4] for m in other if m[0] == "/belt/force"] != [
        m[4] for m in first if m[0] == "/belt/force"
    ]


def test_the_session_starts_at_the_simulated_instant_its_id_gives(tmp_path):
    path = record(tmp_path / "a", "101")
    first_log_ns = min(m[2] for m in messages(path))
    origin = realtime_origin_ns(session_seed("101_breathing-lap_4444"))
    assert first_log_ns == origin
    assert datetime.fromtimestamp(origin / 1e9, UTC).year == 2030


def test_a_lap_scene_has_room_for_all_of_its_shake():
    """The scene holds the view still past its bound. A lap's tilt turns the view by up to
    its waves' amplitudes summed, which passed a fixed 3 px (round 36's recordings: in 8 of
    48 lap sessions, on up to 2.8% of their frames)."""
    beyond = []
    for seed in range(40):
        rig = fake_rig(SimulatedClock(seed), parse_condition("not-breathing-lap"), "101", seed)
        camera = rig.sensors[0]
        world = camera.offsets_px.__self__
        stamps = range(world.origin_ns, world.origin_ns + 90 * NS_PER_S, NS_PER_S // 10)
        most = max(max(abs(dx), abs(dy)) for _, dx, dy in map(camera.offsets_px, stamps))
        assert most <= camera.scene.max_view_px, seed
        beyond.append(most > 3)
    assert any(beyond)  # the case the bound is for


def test_the_camera_encodes_up_front_only_on_a_host_clock():
    """At real or scaled speed every picture of a still view is encoded at open, to keep
    30 fps; a simulated clock waits for the camera, so it encodes each picture when first
    shown, the same bytes. A moving view has too many poses to encode ahead."""
    cameras = {
        (name, condition): fake_rig(clock, parse_condition(condition), "101", 7).sensors[0]
        for name, clock in (("sim", SimulatedClock(7)), ("10x", ScaledClock(10.0)))
        for condition in ("not-breathing-table", "breathing-lap")
    }
    for camera in cameras.values():
        camera.open()
    counts = {key: camera.scene.distinct_frames for key, camera in cameras.items()}
    assert counts == {
        ("sim", "not-breathing-table"): 0,
        ("10x", "not-breathing-table"): 14 * 16 + 1,  # the person -8..6 px, in sixteenths
        ("sim", "breathing-lap"): 0,
        ("10x", "breathing-lap"): 0,
    }
    offsets = (-3.25, 0.0, 0.0)
    sim, scaled = cameras["sim", "not-breathing-table"], cameras["10x", "not-breathing-table"]
    assert sim.scene.render(*offsets) == scaled.scene.render(*offsets)
