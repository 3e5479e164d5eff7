"""`label import` of a hostile or careless export: all or nothing, one line naming the task and
region, and nothing written (docs/reliability.md, hostile input)."""

from __future__ import annotations

import json

import pytest

from ommdb_label.errors import LabelFileError
from ommdb_label.importing import import_tasks, read_export
from ommdb_label.label_store import SLUG_MAX, session_labels
from tests.conftest import record_fake
from tests.test_bad_input import digests

SESSION = "101_breathing-table_323"


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    folder = tmp_path_factory.mktemp("import") / "data"
    record_fake(folder, "101", "breathing-table", "323", "--duration", "15")  # 20 s recorded
    return folder


def region(start, end, rid="r1", label="Inhale"):
    return {
        "id": rid,
        "type": "timeserieslabels",
        "value": {"start": start, "end": end, "timeserieslabels": [label]},
    }


def task(tid, who, result, session=SESSION):
    return {
        "id": tid,
        "data": {"session": session},
        "annotations": [{"completed_by": who, "result": result}],
    }


def good(n):
    return [task(i, {"id": i, "email": f"a{i}@lab"}, [region(1.0, 3.0)]) for i in range(1, n + 1)]


def refused(data, tasks, says):
    before = digests(data)
    with pytest.raises(LabelFileError, match=says) as caught:
        import_tasks(data, tasks, {}, "export.json")
    assert "nothing was imported" in str(caught.value)
    assert "\n" not in str(caught.value)
    assert digests(data) == before
    assert not (data / "labels").exists()


def test_a_bad_annotation_in_the_last_task_writes_nothing(data):
    refused(data, [*good(5), task(6, 6, [region(1.0, 1e9)])], r"task 6 .*region r1 has end")


@pytest.mark.parametrize(
    ("start", "end", "says"),
    [
        (float("-inf"), 2.0, "has start -inf; times must be finite"),
        (1.0, float("inf"), "has end inf; times must be finite"),
        (-0.5, 2.0, r"has start -0.500 s, outside the session \(0 to 2\d.\d s\)"),
        (1.0, 999.0, "has end 999.000 s, outside the session"),
        (10**400, 2.0, r"has start 100000000000\.\.\. s, outside the session"),
    ],
    ids=["-inf", "inf", "negative", "past the end", "10^400"],
)
def test_times_must_be_finite_and_inside_the_session(data, start, end, says):
    refused(data, [task(1, 1, [region(start, end)])], says)


@pytest.mark.parametrize(
    ("who", "says"),
    [
        ([1, 2], "task 1: completed_by is not a user id or a user"),
        ({"id": {"nested": 1}}, "completed_by has an id or e-mail that is not a plain value"),
        ({"id": 1, "email": ["x"]}, "completed_by has an id or e-mail that is not a plain value"),
    ],
)
def test_ids_must_be_plain_values(data, who, says):
    refused(data, [task(1, who, [region(1.0, 2.0)])], says)


def test_a_task_id_that_is_not_a_number_is_refused(data):
    refused(data, [task([1], 1, [region(1.0, 2.0)])], "task number 1: its id is not a number")


def test_an_unknown_session_is_refused_and_no_label_file_is_made(data):
    tasks = [*good(1), task(2, 2, [region(1.0, 2.0)], session="999_breathing-lap_4444")]
    refused(data, tasks, "session 999_breathing-lap_4444 has no readable log")


def test_a_five_thousand_character_email_is_capped_and_slugged(data, tmp_path):
    import shutil

    folder = tmp_path / "data"
    shutil.copytree(data, folder)
    email = "x" * 5000 + "@lab"
    report = import_tasks(folder, [task(1, {"id": 1, "email": email}, [region(1.0, 2.0)])], {}, "e")
    assert report.written == 1
    [path] = (folder / "labels" / SESSION).glob("*.json")
    assert len(path.stem) == SLUG_MAX
    [stored] = session_labels(folder)[SESSION]
    assert stored.annotator == email[:254]


def test_an_export_nested_too_deep_is_one_line(tmp_path):
    path = tmp_path / "export.json"
    path.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(LabelFileError, match="nested too deep to be a Label Studio export"):
        read_export(path)


def test_an_export_that_is_a_fifo_is_refused_not_waited_on(tmp_path):
    import os

    os.mkfifo(tmp_path / "export.json")
    with pytest.raises(LabelFileError, match=r"cannot read \(not a regular file\)"):
        read_export(tmp_path / "export.json")


def test_a_good_import_writes_every_file(data, tmp_path):
    import shutil

    folder = tmp_path / "data"
    shutil.copytree(data, folder)
    report = import_tasks(folder, good(6), {}, "export.json")
    assert report.written == 6
    names = sorted(p.name for p in (folder / "labels" / SESSION).iterdir())
    assert names == [f"a{i}_lab.json" for i in range(1, 7)]
    assert json.loads((folder / "labels" / SESSION / "a6_lab.json").read_text())["task"] == 6


def test_a_log_renamed_to_another_session_makes_no_second_task(data, tmp_path):
    import shutil

    from tests.ommdb_label.conftest import label

    folder = tmp_path / "data"
    shutil.copytree(data, folder)
    renamed = folder / "raw" / "102" / "102_breathing-table_323.mcap"
    renamed.parent.mkdir()
    shutil.copy(folder / "raw" / "101" / f"{SESSION}.mcap", renamed)
    done = label("export", "--data", str(folder), "--to-dir", str(tmp_path / "ls"))
    assert done.returncode == 0, done.stderr
    tasks = json.loads((tmp_path / "ls" / "tasks.json").read_text())
    assert [t["data"]["session"] for t in tasks] == [SESSION]
    assert (
        "skipped 102_breathing-table_323: " in done.stderr
        and f"its metadata names session {SESSION}, its file name 102_breathing-table_323"
        in done.stderr
    )
