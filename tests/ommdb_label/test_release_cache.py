"""The incremental build: a session whose inputs are unchanged is copied from the cache, a
rebuild gives the same bytes as a clean build, and a change to one session's labels builds
that session alone again."""

from __future__ import annotations

import json
import shutil
import stat

from ommdb_label.cleaning import Cleaned
from ommdb_label.label_store import session_labels, write_labels
from ommdb_label.phases import Region
from ommdb_label.release.build import build_release
from ommdb_label.release.checksums import check_release
from ommdb_label.release.verify import verify_release
from tests.ommdb_label.conftest import label
from tests.ommdb_label.test_release_build import KEY
from tests.ommdb_label.test_verify_faults import release, truth_labeled_release  # noqa: F401
from tests.test_bad_input import digests


def modes(root) -> dict[str, int]:
    return {str(p.relative_to(root)): stat.S_IMODE(p.stat().st_mode) for p in root.rglob("*")}


def build(data, out, cache=None):
    report = build_release(data, out, "1.0.0", KEY.encode(), cache=cache)
    assert report.problems == []
    return report


def test_a_rebuild_reuses_unchanged_sessions_and_gives_a_clean_builds_bytes(release, tmp_path):  # noqa: F811
    data = tmp_path / "data"
    shutil.copytree(release.parent.parent / "data", data)
    cache = tmp_path / "cache"
    first = build(data, tmp_path / "a", cache)
    assert (first.reused, len(first.included)) == (0, 2)
    again = build(data, tmp_path / "b", cache)
    assert again.reused == 2
    assert digests(again.root) == digests(first.root) == digests(release)
    assert stat.S_IMODE(cache.stat().st_mode) == 0o700
    assert {stat.S_IMODE(p.stat().st_mode) for p in cache.rglob("*") if p.is_file()} == {0o600}

    session, [labels] = sorted(session_labels(data).items())[0]
    shorter = Cleaned([Region(r.start_s, r.end_s, r.label) for r in labels.regions[:-1]])
    write_labels(data, session, labels.annotator, labels.task, shorter)  # one label fixed
    changed = build(data, tmp_path / "c", cache)
    assert changed.reused == 1
    clean = build(data, tmp_path / "d")  # no cache
    assert digests(changed.root) == digests(clean.root) != digests(first.root)


def test_label_build_says_how_many_it_reused(release, tmp_path):  # noqa: F811
    data = tmp_path / "data"
    shutil.copytree(release.parent.parent / "data", data)
    env = {"OMMDB_PSEUDONYM_KEY": KEY}
    args = ("build", "--data", str(data), "--version", "1.0.0")
    done = label(*args, "--out", str(tmp_path / "a"), env=env)
    assert done.returncode == 0, done.stderr
    assert "2 sessions, 0 of them from the cache, verified" in done.stdout
    assert (data / "cache" / "release-sessions").is_dir()
    done = label(*args, "--out", str(tmp_path / "b"), env=env)
    assert "2 sessions, 2 of them from the cache, verified" in done.stdout
    done = label(*args, "--out", str(tmp_path / "c"), "--no-cache", env=env)
    assert done.stdout.strip().endswith("2 sessions, verified")


