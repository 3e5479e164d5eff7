"""`collect run` on the fake rig, end to end, read back with the plain mcap reader."""

import hashlib
import io
import itertools
import json

import numpy as np
import pytest
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from PIL import Image

from protocols.cadence import parse_cadence
from protocols.schedule import build_schedule
from tests.conftest import collect
from tests.ommdb_collect.mcap_read import cue_ns, json_payloads, read_raw
from tests.ommdb_collect.mcap_read import events as events_of

ALL_TOPICS = {
    "/camera/image",
    "/imu",
    "/motor/body",
    "/belt/force",
    "/protocol/cue",
    "/clock/tracking",
    "/session/event",
}
METADATA_KEYS = {
    "session_id",
    "participant",
    "condition",
    "cadence",
    "planned_duration_s",
    "protocol",
    "rig",
    "rig_profile",
    "devices",
    "host",
    "software_version",
    "started_ns",
    "ended_ns",
    "completed",
    "end_reason",
}
# Simulated time: every wait ends at its instant, whatever the host's load, so the counts
# and times below are exact.
RUN = ["run", "--rig", "fake", "--speed", "sim", "--yes"]


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    data = tmp_path_factory.mktemp("run") / "data"
    done = collect(
        *RUN,
        "--condition",
        "breathing-lap",
        "--cadence",
        "4444",
        "--participant",
        "101",
        "--data",
        str(data),
    )
    assert done.returncode == 0, done.stderr
    path = data / "raw" / "101" / "101_breathing-lap_4444.mcap"
    topics, metadata, summary = read_raw(path)
    return {
        "data": data,
        "path": path,
        "topics": topics,
        "metadata": metadata,
        "summary": summary,
        "stdout": done.stdout,
    }


def cadence_window(topics):
    cues = json_payloads(topics["/protocol/cue"])
    t0, _ = cue_ns(cues[0])
    return t0, t0 + 90 * 10**9


def in_window(rows, window):
    return [r for r in rows if window[0] <= r[2] < window[1]]


def test_the_session_lasts_exactly_countdown_breathing_and_the_return_to_rest(session):
    final = session["metadata"][-1]
    assert "101_breathing-lap_4444: completed" in session["stdout"]
    assert int(final["ended_ns"]) - int(final["started_ns"]) == (3 + 90 + 2) * 10**9


def test_all_channels_and_rates(session):
    topics = session["topics"]
    assert set(topics) == ALL_TOPICS
    window = cadence_window(topics)
    # a frame period of 33333333 ns puts the 2701st frame 90 ns inside the 90 s; a sensor's
    # exposure jitter (20 us) may move the first or the last one out
    assert 2700 <= len(in_window(topics["/camera/image"], window)) <= 2701
    assert len(in_window(topics["/belt/force"], window)) == 20 * 90
    assert len(in_window(topics["/imu"], window)) == 24 * 90
    assert len(in_window(topics["/motor/body"], window)) == 21 * 90
    assert len(in_window(topics["/clock/tracking"], window)) == 90 // 5
    assert len(topics["/clock/tracking"]) == 95 // 5 + 1  # from the first, at recording start


