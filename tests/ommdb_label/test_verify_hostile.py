"""`label verify` trusts only the release: a tampered folder is named in one line per fault,
nothing outside the folder is read, and no file whose checksum is wrong is parsed."""

from __future__ import annotations

import hashlib
import os
import shutil

import pytest

from ommdb_label.release.checksums import safe_name
from ommdb_label.release.verify import verify_release
from tests.ommdb_label.release_surgery import resum
from tests.ommdb_label.test_verify_faults import first_data, release  # noqa: F401


@pytest.fixture
def copy(release, tmp_path):  # noqa: F811
    root = tmp_path / "inside" / release.name
    shutil.copytree(release, root)
    assert verify_release(root) == []
    return root


def add_line(root, rel: str, content: bytes) -> None:
    digest = hashlib.sha256(content).hexdigest()
    with (root / "SHA256SUMS").open("a") as f:
        f.write(f"{digest}  {rel}\n")


@pytest.mark.parametrize(
    "name", ["../../outside.txt", "/etc/hostname", "data/./x.parquet", "data//x", "a\\b", "."]
)
def test_a_name_outside_or_not_normalised_is_refused_and_nothing_outside_is_read(copy, name):
    outside = copy.parent.parent / "outside.txt"
    os.mkfifo(outside)  # opened by mistake, it would block verify for ever
    add_line(copy, name, b"x")
    problems = verify_release(copy)
    assert problems == [
        f"SHA256SUMS:{len((copy / 'SHA256SUMS').read_text().splitlines())}: {name!r} is not a "
        "plain relative name inside the release"
    ]


def test_a_data_file_replaced_by_a_symlink_to_a_copy_fails(copy, tmp_path):
    data = first_data(copy)
    elsewhere = tmp_path / "elsewhere.parquet"
    shutil.copy(data, elsewhere)
    data.unlink()
    data.symlink_to(elsewhere)
    rel = f"data/{data.name}"
    assert verify_release(copy) == [f"{rel}: a symlink or special file; releases hold files"]


def test_the_video_folder_replaced_by_a_symlink_fails(copy, tmp_path):
    (copy / "video").mkdir(exist_ok=True)
    shutil.move(copy / "video", tmp_path / "video-elsewhere")
    (copy / "video").symlink_to(tmp_path / "video-elsewhere", target_is_directory=True)
    assert verify_release(copy) == ["video: a symlink or special file; releases hold files"]


def test_a_hard_link_and_a_fifo_fail(copy, tmp_path):
    os.link(copy / "CHANGES", tmp_path / "CHANGES-link")
    os.mkfifo(copy / "pipe")
    assert verify_release(copy) == [
        "CHANGES: hard-linked (2 links) and writable; copy it",
        "pipe: a symlink or special file; releases hold files",
    ]


def test_a_duplicate_line_fails(copy):
    lines = (copy / "SHA256SUMS").read_text().splitlines()
    (copy / "SHA256SUMS").write_text("\n".join([*lines, lines[0]]) + "\n")
    rel = lines[0].split("  ", 1)[1]
    assert verify_release(copy) == [f"SHA256SUMS:{len(lines) + 1}: {rel!r} is listed twice"]


