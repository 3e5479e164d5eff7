"""`label build` on a Dask cluster (`--scheduler`): a local cluster started by the test, two
worker processes, gives the same bytes as a build on this machine."""

from __future__ import annotations

import pytest

from ommdb_label.release.build import build_release
from tests.ommdb_label.conftest import label
from tests.ommdb_label.test_release_build import KEY
from tests.ommdb_label.test_verify_faults import release  # noqa: F401
from tests.test_bad_input import digests

distributed = pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def cluster():
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as local,
        distributed.Client(local) as client,
    ):
        yield local, client


def test_a_build_on_a_dask_cluster_is_byte_identical(release, cluster, tmp_path):  # noqa: F811
    local, client = cluster
    data = release.parent.parent / "data"
    report = build_release(data, tmp_path, "1.0.0", KEY.encode(), executor=client.get_executor())
    assert report.problems == []
    assert "build_or_reuse" in local.scheduler.task_prefixes  # the cluster did the work
    assert digests(report.root) == digests(release)
    assert len(report.included) == 2


def test_label_build_takes_the_scheduler_address(release, cluster, tmp_path):  # noqa: F811
    local, _ = cluster
    data = release.parent.parent / "data"
    done = label(
        "build", "--data", str(data), "--out", str(tmp_path), "--version", "1.0.0",
        "--scheduler", local.scheduler_address,
        env={"OMMDB_PSEUDONYM_KEY": KEY},
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert f"building sessions on the Dask cluster at {local.scheduler_address} (2 workers)" in (
        done.stdout
    )
    assert digests(tmp_path / "ommdb-1.0.0") == digests(release)
