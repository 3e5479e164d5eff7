"""The incremental build: a session whose inputs are unchanged is copied from the cache, a
rebuild gives the same bytes as a clean build, and a change to one session's labels builds
that session alone again."""

from __future__ import annotations

import shutil
import stat

from ommdb_label.cleaning import Cleaned
from ommdb_label.label_store import session_labels, write_labels
from ommdb_label.phases import Region
from ommdb_label.release.build import build_release
from tests.ommdb_label.conftest import label
from tests.ommdb_label.test_release_build import KEY
from tests.ommdb_label.test_verify_faults import release  # noqa: F401
from tests.test_bad_input import digests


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
