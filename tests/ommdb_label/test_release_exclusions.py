"""Every reason a session is left out of a release, each planted in a copy of one recorded
session: the build names the session and the reason, releases the rest, and verifies."""

from __future__ import annotations

import pyarrow.parquet as pq
import pytest
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage

from ommdb_collect.log.layout import SessionId
from ommdb_collect.log.session import load_session
from ommdb_label.cleaning import Cleaned
from ommdb_label.label_store import write_labels
from ommdb_label.phases import DEVIANCE
from ommdb_label.release.build import build_release, report_path
from ommdb_label.release.verify import verify_release
from ommdb_label.truth import true_regions
from tests.conftest import record_fake
from tests.log_surgery import copy_log, renamed, zeroed_middle_chunk
from tests.ommdb_label.test_release_build import KEY, RELEASE_TOML

BASE = "201_breathing-lap_4444"
FIRST_CAMERA_FRAMES_BROKEN = 3


def _unchanged(_topic, t, p, data):
    return t, p, data


def _only(*topics):
    return lambda topic, t, p, data: (t, p, data) if topic in topics else None


def _without(topic):
    return lambda name, t, p, data: None if name == topic else (t, p, data)


def _shifted(topic, seconds):
    s = round(seconds * 1e9)
    return lambda name, t, p, data: (t + s, p + s, data) if name == topic else (t, p, data)


def _first_seconds(seconds):
    start = {}

    def keep(_topic, t, p, data):
        start.setdefault("t", t)
        return (t, p, data) if t - start["t"] < seconds * 1e9 else None

    return keep


def _broken_frames(topic, t, p, data):
    if topic != "/camera/image":
        return t, p, data
    image = CompressedImage.FromString(data)
    image.data = b"not a JPEG"
    return t, p, image.SerializeToString()


# participant -> (reason in the build report, how the copy is made)
PLANTS = {
    "202": ("participant not in participants.tsv", None),
    "203": ("incomplete (stopped: the operator pressed Ctrl-C)", "incomplete"),
    "204": ("missing stream (session 204_breathing-lap_4444: no imu samples", _without("/imu")),
    "205": ("unreadable log (", "corrupt"),
    "206": ("unreadable camera frame (", _broken_frames),
    "207": ("too short (", _first_seconds(5)),
    "208": ("no overlap between the streams", _shifted("/belt/force", 600)),
    "209": ("clock unsynchronised", "unsynced laptop"),
}
NO_CONSENT_BROKEN = "210"  # no video released: a broken frame only makes alignment unmeasurable
COMPANION = "211_companion-lap_4444"  # an extension condition: not the study's, not released


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    data = tmp_path_factory.mktemp("exclusions") / "data"
    record_fake(data, "201", "breathing-lap", "4444", "--duration", "20")
    base = data / "raw" / "201" / f"{BASE}.mcap"
    truth = true_regions(load_session(data, SessionId.parse(BASE)))
    labels = Cleaned([r for r in truth if r.label != DEVIANCE])
    write_labels(data, BASE, "a@lab", 1, labels)
    for person, (_reason, how) in PLANTS.items():
        session = f"{person}_breathing-lap_4444"
        target = data / "raw" / person / f"{session}.mcap"
        if how == "incomplete":
            end = {"completed": "false", "end_reason": "stopped: the operator pressed Ctrl-C"}
            copy_log(base, target, metadata=renamed(session, person, **end))
        elif how == "corrupt":
            copy_log(base, target, metadata=renamed(session, person))
            target.write_bytes(zeroed_middle_chunk(target.read_bytes()))
        elif how == "unsynced laptop":
            copy_log(base, target, metadata=renamed(session, person))
            laptop = {"host": "laptop", "clock_synchronised": "false", "protocol": "{}"}
            copy_log(
                base,
                target.with_name(f"{session}.laptop.mcap"),
                _only("/belt/force", "/clock/tracking"),
                renamed(session, person, **laptop),
            )
        else:
            copy_log(base, target, how or _unchanged, renamed(session, person))
        write_labels(data, session, "a@lab", 1, labels)
    session = f"{NO_CONSENT_BROKEN}_breathing-lap_4444"
    copy_log(
        base,
        data / "raw" / NO_CONSENT_BROKEN / f"{session}.mcap",
        _broken_frames,
        renamed(session, NO_CONSENT_BROKEN),
    )
    write_labels(data, session, "a@lab", 1, labels)
    target = data / "raw" / "211" / f"{COMPANION}.mcap"
    copy_log(base, target, _unchanged, renamed(COMPANION, "211", condition="companion-lap"))
    write_labels(data, COMPANION, "a@lab", 1, labels)
    people = ["201", "211", *(p for p in PLANTS if p != "202")]
    (data / "participants.tsv").write_text(
        "participant\tage\tgender\tvideo_consent\n"
        + "".join(f"{p}\t30\tfemale\tyes\n" for p in people)
        + f"{NO_CONSENT_BROKEN}\t30\tfemale\tno\n"
    )
    (data / "release.toml").write_text(RELEASE_TOML)
    report = build_release(data, data.parent / "out", "1.0.0", KEY.encode(), jobs=1)
    return data, report


def test_each_reason_names_its_session(built):
    _data, report = built
    excluded = dict(report.excluded)
    assert set(excluded) == {f"{p}_breathing-lap_4444" for p in PLANTS} | {COMPANION}
    assert excluded[COMPANION] == "an extension condition (companion-lap), not one of the study's"
    for person, (reason, _how) in PLANTS.items():
        assert excluded[f"{person}_breathing-lap_4444"].startswith(reason), person
    assert "10 s at 10 Hz" not in excluded["207_breathing-lap_4444"]
    rows = int(excluded["207_breathing-lap_4444"].split("(")[1].split()[0])
    assert 0 < rows < 100  # five seconds at 10 Hz, against the 100 rows a session needs


def test_the_rest_is_released_and_verifies(built):
    data, report = built
    assert report.problems == []
    sessions = pq.read_table(report.root / "sessions.parquet").to_pylist()
    assert len(sessions) == 2 and all(r["n_rows"] > 150 for r in sessions)
    no_video = [r for r in sessions if not r["video"]]
    assert len(no_video) == 1 and no_video[0]["alignment"] == "not measurable"
    assert verify_release(report.root, data) == []
    text = report_path(report.root).read_text()  # beside the release, never in it
    for person, (reason, _how) in PLANTS.items():
        assert f"- {person}_breathing-lap_4444: {reason}" in text
    released = " ".join(p.read_text() for p in report.root.glob("*.md"))
    assert all(f"{p}_breathing-lap_4444" not in released for p in PLANTS)


def test_the_plants_left_the_base_session_untouched(built):
    data, _report = built
    assert load_session(data, SessionId.parse(BASE)).metadata.completed
