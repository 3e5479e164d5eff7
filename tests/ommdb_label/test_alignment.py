"""Stream alignment from the content: the fake rig shifts a stream's stamps by a known amount
(`[fake] shift_ms`), and the check recovers it; `label build` names the shifted sessions and
`label verify` fails a release whose median lag is beyond the bound."""

from __future__ import annotations

import shutil

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from ommdb_collect.log.alignment import lag, places_camera, session_lags
from ommdb_collect.log.layout import SessionId
from ommdb_collect.log.session import load_session
from ommdb_label.cleaning import Cleaned
from ommdb_label.label_store import write_labels
from ommdb_label.phases import DEVIANCE
from ommdb_label.release.build import build_release, report_path
from ommdb_label.release.verify import verify_release
from ommdb_label.truth import true_regions
from tests.conftest import collect, record_fake
from tests.ommdb_label.release_surgery import resum
from tests.ommdb_label.test_release_build import KEY, RELEASE_TOML

CONDITION = "not-breathing-table"  # the cleanest view: no lap sway, no body motion
SHIFTS = {"811": None, "812": "camera = 100", "813": "belt = 200"}


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    root = tmp_path_factory.mktemp("alignment")
    data = root / "data"
    for person, shift in SHIFTS.items():
        rig = ["--rig", "fake"]
        if shift:
            profile = root / f"shift-{person}.toml"
            profile.write_text(f'name = "shifted"\n[fake]\nshift_ms = {{ {shift} }}\n')
            rig = ["--rig", str(profile)]
        record_fake(data, person, CONDITION, "4444", *rig)
        session = f"{person}_{CONDITION}_4444"
        truth = true_regions(load_session(data, SessionId.parse(session)))
        write_labels(data, session, "a@lab", 1, Cleaned([r for r in truth if r.label != DEVIANCE]))
    (data / "participants.tsv").write_text(
        "participant\tage\tgender\tvideo_consent\n"
        + "".join(f"{p}\t30\tmale\tno\n" for p in SHIFTS)
    )
    (data / "release.toml").write_text(RELEASE_TOML)
    return data


def camera_belt(data, person):
    session = load_session(data, SessionId.parse(f"{person}_{CONDITION}_4444"), frames=True)
    (found,) = [g for g in session_lags(session) if g.pair == "camera-belt"]
    return found


# The camera against the belt: 34 table sessions' errors, recorded one at a time, spread from
# -4.1 to +15.5 ms (mean +3.7, sd 5.1); a CI run measured +10.1 (docs/dataset-format.md).
WITHIN_MS = 20
# The IMU against the lap's shake is fast motion, placed within 5 ms.
SHAKE_WITHIN_MS = 10


@pytest.mark.parametrize(("person", "expected_ms"), [("811", 0), ("812", 100), ("813", -200)])
def test_the_check_recovers_a_known_shift(data, person, expected_ms):
    found = camera_belt(data, person)
    assert found.lag_ms == pytest.approx(expected_ms, abs=WITHIN_MS)
    assert found.peak_r > 0.975 and found.state() == ("ok" if expected_ms == 0 else "flagged")


CAMERA_FIRST = {"camera-belt": 1, "camera-motor": 1, "imu-camera": -1}  # the sign of a late camera


@pytest.mark.parametrize(
    "condition", ["not-breathing-table", "breathing-table", "not-breathing-lap", "breathing-lap"]
)
@pytest.mark.parametrize("late_ms", [0, 100])
def test_a_late_camera_is_placed_in_every_condition(tmp_path, condition, late_ms):
    """Each condition has a pair that places the camera: the belt at a still table, the
    motor when the robot breathes there (the camera rides on the body, so the room drops as
    it rises), the IMU against the shake in the lap. Every pair that measures agrees."""
    rig = ["--rig", "fake"]
    if late_ms:
        profile = tmp_path / "late.toml"
        profile.write_text(f'name = "late"\n[fake]\nshift_ms = {{ camera = {late_ms} }}\n')
        rig = ["--rig", str(profile)]
    record_fake(tmp_path, "204", condition, "4444", *rig)
    session = load_session(tmp_path, SessionId.parse(f"204_{condition}_4444"), frames=True)
    lags = session_lags(session)
    assert places_camera(lags)
    placed = {g.pair: g.lag_ms for g in lags if g.pair in CAMERA_FIRST and g.lag_ms is not None}
    for pair, found in placed.items():
        assert found == pytest.approx(CAMERA_FIRST[pair] * late_ms, abs=WITHIN_MS), pair
    assert all(g.state() == ("flagged" if late_ms else "ok") for g in lags if g.lag_ms is not None)


def test_without_a_clear_peak_the_lag_is_not_measurable():
    import numpy as np

    t = np.arange(0, 60e9, 1e8).astype(np.int64)
    rng = np.random.default_rng(0)
    found = lag("camera-belt", t, rng.normal(size=len(t)), t, rng.normal(size=len(t)))
    assert found.lag_ms is None and found.state() == "not measurable" and found.peak_r < 0.9


