"""Edges of label verify that the other tests left open: each test names, in a comment, the changed
line of ommdb_label/release/verify.py it catches (mutation testing, docs/mutation-testing.md)."""

from __future__ import annotations

import shutil

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from ommdb_collect.log.reader import SessionLog
from ommdb_label.release import verify as verify_module
from ommdb_label.release.verify import verify_release
from tests.ommdb_label.release_surgery import resum
from tests.ommdb_label.test_verify_faults import (  # noqa: F401
    assert_planted_fault_named,
    first_data,
    release,
    rewrite,
    truth_labeled_release,
)


def set_digest(root, rel, digest) -> None:
    sums = root / "SHA256SUMS"
    lines = [
        f"{digest}  {rel}" if line.endswith(f"  {rel}") else line
        for line in sums.read_text().splitlines()
    ]
    sums.write_text("\n".join(lines) + "\n")


def one_row_more(table: pa.Table) -> pa.Table:
    """The last row again, 0.1 s later: the grid and the phases stay valid."""
    last = table.slice(table.num_rows - 1, 1)
    i = last.column_names.index("t")
    later = pa.array([last.column("t")[0].as_py() + 0.1], last.schema.field(i).type)
    return pa.concat_tables([table, last.set_column(i, last.schema.field(i), later)])


PLANTS = {
    # verify.py:148 `hexdigest() != digest` -> `>` or `<`: which of two digests sorts first
    # says nothing about whether the file changed
    "a listed digest below the file's": (
        lambda r: set_digest(r, "sessions.parquet", "0" * 64),
        "sessions.parquet: checksum differs",
    ),
    "a listed digest above the file's": (
        lambda r: set_digest(r, "sessions.parquet", "f" * 64),
        "sessions.parquet: checksum differs",
    ),
    # verify.py:161 `table.num_rows != row["n_rows"]` -> `<`: a row too many
    "a row too many": (
        lambda r: rewrite(first_data(r), one_row_more),
        "rows, sessions.parquet says",
    ),
}


def test_a_one_letter_user_name_is_not_searched_for(release, tmp_path, monkeypatch):  # noqa: F811
    # verify.py:311 `len(needle) >= 2` -> `>= 1`: the user "a" would be found in every "a"
    # of the card
    copy = tmp_path / release.name
    shutil.copytree(release, copy)
    monkeypatch.setattr(verify_module.getpass, "getuser", lambda: "a")
    assert " a " in (copy / "README.md").read_text()
    assert verify_release(copy) == []


def test_with_the_data_folder_the_recording_hosts_come_from_the_logs(
    release,  # noqa: F811
    tmp_path,
    monkeypatch,
):
    # verify.py:307 `if hosts is None and data_dir is not None` -> `if not hosts is None ...`:
    # `label verify RELEASE --data DATA` on the laptop must still find the robot's host name
    data = release.parent.parent / "data"
    log = sorted((data / "raw").glob("*/*.mcap"))[0]
    with SessionLog(log) as read:
        robot = read.metadata.host
    copy = tmp_path / release.name
    shutil.copytree(release, copy)
    (copy / "CHANGES").write_text(f"recorded on {robot}\n")
    resum(copy)
    monkeypatch.setattr(verify_module.socket, "gethostname", lambda: "the-laptop")
    problems = verify_release(copy, data)
    assert f"CHANGES: contains the recording host name {robot}" in problems


@pytest.fixture(scope="module")
def video_release(tmp_path_factory):
    """One session of a participant who consented to video: the release has video/."""
    data = tmp_path_factory.mktemp("verify-video") / "data"
    return truth_labeled_release(data, {"601": ("breathing-lap", "yes")}, seconds=10)


def test_a_sound_release_with_video_verifies(video_release):
    # verify.py:127 `video_rows and not hasattr(...)` -> `or`, :207 the data file's path
    # (`root / "data"` -> `root * "data"`), :215 `if not clean` -> `if clean`
    assert len(list((video_release / "video").glob("*.parquet"))) == 1
    assert verify_release(video_release) == []


@pytest.mark.parametrize(
    ("index", "change"),
    [
        (0, lambda f: {**f, "bytes": b"not a jpeg"}),
        (5, lambda f: {**f, "path": "/home/lab/faces/101.jpg"}),
        (5, lambda f: {**f, "bytes": f["bytes"][:3]}),
    ],
    ids=["not a JPEG", "a path", "a header cut short"],
)
def test_one_bad_frame_is_named(video_release, tmp_path, index, change):
    """A frame that is not a JPEG must not pass as free of metadata; and verify walks one
    header per distinct header, so a frame after clean ones that share it is still walked
    when its own bytes or path differ."""
    copy = tmp_path / video_release.name
    shutil.copytree(video_release, copy)
    [path] = sorted((copy / "video").glob("*.parquet"))

    def spoil(table: pa.Table) -> pa.Table:
        i = table.column_names.index("frame")
        frames = table.column("frame").to_pylist()
        frames[index] = change(frames[index])
        return table.set_column(
            i, table.schema.field(i), pa.array(frames, table.schema.field(i).type)
        )

    rewrite(path, spoil)
    resum(copy)
    problems = verify_release(copy)
    assert f"video/{path.name}: frame {index} carries metadata (EXIF, a path)" in problems


def croissant_rehash(root, rel) -> None:
    """Croissant's sha256 of `rel` brought up to date, as a builder with a bug would write it."""
    import hashlib
    import json

    path = root / "croissant.json"
    doc = json.loads(path.read_text())
    for f in doc["distribution"]:
        if f.get("contentUrl") == rel:
            f["sha256"] = hashlib.sha256((root / rel).read_bytes()).hexdigest()
    path.write_text(json.dumps(doc, indent=1))