def test_camera_frames_are_compressed_images_of_valid_jpegs(session):
    frames = session["topics"]["/camera/image"]
    for _seq, _log, publish, data in frames[:: len(frames) // 40]:
        msg = CompressedImage()
        msg.ParseFromString(data)
        assert msg.format == "jpeg" and msg.frame_id == "camera"
        assert msg.timestamp.seconds * 10**9 + msg.timestamp.nanos == publish
        image = Image.open(io.BytesIO(msg.data))
        image.load()
        assert image.format == "JPEG" and image.size == (640, 360)


def test_sequences_contiguous_and_publish_time_non_decreasing(session):
    for topic, rows in session["topics"].items():
        rows = sorted(rows, key=lambda r: r[0])
        assert [r[0] for r in rows] == list(range(len(rows))), topic
        publish = [r[2] for r in rows]
        assert all(b >= a for a, b in itertools.pairwise(publish)), topic
        assert all(r[1] >= r[2] for r in rows if topic != "/protocol/cue"), (
            topic
        )  # logged after taken


def test_belt_timestamps_are_start_plus_i_periods(session):
    rows = sorted(session["topics"]["/belt/force"])
    publish = np.array([r[2] for r in rows])
    assert set(np.diff(publish)) == {50_000_000}


def test_cues_are_exactly_the_4444_schedule(session):
    cues = json_payloads(sorted(session["topics"]["/protocol/cue"]))
    planned = build_schedule(parse_cadence("4444"), 90.0)
    t0, _ = cue_ns(cues[0])
    assert [(c["index"], c["cycle"], c["phase"]) for c in cues] == [
        (p.index, p.cycle, p.phase.value) for p in planned
    ]
    for c, p in zip(cues, planned, strict=False):
        planned, actual = cue_ns(c)
        assert planned == t0 + round(p.start_s * 1e9)
        assert c["planned_duration_s"] == p.duration_s
        assert actual == planned  # simulated time: a cue is played at its instant


def test_session_metadata_complete(session):
    records = session["metadata"]
    assert len(records) == 2  # one at the start, the final one at the end
    first, final = records
    assert first["completed"] == "false" and first["end_reason"] == "recording"
    assert set(final) >= METADATA_KEYS
    assert final["completed"] == "true" and final["end_reason"] == "completed"
    assert final["simulated_time"] == "true" and float(final["speed"]) == 1.0
    assert final["clock_synchronised"] in ("true", "false")
    assert json.loads(final["drops"]) == {
        d: 0 for d in ("camera", "imu", "motor", "belt", "tracking")
    }
    assert final["session_id"] == "101_breathing-lap_4444"
    assert (final["participant"], final["condition"], final["cadence"]) == (
        "101",
        "breathing-lap",
        "4444",
    )
    assert float(final["planned_duration_s"]) == 90.0
    assert int(final["ended_ns"]) - int(final["started_ns"]) > 90e9
    events = events_of(sorted(session["topics"]["/session/event"], key=lambda r: r[1]))
    countdown = next(
        r
        for r, e in zip(
            sorted(session["topics"]["/session/event"], key=lambda r: r[1]), events, strict=True
        )
        if e["kind"] == "countdown"
    )
    # the protocol starts as soon as recording does, waiting on no device
    assert countdown[1] == int(final["started_ns"])
    protocol = json.loads(final["protocol"])
    assert protocol["phase_durations_s"] == {
        "inhale": 4,
        "top-hold": 4,
        "exhale": 4,
        "bottom-hold": 4,
    }
    devices = json.loads(final["devices"])
    assert {"camera", "imu", "motor", "belt", "tracking"} <= set(devices)
    assert all(devices[d]["serial"] for d in ("camera", "imu", "motor", "belt"))


def test_motor_follows_the_cadence(session):
    topics = session["topics"]
    motor = sorted(topics["/motor/body"], key=lambda r: r[2])
    t = np.array([r[2] for r in motor])
    pos = np.array([p["position_mm"] for p in json_payloads(motor)])
    for cue in json_payloads(topics["/protocol/cue"]):
        end = cue_ns(cue)[0] + cue["planned_duration_s"] * 1e9
        if cue["planned_duration_s"] < 4:
            continue
        at_end = pos[np.searchsorted(t, end - 0.15e9)]
        if cue["phase"] in ("inhale", "top-hold"):
            assert at_end > 15.5, cue
        else:
            assert at_end < 1.5, cue
    assert pos.max() == pytest.approx(17.0, abs=0.3)


def test_not_breathing_motor_stays_at_rest_and_a_retake_never_overwrites(data_dir):
    args = [
        *RUN,
        "--condition",
        "not-breathing-table",
        "--cadence",
        "323",
        "--participant",
        "7",
        "--duration",
        "9",
        "--data",
        str(data_dir),
    ]
    assert collect(*args).returncode == 0
    first = data_dir / "raw" / "7" / "7_not-breathing-table_323.mcap"
    digest = hashlib.sha256(first.read_bytes()).hexdigest()
    again = collect(*args)
    assert again.returncode == 0, again.stderr
    second = data_dir / "raw" / "7" / "7_not-breathing-table_323_r2.mcap"
    assert second.exists() and "7_not-breathing-table_323_r2" in again.stdout
    assert hashlib.sha256(first.read_bytes()).hexdigest() == digest
    topics, metadata, _ = read_raw(second)
    assert metadata[-1]["session_id"] == "7_not-breathing-table_323_r2"
    motor = json_payloads(topics["/motor/body"])
    assert max(abs(m["position_mm"]) for m in motor) < 0.1
    assert {m["goal_mm"] for m in motor} == {0.0}
    cues = json_payloads(topics["/protocol/cue"])
    assert len(cues) == 4  # 9 s of 3-2-3 with a 1 s hold


@pytest.mark.parametrize(
    ("option", "value", "listed"),
    [
        (
            "--condition",
            "breathing-sofa",
            "not-breathing-table, not-breathing-lap, breathing-table, breathing-lap",
        ),
        ("--cadence", "333", "323, 4444, 535"),
        ("--participant", "10/1", "letters or digits"),
        ("--participant", "101_a", "letters or digits"),
        ("--speed", "0", "more than 0"),
        ("--speed", "inf", "at most 1000"),
        ("--duration", "nan", "more than 0"),
        ("--duration", "-1", "more than 0"),
        ("--duration", "abc", "valid number"),
        ("--brief-hold", "nan", "at most 10"),
        ("--max-offset-ms", "nan", "more than 0"),
        ("--bogus", "1", "No such option"),
    ],
)
def test_bad_values_give_one_line_exit_2_and_no_file(data_dir, option, value, listed):
    values = {"--condition": "breathing-lap", "--cadence": "4444", "--participant": "101"}
    values[option] = value
    flat = [x for kv in values.items() for x in kv]
    done = collect(*RUN, *flat, "--data", str(data_dir))
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith("error: ") and listed in lines[0]
    assert value in lines[0] or option in lines[0]
    assert not data_dir.exists()


def test_a_missing_option_is_one_line_exit_2(data_dir):
    done = collect(
        "run", "--yes", "--cadence", "4444", "--participant", "1", "--data", str(data_dir)
    )
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "error: Missing option '--condition' (or --next, the plan's next session)"
    ]