def test_the_build_names_the_shifted_sessions_and_the_table_carries_the_lags(data, tmp_path):
    report = build_release(data, tmp_path / "out", "1.0.0", KEY.encode(), jobs=1)
    assert report.problems == []  # the median (0 ms) is within the bound
    flagged = sorted(m.split(":")[0] for m in report.misaligned)
    assert flagged == [f"812_{CONDITION}_4444", f"813_{CONDITION}_4444"]
    text = report_path(report.root).read_text()
    assert f"- 812_{CONDITION}_4444: camera-belt +" in text
    rows = pq.read_table(report.root / "sessions.parquet").to_pylist()
    lags = sorted(r["lag_camera_belt_ms"] for r in rows)
    assert lags == [pytest.approx(v, abs=WITHIN_MS) for v in (-200, 0, 100)]
    assert sorted(r["alignment"] for r in rows) == ["flagged", "flagged", "ok"]
    assert all(r["lag_imu_motor_ms"] is None and r["r_imu_motor"] is None for r in rows)
    assert all(r["lag_camera_motor_ms"] is None for r in rows)  # the robot rests
    assert "The camera's stamps placed by a measured pair: 3 of 3 sessions (100%)." in text
    card = " ".join((report.root / "README.md").read_text().split())
    assert "A measured pair places the camera's stamps in 3 of 3 sessions." in card

    # a release whose streams are off as a rule fails verify
    copy = tmp_path / "copy"
    shutil.copytree(report.root, copy)
    table = pq.read_table(copy / "sessions.parquet")
    i = table.column_names.index("lag_camera_belt_ms")
    off = pa.array([120.0] * table.num_rows, type=pa.float64())
    pq.write_table(table.set_column(i, table.schema.field(i), off), copy / "sessions.parquet")
    resum(copy)
    problems = verify_release(copy)
    assert any("the median camera-belt lag is +120 ms over 3 sessions" in p for p in problems)


def test_a_bad_shift_is_one_line_naming_the_profile(tmp_path):
    profile = tmp_path / "bad-shift.toml"
    profile.write_text('name = "x"\n[fake]\nshift_ms = { speaker = 10 }\n')
    done = collect(
        "run",
        "--rig",
        str(profile),
        "--speed",
        "sim",
        "--yes",
        "--condition",
        CONDITION,
        "--cadence",
        "4444",
        "--participant",
        "1",
        "--data",
        str(tmp_path / "data"),
    )
    assert done.returncode == 2, done.stderr
    (line,) = done.stderr.strip().splitlines()
    assert "bad-shift.toml" in line and "shift_ms" in line and "camera, imu, motor, belt" in line
    assert not (tmp_path / "data").exists()


@pytest.mark.parametrize(("shift", "expected_ms"), [(None, 0), ("camera = 100", -100)])
def test_the_imu_against_the_shake_places_a_lap_session(tmp_path, shift, expected_ms):
    """Participant 201's breathing-lap 323 shakes clearly (r 0.94 in the fake study); the
    IMU is the pair's first stream, so a late camera reads negative."""
    rig = ["--rig", "fake"]
    if shift:
        profile = tmp_path / "shift.toml"
        profile.write_text(f'name = "shifted"\n[fake]\nshift_ms = {{ {shift} }}\n')
        rig = ["--rig", str(profile)]
    record_fake(tmp_path, "201", "breathing-lap", "323", *rig)
    session = load_session(tmp_path, SessionId.parse("201_breathing-lap_323"), frames=True)
    (found,) = [g for g in session_lags(session) if g.pair == "imu-camera"]
    assert found.lag_ms == pytest.approx(expected_ms, abs=SHAKE_WITHIN_MS) and found.peak_r > 0.9


def test_a_frame_that_cannot_be_decoded_leaves_the_session_in_without_a_lag(data, tmp_path):
    """The session's data are not in doubt, only its alignment: it is built, not measured."""
    from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage

    from ommdb_collect.log import topics
    from tests.log_surgery import copy_log

    copy = tmp_path / "data"
    shutil.copytree(data, copy)
    log = copy / "raw" / "811" / f"811_{CONDITION}_4444.mcap"
    seen = []

    def truncate_frame_100(topic, log_time, publish_time, payload):
        if topic == topics.CAMERA:
            seen.append(publish_time)
            if len(seen) == 101:  # frame 100, one alignment reads
                image = CompressedImage.FromString(payload)
                image.data = image.data[:300]  # its headers, and no image
                payload = image.SerializeToString()
        return log_time, publish_time, payload

    log.rename(tmp_path / "original.mcap")
    copy_log(tmp_path / "original.mcap", log, truncate_frame_100)
    report = build_release(copy, tmp_path / "out", "1.0.0", KEY.encode(), jobs=1)
    rows = pq.read_table(report.root / "sessions.parquet").to_pylist()
    assert len(rows) == 3
    states = sorted(r["alignment"] for r in rows)
    assert states == ["flagged", "flagged", "not measurable"]
    assert sorted(r["lag_camera_belt_ms"] is None for r in rows) == [False, False, True]