def test_a_cache_entry_damaged_since_it_was_kept_is_built_again_and_replaced(release, tmp_path):  # noqa: F811
    data = tmp_path / "data"
    shutil.copytree(release.parent.parent / "data", data)
    cache = tmp_path / "cache"
    build(data, tmp_path / "a", cache)
    kept = sorted(cache.glob("*/*/files/data/*.parquet"))
    assert len(kept) == 2
    blob = bytearray(kept[0].read_bytes())
    blob[len(blob) // 2] ^= 0xFF  # a bit rotted on disk, or a hand that edited it
    kept[0].write_bytes(bytes(blob))
    again = build(data, tmp_path / "b", cache)
    assert again.reused == 1  # the damaged session was built afresh, the other reused
    assert digests(again.root) == digests(release)
    third = build(data, tmp_path / "c", cache)  # and its entry was replaced by a sound one
    assert third.reused == 2
    assert digests(third.root) == digests(release)
    assert not list(cache.glob("*/.*damaged*"))


def test_only_the_builds_own_digests_are_taken_unread(release, tmp_path):  # noqa: F811
    """The build passes the digests of the bytes it wrote; a file changed after that is not
    read again by the build's own verify, but a later `label verify` reads every file."""
    root = tmp_path / release.name
    shutil.copytree(release, root)
    listed = dict(
        reversed(line.split("  ", 1)) for line in (root / "SHA256SUMS").read_text().splitlines()
    )
    rel = next(r for r in listed if r.startswith("data/"))
    (root / rel).write_bytes((root / rel).read_bytes()[::-1])
    assert check_release(root, vouched={rel: listed[rel]}).problems == []
    assert check_release(root, vouched={rel: "0" * 64}).problems == [f"{rel}: checksum differs"]
    assert check_release(root).problems == [f"{rel}: checksum differs"]


def test_the_video_tier_is_shared_with_the_cache_read_only_and_a_changed_file_is_rebuilt(
    tmp_path,
):
    """Video files are hard-linked between the cache and each release, read-only under every
    name; a rebuild makes no copy of them. A file changed in the cache (so made writable, or
    given a new size or time) is not linked again: its session is built afresh."""
    data = tmp_path / "data"
    truth_labeled_release(data, {"501": ("breathing-lap", "yes")}, seconds=12)
    clean = tmp_path / "out" / "ommdb-1.0.0"
    cache = tmp_path / "cache"
    first = build(data, tmp_path / "a", cache)
    [kept] = cache.glob("*/*/files/video/*.parquet")
    [video] = (first.root / "video").iterdir()
    assert video.stat().st_ino == kept.stat().st_ino  # the build's bytes, kept by a link
    again = build(data, tmp_path / "b", cache)
    assert again.reused == 1
    [linked] = (again.root / "video").iterdir()
    assert linked.stat().st_ino == kept.stat().st_ino and kept.stat().st_nlink == 3
    assert {stat.S_IMODE(p.stat().st_mode) for p in (video, linked, kept)} == {0o400}
    assert digests(again.root) == digests(first.root) == digests(clean)
    assert modes(again.root) == modes(clean)
    assert verify_release(again.root) == []  # a read-only link is accepted by verify

    kept.chmod(0o600)
    blob = bytearray(kept.read_bytes())
    blob[len(blob) // 2] ^= 0xFF
    kept.write_bytes(bytes(blob))  # what a hand editing the cache does, to every name
    says = verify_release(again.root)
    assert says == [f"video/{linked.name}: hard-linked (3 links) and writable; copy it"]
    kept.chmod(0o400)  # and made read-only again: the bytes still tell
    assert verify_release(again.root) == [f"video/{linked.name}: checksum differs"]
    third = build(data, tmp_path / "c", cache)
    assert third.reused == 0
    assert digests(third.root) == digests(clean)


def test_the_builds_verify_walks_the_frames_of_an_entry_until_a_verify_has_passed_with_it(
    tmp_path, monkeypatch
):
    """An entry is kept before the build's verify runs; only once a verify has passed with it
    (its `verified` mark) does a rebuild skip walking the frames of its linked video."""
    import ommdb_label.release.video as video

    real, walked = video.clean_header, []

    def counted(jpeg: bytes) -> bytes | None:
        walked.append(1)
        return real(jpeg)

    monkeypatch.setattr(video, "clean_header", counted)
    data = tmp_path / "data"
    truth_labeled_release(data, {"501": ("breathing-lap", "yes")}, seconds=12)
    cache = tmp_path / "cache"
    build(data, tmp_path / "a", cache)
    [mark] = cache.glob("*/*/verified")
    walked.clear()
    assert build(data, tmp_path / "b", cache).reused == 1 and walked == []
    mark.unlink()  # as a build interrupted before its verify leaves its entries
    assert build(data, tmp_path / "c", cache).reused == 1 and walked != []
    assert mark.exists()


def test_an_error_on_the_release_side_leaves_the_cache_entry_alone(release, tmp_path):  # noqa: F811
    """Only an entry that is itself damaged is removed: a file that cannot be written into
    the release being built (here one already there) says nothing of the entry."""
    from ommdb_label.release import session_cache

    data = tmp_path / "data"
    shutil.copytree(release.parent.parent / "data", data)
    cache = tmp_path / "cache"
    build(data, tmp_path / "a", cache)
    entry = sorted(p.parent for p in cache.glob("*/*/built.json"))[0]
    staging = tmp_path / "staging"
    for rel in json.loads((entry / "built.json").read_text())["hashes"]:
        (staging / rel).parent.mkdir(parents=True, exist_ok=True)
        (staging / rel).write_bytes(b"in the way")
    assert session_cache.load(cache, entry.name, staging) is None
    assert entry.is_dir()
    assert {p.read_bytes() for p in staging.rglob("*") if p.is_file()} == {b"in the way"}