def recount(change):
    """sessions.parquet's n_rows changed by `change`, Croissant's hash of it kept valid."""
    from tests.ommdb_label.test_verify_faults import set_column

    def plant(root):
        rewrite(root / "sessions.parquet", set_column("n_rows", lambda v: v + change))
        croissant_rehash(root, "sessions.parquet")

    return plant


def replace_in(rel, old, new):
    def plant(root):
        path = root / rel
        text = path.read_text()
        assert old in text
        path.write_text(text.replace(old, new))

    return plant


def add_fold_row(root):
    path = root / "splits" / "participant_folds.tsv"
    fold = path.read_text().splitlines()[1].split("\t")[1]
    path.write_text(path.read_text() + f"Pdeadbeef\t{fold}\n")


MORE_PLANTS = {
    # verify.py:89 `loaded["samples"] != want` -> `<` / `>`: Croissant loads more, or fewer,
    # sample records than the sessions table counts
    "Croissant loads fewer samples than listed": (
        recount(+1),
        "croissant.json: samples loads",
    ),
    "Croissant loads more samples than listed": (
        recount(-1),
        "croissant.json: samples loads",
    ),
    # verify.py:184 `!= want` -> `>`: a card that undercounts
    "card counts too low": (
        replace_in("README.md", "2 sessions of", "1 sessions of"),
        "README.md: the card's counts do not match the files",
    ),
    # verify.py:251 `set(people) != participants` -> `<`: a fold row for nobody in the release
    "a fold for a participant not in the release": (
        add_fold_row,
        "splits/participant_folds.tsv: folds do not cover exactly the participants",
    ),
    # verify.py:111 `except Exception` -> a narrower one: a card whose YAML does not parse is
    # a problem to report, not a crash of verify
    "card YAML that does not parse": (
        replace_in("README.md", "configs:\n", "configs: [\n"),
        "README.md: the card's configs cannot be read",
    ),
}


PLANTS |= MORE_PLANTS


@pytest.mark.parametrize("plant", list(PLANTS), ids=list(PLANTS))
def test_each_further_check_names_its_planted_fault(release, tmp_path, plant):  # noqa: F811
    assert_planted_fault_named(release, tmp_path, *PLANTS[plant])


def test_a_two_letter_user_name_is_searched_for(release, tmp_path, monkeypatch):  # noqa: F811
    # verify.py:311 `len(needle) >= 2` -> `>= 3`: two-letter names and two-digit participant
    # ids would never be looked for
    copy = tmp_path / release.name
    shutil.copytree(release, copy)
    (copy / "CHANGES").write_text("built by zq\n")
    resum(copy)
    monkeypatch.setattr(verify_module.getpass, "getuser", lambda: "zq")
    assert "CHANGES: contains the user name" in verify_release(copy)


def test_with_the_data_folder_original_participant_ids_are_searched_for(release, tmp_path):  # noqa: F811
    # verify.py:305 `for pid in read_participants(...)` -> `for pid in []`
    data = release.parent.parent / "data"
    copy = tmp_path / release.name
    shutil.copytree(release, copy)
    (copy / "CHANGES").write_text("participant 501 asked for a break\n")
    resum(copy)
    problems = verify_release(copy, data)
    assert "CHANGES: contains the original participant id 501" in problems


def test_video_files_and_the_sessions_flagged_video_match(video_release, tmp_path):
    # verify.py:201 / :203 the loops over unlisted and missing video files -> `for name in []`
    # (a video of a session without consent would ship unnoticed)
    extra = tmp_path / "extra" / video_release.name
    shutil.copytree(video_release, extra)
    [path] = sorted((extra / "video").glob("*.parquet"))
    shutil.copy(path, path.with_name("P00000000_breathing-lap_323.parquet"))
    resum(extra, also=("video/P00000000_breathing-lap_323.parquet",))
    assert (
        "video/P00000000_breathing-lap_323.parquet: video of a session without consent or "
        "not listed" in verify_release(extra)
    )
    gone = tmp_path / "gone" / video_release.name
    shutil.copytree(video_release, gone)
    [path] = sorted((gone / "video").glob("*.parquet"))
    path.unlink()
    resum(gone)
    assert f"video/{path.name}: missing for a session flagged video" in verify_release(gone)


def test_in_a_fresh_process_the_croissant_check_runs_beside_and_still_reports(release, tmp_path):  # noqa: F811
    # verify.py `_beside`: the check's result from its own process must reach the report
    copy = tmp_path / release.name
    shutil.copytree(release, copy)
    assert verify_release(copy, fresh_process=True) == []
    recount(+1)(copy)
    resum(copy)
    problems = verify_release(copy, fresh_process=True)
    assert any(p.startswith("croissant.json: samples loads") for p in problems), problems


def test_frames_sharing_a_header_are_walked_once(video_release, monkeypatch):
    """A camera's frames share their headers: verify walks one of them per distinct header
    and compares the rest in place (a signed view of Arrow's buffer never compared equal)."""
    import ommdb_label.release.video as video

    real, walked = video.clean_header, []

    def counted(jpeg: bytes) -> bytes | None:
        walked.append(len(jpeg))
        return real(jpeg)

    monkeypatch.setattr(video, "clean_header", counted)
    [path] = sorted((video_release / "video").glob("*.parquet"))
    frames = pq.read_table(path).column("frame")
    assert len(frames) > 50
    assert verify_release(video_release) == []
    assert len(walked) == 1
