"""`label` commands' handling of bad input, without a server."""

import json

import pytest

from ommdb_label.cleaning import Cleaned
from ommdb_label.label_store import write_labels
from ommdb_label.phases import Region
from tests.ommdb_label.conftest import label


def test_an_export_with_a_path_in_its_session_is_refused_and_nothing_written(tmp_path):
    export = tmp_path / "export.json"
    tasks = [
        {
            "id": 1,
            "data": {"session": "101_breathing-lap_4444"},
            "annotations": [{"completed_by": 2, "result": []}],
        },
        {
            "id": 2,
            "data": {"session": "../../escape"},
            "annotations": [{"completed_by": 2, "result": []}],
        },
    ]
    export.write_text(json.dumps(tasks))
    data = tmp_path / "data"
    done = label("import", "--from-file", str(export), "--data", str(data))
    assert done.returncode == 1
    assert done.stderr.strip().splitlines() == [
        f"error: {export}: task 2 has no valid session id ('../../escape'); nothing was imported"
    ]
    assert not data.exists() and not (tmp_path / "escape").exists()


def test_a_stray_label_file_is_one_line(tmp_path):
    data = tmp_path / "data"
    folder = data / "labels" / "101_breathing-lap_4444"
    folder.mkdir(parents=True)
    (folder / "notes.json").write_text("[1, 2]")
    done = label("agreement", "--data", str(data))
    assert done.returncode == 1
    assert len(done.stderr.strip().splitlines()) == 1 and "notes.json" in done.stderr


def test_no_double_labeled_session_is_one_line(tmp_path):
    data = tmp_path / "data"
    write_labels(data, "101_breathing-lap_4444", "a@x", 1, Cleaned([Region(0, 4, "inhale")]))
    done = label("agreement", "--data", str(data))
    assert done.returncode == 1
    assert "no session has labels from two annotators" in done.stderr


def test_an_unchanged_import_keeps_one_file_and_a_changed_one_keeps_the_old(tmp_path):
    data = tmp_path / "data"
    first = Cleaned([Region(0, 4, "inhale")])
    path = write_labels(data, "101_breathing-lap_4444", "a@x", 1, first)
    assert write_labels(data, "101_breathing-lap_4444", "a@x", 1, first) == path
    assert sorted(p.name for p in path.parent.iterdir()) == ["a_x.json"]
    write_labels(data, "101_breathing-lap_4444", "a@x", 1, Cleaned([Region(0, 5, "inhale")]))
    assert sorted(p.name for p in path.parent.iterdir()) == ["a_x.json", "a_x.json.1"]
    assert json.loads((path.parent / "a_x.json.1").read_text())["regions"][0]["end_s"] == 4


@pytest.mark.parametrize(
    ("url", "shown_as"),
    [
        ("http://alice:hunter2@127.0.0.1:9", "http://127.0.0.1:9"),
        ("alice:hunter2@localhost:8080", "localhost:8080"),
        ("http://alice:hunter2@[::1", "http://[::1"),
        ("http://127.0.0.1:8080/a@b", "http://127.0.0.1:8080/a@b"),
    ],
)
def test_a_password_in_the_url_is_never_shown(url, shown_as):
    from ommdb_label.studio import shown

    assert shown(url) == shown_as


def test_a_companion_session_is_not_exported_for_labeling(tmp_path):
    """An extension session never reaches a release, so annotators are not given it."""
    from tests.conftest import record_fake
    from tests.log_surgery import copy_log, renamed

    data = tmp_path / "data"
    record_fake(data, "101", "breathing-lap", "4444", "--duration", "10")
    companion = "101_companion-lap_4444"
    copy_log(
        data / "raw" / "101" / "101_breathing-lap_4444.mcap",
        data / "raw" / "101" / f"{companion}.mcap",
        metadata=renamed(companion, "101", condition="companion-lap"),
    )
    done = label("export", "--data", str(data), "--to-dir", str(tmp_path / "ls"))
    assert done.returncode == 0, done.stderr
    assert f"skipped {companion}: an extension condition, never in a release" in done.stderr
    tasks = json.loads((tmp_path / "ls" / "tasks.json").read_text())
    assert [t["data"]["session"] for t in tasks] == ["101_breathing-lap_4444"]
