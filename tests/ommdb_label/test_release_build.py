"""`label build` and `label verify` on fake sessions labeled from the fake participant's truth."""

import hashlib
import subprocess

import numpy as np
import pyarrow.parquet as pq
import pytest

from ommdb_collect.log.layout import SessionId
from ommdb_collect.log.session import load_session
from ommdb_label.cleaning import Cleaned
from ommdb_label.label_store import write_labels
from ommdb_label.phases import DEVIANCE, PHASES4
from ommdb_label.truth import true_regions
from tests.conftest import record_fake
from tests.ommdb_label.conftest import label
from tests.ommdb_label.release_surgery import resum

KEY = "k" * 40
CASES = [
    ("101", "breathing-lap", "4444"),
    ("101", "not-breathing-table", "323"),
    ("102", "breathing-table", "535"),
    ("103", "not-breathing-lap", "4444"),
]
RELEASE_TOML = """title = "OMMDB test release"
version_note = "first test build"
authors = ["A. Researcher", "B. Annotator"]
license = "CC-BY-NC-4.0"
ethics_approval = "IRB 2026-042"
citation = "Please cite the OMMDB paper."
contact = "ommdb@example.org"
"""


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    folder = tmp_path_factory.mktemp("release") / "data"
    for participant, condition, cadence in CASES:
        record_fake(folder, participant, condition, cadence, "--duration", "30")
    record_fake(folder, "103", "breathing-lap", "323", "--duration", "30")  # left unlabeled
    for participant, condition, cadence in CASES:
        session = f"{participant}_{condition}_{cadence}"
        truth = true_regions(load_session(folder, SessionId.parse(session)))
        cleaned = Cleaned(
            [r for r in truth if r.label != DEVIANCE], [r for r in truth if r.label == DEVIANCE]
        )
        write_labels(folder, session, "annotator-a@lab", 1, cleaned)
        if participant == "101":  # a second annotator, boundaries 0.2 s later
            late = Cleaned(
                [type(r)(r.start_s + 0.2, r.end_s + 0.2, r.label) for r in cleaned.regions]
            )
            write_labels(folder, session, "annotator-b@lab", 2, late)
    (folder / "participants.tsv").write_text(
        "participant\tage\tgender\tvideo_consent\n101\t22\tfemale\tyes\n102\t27\tmale\tno\n103\t19\tnonbinary\tyes\n"
    )
    (folder / "release.toml").write_text(RELEASE_TOML)
    return folder


def build(data, out, version="1.0.0", jobs="2"):
    env = {"OMMDB_PSEUDONYM_KEY": KEY}
    import os

    return label(
        "build",
        "--data",
        str(data),
        "--out",
        str(out),
        "--version",
        version,
        "--jobs",
        jobs,
        env={**os.environ, **env},
    )