def test_a_flipped_byte_in_a_data_file_is_one_line_naming_it(copy):
    data = first_data(copy)
    blob = bytearray(data.read_bytes())
    blob[len(blob) // 2] ^= 0xFF
    data.write_bytes(bytes(blob))
    assert verify_release(copy) == [f"data/{data.name}: checksum differs"]


def test_a_corrupt_parquet_with_a_right_checksum_is_one_line(copy):
    data = first_data(copy)
    data.write_bytes(data.read_bytes()[:-100])  # its footer cut: a builder's bug, re-summed
    resum(copy)
    problems = verify_release(copy)
    assert f"data/{data.name}: not a readable Parquet file (ArrowInvalid)" in problems


@pytest.mark.parametrize("kind", ["folder", "binary", "garbage line"])
def test_a_sha256sums_that_is_not_a_list_is_one_line(copy, kind):
    sums = copy / "SHA256SUMS"
    sums.unlink()
    if kind == "folder":
        sums.mkdir()
        want = "SHA256SUMS: not a regular file of under 8 MB; rebuild the release"
    elif kind == "binary":
        sums.write_bytes(bytes(range(256)))
        want = "SHA256SUMS: not UTF-8 text; rebuild the release"
    else:
        sums.write_text("hello world\n")
        want = "SHA256SUMS:1: not '<sha256>  <name>'"
    assert verify_release(copy) == [want]


def test_a_croissant_name_outside_the_release_fails(copy):
    import json

    path = copy / "croissant.json"
    doc = json.loads(path.read_text())
    doc["distribution"][0]["contentUrl"] = "../../etc/passwd"
    path.write_text(json.dumps(doc))
    resum(copy)
    problems = verify_release(copy)
    assert (
        "croissant.json: '../../etc/passwd' is not a plain relative name inside the release"
        in problems
    )


@pytest.mark.parametrize(
    ("name", "safe"),
    [
        ("data/a.parquet", True),
        ("README.md", True),
        ("data/*.parquet", True),
        ("../a", False),
        ("a/../b", False),
        ("/a", False),
        ("a/", False),
        ("./a", False),
        ("", False),
        ("a\0b", False),
    ],
)
def test_safe_names(name, safe):
    assert safe_name(name) is safe


def test_a_bad_croissant_name_keeps_mlcroissant_from_opening_it(copy):
    import json

    outside = copy.parent.parent / "outside_sessions.parquet"
    os.mkfifo(outside)  # opened by mlcroissant, it would block verify for ever
    path = copy / "croissant.json"
    doc = json.loads(path.read_text())
    entry = next(d for d in doc["distribution"] if d.get("contentUrl") == "sessions.parquet")
    entry["contentUrl"] = "../../outside_sessions.parquet"
    doc["distribution"][-1]["excludes"] = "/etc/*"
    path.write_text(json.dumps(doc))
    resum(copy)
    problems = verify_release(copy)
    assert problems == [
        "croissant.json: '../../outside_sessions.parquet' is not a plain relative name inside "
        "the release",
        "croissant.json: '/etc/*' is not a plain relative name inside the release",
    ]


def test_a_card_config_outside_the_release_keeps_datasets_from_opening_it(copy, tmp_path):
    card = copy / "README.md"
    card.write_text(
        card.read_text().replace('data_files: "data/*.parquet"', 'data_files: "../x/*"')
    )
    resum(copy)
    problems = verify_release(copy)
    assert "README.md: '../x/*' is not a plain relative name inside the release" in problems
    assert not [p for p in problems if "config" in p]  # datasets never ran


def rewrite_column(path, name, values):
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    i = table.column_names.index(name)
    pq.write_table(table.set_column(i, name, pa.array(values)), path)


@pytest.mark.parametrize(
    ("rel", "column", "values", "says"),
    [
        ("data", "t", "strings", "no column t of the release's type"),
        ("data", "phase4", "lists", "no column phase4 of the release's type"),
        (
            "sessions.parquet",
            "lag_camera_belt_ms",
            "strings",
            "column lag_camera_belt_ms is not float",
        ),
        ("sessions.parquet", "n_rows", "strings", "sessions.parquet: no int column n_rows"),
    ],
)
def test_a_trusted_file_of_the_wrong_types_is_one_line(copy, rel, column, values, says):
    import pyarrow.parquet as pq

    path = first_data(copy) if rel == "data" else copy / rel
    n = pq.read_metadata(path).num_rows
    rewrite_column(path, column, [["x"]] * n if values == "lists" else ["x"] * n)
    resum(copy)
    problems = verify_release(copy)
    assert any(says in p for p in problems), problems