def test_inspect_text_and_json(session):
    path = session["path"]
    text = collect("inspect", str(path))
    assert text.returncode == 0
    for topic in ALL_TOPICS:
        assert topic in text.stdout
    assert "101_breathing-lap_4444" in text.stdout
    done = collect("inspect", "--json", str(path))
    assert done.returncode == 0
    report = json.loads(done.stdout)
    channels = {c["topic"]: c for c in report["channels"]}
    assert set(channels) == ALL_TOPICS
    assert channels["/belt/force"]["count"] == len(session["topics"]["/belt/force"])
    assert channels["/belt/force"]["mean_rate_hz"] == pytest.approx(20.0, abs=0.01)
    assert channels["/belt/force"]["largest_gap_s"] == pytest.approx(0.05)
    assert channels["/camera/image"]["mean_rate_hz"] == pytest.approx(30.0, rel=0.02)
    assert all(c["sequence_gaps"] == 0 for c in channels.values())
    assert report["metadata"]["completed"] is True
    assert report["metadata"]["session_id"] == "101_breathing-lap_4444"


def test_unwritable_data_folder_is_one_line_exit_1(tmp_path):
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("a file where the data folder should be")
    done = collect(
        *RUN,
        "--condition",
        "breathing-lap",
        "--cadence",
        "4444",
        "--participant",
        "101",
        "--data",
        str(blocker),
    )
    assert done.returncode == 1
    errors = [line for line in done.stderr.splitlines() if line.startswith("error")]
    assert len(errors) == 1 and "not-a-folder" in errors[0] and "--data" in errors[0]
    assert "Traceback" not in done.stderr
    assert blocker.read_text() == "a file where the data folder should be"


def test_inspect_bad_file_one_line_exit_1(tmp_path):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    done = collect("inspect", str(junk))
    assert done.returncode == 1
    assert len(done.stderr.strip().splitlines()) == 1 and "junk.mcap" in done.stderr
    missing = collect("inspect", str(tmp_path / "none.mcap"))
    assert missing.returncode == 1 and "none.mcap" in missing.stderr


def test_debug_shows_the_cause_after_the_one_line(tmp_path):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    plain = collect("inspect", str(junk))
    debug = collect("--debug", "inspect", str(junk))
    assert plain.returncode == debug.returncode == 1
    first = plain.stderr.strip().splitlines()
    assert len(first) == 1 and first[0].startswith("error: ") and "Traceback" not in plain.stderr
    lines = debug.stderr.strip().splitlines()
    assert lines[0] == first[0] and lines[1] == "Traceback (most recent call last):"
    assert "The above exception was the direct cause" in debug.stderr  # the cause is kept
    assert lines[-1].startswith("ommdb_collect.log.errors.LogError: ")