def test_build_then_verify(data, tmp_path):
    done = build(data, tmp_path / "out")
    assert done.returncode == 0, done.stderr
    root = tmp_path / "out" / "ommdb-1.0.0"
    assert "4 sessions, 0 of them from the cache, verified" in done.stdout
    assert "left out 103_breathing-lap_323: no labels" in done.stdout
    sessions = pq.read_table(root / "sessions.parquet").to_pylist()
    assert len(sessions) == 4 and all(r["participant"].startswith("P") for r in sessions)
    assert {r["condition"] for r in sessions} == {c for _, c, _ in CASES}
    for r in sessions:
        table = pq.read_table(root / "data" / f"{r['session']}.parquet")
        assert table.num_rows == r["n_rows"] > 300
    checked = subprocess.run(
        ["sha256sum", "-c", "SHA256SUMS"], cwd=root, capture_output=True, text=True
    )
    assert checked.returncode == 0, checked.stdout
    verified = label("verify", str(root), "--data", str(data))
    assert verified.returncode == 0 and "verified" in verified.stdout
    # video only for participants who consented (102 did not): one file per session
    videos = sorted(p.stem for p in (root / "video").glob("*.parquet"))
    consented = sorted(r["session"] for r in sessions if r["condition"] != "breathing-table")
    assert videos == consented and len(videos) == 3
    assert [r["video"] for r in sessions] == [r["session"] in videos for r in sessions]
    for r in sessions:
        if r["video"]:
            video = pq.read_table(root / "video" / f"{r['session']}.parquet")
            data_t = pq.read_table(root / "data" / f"{r['session']}.parquet").column("t")
            assert video.num_rows == r["n_rows"] and video.column("t").equals(data_t)
            frame = video.column("frame")[0].as_py()
            assert frame["bytes"].startswith(b"\xff\xd8") and frame["path"] is None
    double = [r for r in sessions if r["annotators"] == 2]
    assert len(double) == 2 and all(0.8 < r["kappa"] < 1 for r in double)
    for r in double:
        both = pq.read_table(root / "labels" / f"{r['session']}.parquet")
        assert both.column_names == ["t", "annotator_1_phase4", "annotator_2_phase4"]
        assert both.num_rows == r["n_rows"]
    assert "annotator-a" not in (root / "sessions.parquet").read_bytes().decode(errors="replace")
    assert (root / "DATASHEET.md").read_text().count("## ") >= 10
    tsv = (root / "participants.tsv").read_text()
    assert "101" not in tsv and "21-23" in tsv and "27-29" in tsv


def test_two_builds_are_byte_identical(data, tmp_path):
    assert build(data, tmp_path / "a", jobs="1").returncode == 0
    assert build(data, tmp_path / "b", jobs="3").returncode == 0

    def digests(root):
        return {
            p.relative_to(root): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in root.rglob("*")
            if p.is_file()
        }

    assert digests(tmp_path / "a" / "ommdb-1.0.0") == digests(tmp_path / "b" / "ommdb-1.0.0")


def test_a_planted_leak_fails_verify_and_names_the_file(data, tmp_path):
    assert build(data, tmp_path / "out").returncode == 0
    root = tmp_path / "out" / "ommdb-1.0.0"
    card = root / "README.md"
    card.write_text(card.read_text() + "\nRecorded with participant 102 on the lab laptop.\n")
    done = label("verify", str(root), "--data", str(data))
    assert done.returncode == 1  # a changed file is named, and its content is not trusted
    assert "problem: README.md: checksum differs" in done.stdout
    assert "participant id 102" not in done.stdout
    resum(root)  # as a builder would write it
    done = label("verify", str(root), "--data", str(data))
    assert done.returncode == 1
    assert "problem: README.md: contains the original participant id 102" in done.stdout


def test_leaks_in_parquet_metadata_and_host_names_are_found(data, tmp_path):
    import socket

    assert build(data, tmp_path / "out").returncode == 0
    root = tmp_path / "out" / "ommdb-1.0.0"
    path = next((root / "data").glob("*.parquet"))
    table = pq.read_table(path)
    pq.write_table(table.replace_schema_metadata({"recorded_by": "participant 103"}), path)
    (root / "CHANGES").write_text(f"built on {socket.gethostname()}\n")
    resum(root)
    done = label("verify", str(root), "--data", str(data))
    assert done.returncode == 1
    assert f"problem: data/{path.name}: contains the original participant id 103" in done.stdout
    assert "problem: CHANGES: contains the" in done.stdout and "host name" in done.stdout


def test_an_existing_release_is_never_overwritten(data, tmp_path):
    assert build(data, tmp_path / "out").returncode == 0
    again = build(data, tmp_path / "out")
    assert again.returncode == 1 and "exists; nothing is overwritten" in again.stderr


