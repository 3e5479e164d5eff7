"""What names a participant or shows a face is only its owner's to read, whatever the umask:
the task files, the build report and the release's video tier. The rest of the release is
public and stays world-readable (docs/reliability.md, hostile input)."""

from __future__ import annotations

import os
import stat

import pytest

from ommdb_label.release.build import report_path
from tests.ommdb_label.conftest import label
from tests.ommdb_label.test_verify_faults import truth_labeled_release


def mode(path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


@pytest.fixture
def umask_022():
    old = os.umask(0o022)
    yield
    os.umask(old)


def test_the_build_report_and_the_video_tier_are_private(tmp_path, umask_022):
    data = tmp_path / "data"
    root = truth_labeled_release(data, {"501": ("breathing-lap", "yes")}, seconds=12)
    assert mode(report_path(root)) == 0o600
    assert mode(root / "video") == 0o700
    assert {mode(p) for p in (root / "video").iterdir()} == {0o400}  # and read-only
    assert mode(root) == 0o755 and mode(root / "data") == 0o755
    assert {mode(p) for p in root.glob("*") if p.is_file()} == {0o644}


def test_task_files_are_private(tmp_path, umask_022):
    from tests.conftest import record_fake

    data = tmp_path / "data"
    record_fake(data, "101", "breathing-table", "323", "--duration", "10")
    done = label("export", "--data", str(data), "--to-dir", str(tmp_path / "ls"))
    assert done.returncode == 0, done.stderr
    assert mode(tmp_path / "ls") == 0o700
    assert mode(tmp_path / "ls" / "tasks.json") == 0o600
