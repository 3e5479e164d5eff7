"""A release the Hugging Face Hub can host: one video file per session, under 60 files for 16
sessions; the card's configs load with `datasets` (frames decoded to images), Croissant loads,
plain Parquet reads; verify still catches frame metadata and video without consent."""

from __future__ import annotations

import os
import shutil

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from ommdb_collect.log.layout import SessionId
from ommdb_collect.log.session import load_session
from ommdb_label.cleaning import Cleaned
from ommdb_label.label_store import write_labels
from ommdb_label.phases import DEVIANCE
from ommdb_label.release.card import license_yaml
from ommdb_label.release.inputs import ReleaseInfo
from ommdb_label.truth import true_regions
from tests.conftest import record_fake
from tests.ommdb_label.conftest import label
from tests.ommdb_label.release_surgery import resum
from tests.ommdb_label.test_release_build import KEY, RELEASE_TOML, build

PEOPLE = ("201", "202", "203", "204")
CONDITIONS = ("not-breathing-table", "not-breathing-lap", "breathing-table", "breathing-lap")


@pytest.fixture(scope="module")
def release(tmp_path_factory):
    data = tmp_path_factory.mktemp("hub") / "data"
    for person in PEOPLE:
        for condition in CONDITIONS:
            record_fake(data, person, condition, "4444", "--duration", "12")
            session = f"{person}_{condition}_4444"
            truth = true_regions(load_session(data, SessionId.parse(session)))
            write_labels(
                data, session, "a@lab", 1, Cleaned([r for r in truth if r.label != DEVIANCE])
            )
    (data / "participants.tsv").write_text(
        "participant\tage\tgender\tvideo_consent\n"
        "201\t20\tf\tyes\n202\t21\tm\tyes\n203\t22\tf\tyes\n204\t23\tm\tno\n"
    )
    (data / "release.toml").write_text(RELEASE_TOML)
    out = data.parent / "out"
    done = build(data, out)
    assert done.returncode == 0, done.stderr
    return data, out / "ommdb-1.0.0"


def release_info(license: str) -> ReleaseInfo:
    return ReleaseInfo("t", "n", ("a",), license, "e", "c", "x@lab")


def test_sixteen_sessions_make_fewer_than_sixty_files(release):
    _, root = release
    files = [p for p in root.rglob("*") if p.is_file()]
    assert len(files) == 39 < 60, len(files)  # 16 data, 12 video, 11 more
    assert len(list((root / "video").glob("*.parquet"))) == 12  # 204 gave no consent
    assert len(list((root / "data").glob("*.parquet"))) == 16


def test_the_loaders_in_the_card_work(release, tmp_path, monkeypatch):
    _, root = release
    monkeypatch.setenv("HF_DATASETS_OFFLINE", "1")
    import datasets
    import mlcroissant

    rows = pq.read_table(root / "sessions.parquet").to_pylist()
    cache = str(tmp_path / "cache")
    samples = datasets.load_dataset(str(root), "samples", split="train", cache_dir=cache)
    assert samples.num_rows == sum(r["n_rows"] for r in rows)
    video = datasets.load_dataset(str(root), "video", split="train", cache_dir=cache)
    assert video.num_rows == sum(r["n_rows"] for r in rows if r["video"])
    first = video[0]["frame"]
    assert first.size == (640, 360) and first.mode == "RGB"  # decoded to a picture
    croissant = mlcroissant.Dataset(jsonld=str(root / "croissant.json"))
    assert sum(1 for _ in croissant.records(record_set="sessions")) == 16
    one = next(iter(croissant.records(record_set="samples")))
    assert "samples/belt_force_n" in one
    table = pq.read_table(next((root / "data").glob("*.parquet")))
    assert "phase3" in table.column_names


def test_the_card_is_what_the_hub_indexes(release):
    _, root = release
    card = (root / "README.md").read_text()
    header = card.split("---")[1]
    assert "license: cc-by-nc-4.0" in header and "license: other" not in header
    for line in ("- robotics", "- breathing", "- human-robot-interaction", "- 1K<n<10K"):
        assert line in header
    assert "config_name: video" in header and "pretty_name: OMMDB test release" in header
    assert "16 sessions of 4 participants," in card
    for section in (
        "## Dataset structure",
        "## Loading",
        "## Uses",
        "## Limitations",
        "## Citation",
    ):
        assert section in card
    assert "@misc{ommdb_1_0_0," in card


def test_licenses_map_to_hub_identifiers_or_other():
    assert license_yaml(release_info("CC-BY-4.0")) == "license: cc-by-4.0\n"
    assert license_yaml(release_info("MIT")) == "license: mit\n"
    custom = license_yaml(release_info("OMMDB research licence"))
    assert custom == "license: other\nlicense_name: OMMDB research licence\nlicense_link: LICENSE\n"


def exif_jpeg(jpeg: bytes) -> bytes:
    """The same picture with an EXIF segment carrying a GPS tag name, as a phone would add."""
    payload = b"Exif\x00\x00MM\x00*GPSLatitude 52.3"
    segment = b"\xff\xe1" + (len(payload) + 2).to_bytes(2, "big") + payload
    return jpeg[:2] + segment + jpeg[2:]


def test_verify_catches_frame_metadata(release, tmp_path):
    _, root = release
    copy = tmp_path / "ommdb-1.0.0"
    shutil.copytree(root, copy)
    path = next((copy / "video").glob("*.parquet"))
    table = pq.read_table(path)
    frames = table.column("frame").to_pylist()
    frames[3] = {"bytes": exif_jpeg(frames[3]["bytes"]), "path": None}
    planted = table.set_column(
        1, table.schema.field("frame"), pa.array(frames, table.schema.field("frame").type)
    )
    pq.write_table(planted, path)
    resum(copy)
    done = label("verify", str(copy))
    assert done.returncode == 1
    assert f"problem: video/{path.name}: frame 3 carries metadata (EXIF, a path)" in done.stdout


def test_verify_catches_video_without_consent(release, tmp_path):
    data, root = release
    withdrawn = tmp_path / "data"
    withdrawn.mkdir()
    (withdrawn / "participants.tsv").write_text(
        (data / "participants.tsv").read_text().replace("201\t20\tf\tyes", "201\t20\tf\tno")
    )
    env = {**os.environ, "OMMDB_PSEUDONYM_KEY": KEY}
    done = label("verify", str(root), "--data", str(withdrawn), env=env)
    assert done.returncode == 1
    lines = [line for line in done.stdout.splitlines() if "gave no video consent" in line]
    assert len(lines) == 4  # 201's four sessions
    assert label("verify", str(root), "--data", str(data), env=env).returncode == 0