def test_the_task_cue_channel_and_the_release_cue_phase_agree(data):
    """Both come from the one cue timeline: at every 10 Hz grid time the release's cue equals
    the task's cue at a belt sample within one belt period; after the last cue's planned end
    both say no cue (-1), across the body's rest move."""
    from ommdb_label.release.session_table import build_table, grid
    from ommdb_label.tasks import build_task

    for participant, condition, cadence in CASES:
        session = load_session(data, SessionId.parse(f"{participant}_{condition}_{cadence}"))
        belt = build_task(session, False)["data"]["belt"]
        task_t, task_cue = np.array(belt["time"]), np.array(belt["cue"])
        grid_ns = grid(session)
        release_cue = build_table(session, grid_ns, [], []).column("cue_phase").to_numpy()
        grid_t = session.seconds(grid_ns)
        for g, code in zip(grid_t, release_cue, strict=True):
            near = task_cue[np.abs(task_t - g) <= 0.05 + 1e-6]
            assert code in near, f"{session.id} at {g:.2f} s: release {code}, task {near}"
        last = session.cues[-1]
        end = session.seconds(last.actual_start_ns) + last.planned_duration_s
        # the rest move follows the planned end (a cue played late at 50x may end after it)
        planned_end = session.seconds(last.planned_start_ns) + last.planned_duration_s
        assert grid_t[-1] > planned_end + 1.0
        assert set(release_cue[grid_t > end + 0.05]) == {-1}
        assert set(task_cue[task_t > end + 0.05]) == {-1}
        assert release_cue[np.abs(grid_t - (end - 0.5)) < 0.05][0] == PHASES4.index(last.phase)


def test_a_build_opens_each_log_once(data, tmp_path, monkeypatch):
    """The release, kappa and verify share one decoded session: one open per log file."""
    from ommdb_collect.log import reader
    from ommdb_label.release.build import build_release

    opened = []
    original = reader.SessionLog.__init__

    def counting(self, path):
        opened.append(path.name)
        original(self, path)

    monkeypatch.setattr(reader.SessionLog, "__init__", counting)
    report = build_release(data, tmp_path / "out", "1.0.0", KEY.encode(), jobs=1)
    assert report.problems == [] and len(report.included) == 4
    labeled = sorted(f"{p}_{c}_{k}.mcap" for p, c, k in CASES)
    assert sorted(opened) == labeled


def test_a_session_with_a_stall_is_kept_and_named_in_the_build_report(tmp_path):
    from tests.conftest import REPO_RIGS

    folder = tmp_path / "data"
    record_fake(
        folder,
        "104",
        "breathing-table",
        "4444",
        "--duration",
        "30",
        "--rig",
        str(REPO_RIGS / "fake-camera-stall.toml"),
    )
    session = "104_breathing-table_4444"
    truth = true_regions(load_session(folder, SessionId.parse(session)))
    write_labels(
        folder, session, "annotator-a@lab", 1, Cleaned([r for r in truth if r.label != DEVIANCE])
    )
    (folder / "participants.tsv").write_text(
        "participant\tage\tgender\tvideo_consent\n104\t24\tfemale\tno\n"
    )
    (folder / "release.toml").write_text(RELEASE_TOML)
    done = build(folder, tmp_path / "out")
    assert done.returncode == 0, done.stderr
    assert f"kept, with a stall: {session}: camera 2.0 s" in done.stdout
    report = (tmp_path / "out" / "ommdb-1.0.0.build-report.md").read_text()
    assert f"- {session}: camera 2.0 s" in report


def test_primary_annotators_and_license_text(data, tmp_path):
    """`primary_annotators` picks whose labels train (b, 0.2 s late, over a, first by name);
    `license_text` is the LICENSE file word for word."""
    import shutil

    from ommdb_label.release.build import build_release

    chosen = tmp_path / "data"
    shutil.copytree(data, chosen)
    licence = "Creative Commons Attribution-NonCommercial 4.0 International\n\nFull text here.\n"
    with (chosen / "release.toml").open("a") as f:
        f.write(f'primary_annotators = ["annotator-b@lab"]\nlicense_text = """{licence}"""\n')
    default = build_release(data, tmp_path / "default", "1.0.0", KEY.encode(), jobs=1)
    primary_b = build_release(chosen, tmp_path / "b", "1.0.0", KEY.encode(), jobs=1)
    assert default.problems == [] and primary_b.problems == []
    assert (primary_b.root / "LICENSE").read_text() == licence
    assert (default.root / "LICENSE").read_text() == "CC-BY-NC-4.0\n"
    (row,) = [
        r
        for r in pq.read_table(default.root / "sessions.parquet").to_pylist()
        if r["annotators"] == 2 and r["cadence"] == "4444"
    ]
    name = f"data/{row['session']}.parquet"
    labels = pq.read_table(default.root / "labels" / f"{row['session']}.parquet")
    a, b = (labels.column(f"annotator_{k}_phase4").to_numpy() for k in (1, 2))
    assert (a != b).sum() > 10  # the 0.2 s shift shows
    assert list(pq.read_table(default.root / name).column("phase4").to_numpy()) == list(a)
    assert list(pq.read_table(primary_b.root / name).column("phase4").to_numpy()) == list(b)


def test_video_row_i_is_the_camera_frame_at_grid_time_i(data, tmp_path):
    """Computed apart from the builder, with the plain mcap reader: the grid starts at the
    latest first sample of the four streams and steps 100 ms; row i shows the last frame taken
    at or before grid time i (the picture compared, since metadata is stripped)."""
    import io

    from PIL import Image

    from ommdb_label.release.build import build_release
    from tests.ommdb_collect.mcap_read import read_raw

    report = build_release(data, tmp_path / "out", "1.0.0", KEY.encode(), jobs=1)
    sessions = pq.read_table(report.root / "sessions.parquet").to_pylist()
    (row,) = [r for r in sessions if r["condition"] == "not-breathing-lap"]  # 103's only one
    topics, _, _ = read_raw(data / "raw" / "103" / "103_not-breathing-lap_4444.mcap")
    firsts = [min(r[2] for r in topics[t]) for t in ("/belt/force", "/imu", "/motor/body")]
    frames = sorted((r[2], r[3]) for r in topics["/camera/image"])
    start = max([*firsts, frames[0][0]])
    times = np.array([t for t, _ in frames])
    video = pq.read_table(report.root / "video" / f"{row['session']}.parquet")

    def pixels(jpeg: bytes) -> np.ndarray:
        return np.asarray(Image.open(io.BytesIO(jpeg)).convert("L"), dtype=int)

    from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage

    def raw_at(i: int) -> np.ndarray:
        shown = np.searchsorted(times, start + i * 100_000_000, side="right") - 1
        return pixels(CompressedImage.FromString(frames[shown][1]).data)

    rows = range(0, video.num_rows - 5, 23)
    released = {i: pixels(video.column("frame")[i].as_py()["bytes"]) for i in rows}
    assert all(np.array_equal(released[i], raw_at(i)) for i in rows)
    # and the check can fail: the memoised fake scene repeats a picture for a few frames, but
    # half a second later it shows another one
    assert sum(not np.array_equal(released[i], raw_at(i + 5)) for i in rows) > 0.7 * len(rows)


def test_a_build_that_fails_leaves_nothing_behind(data, tmp_path):
    """Files are written to a staging folder renamed into place at the end, so a failed build
    leaves neither a half release nor the staging folder."""
    import shutil

    from ommdb_label.errors import InputError
    from ommdb_label.release.build import build_release

    unlabeled = tmp_path / "data"
    shutil.copytree(data, unlabeled, ignore=shutil.ignore_patterns("labels"))
    with pytest.raises(InputError, match="no session can be released"):
        build_release(unlabeled, tmp_path / "out", "1.0.0", KEY.encode(), jobs=2)
    assert list((tmp_path / "out").iterdir()) == []
