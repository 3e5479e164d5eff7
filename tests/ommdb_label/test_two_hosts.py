"""The real two-host setup, downstream: the belt recorded on the lab's laptop, everything else
on the robot. The laptop's belt reaches the Label Studio task, agreement and the release, and
the laptop's name never reaches the release."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest
from sklearn.metrics import cohen_kappa_score

from ommdb_collect.log.layout import SessionId
from ommdb_collect.log.session import load_session
from ommdb_label.agreement import discretise
from ommdb_label.cleaning import Cleaned
from ommdb_label.label_store import write_labels
from ommdb_label.phases import DEVIANCE
from ommdb_label.release.build import build_release
from ommdb_label.release.verify import verify_release
from ommdb_label.truth import true_regions
from tests.conftest import record_fake
from tests.log_surgery import copy_log, renamed
from tests.ommdb_collect.mcap_read import json_payloads, read_raw
from tests.ommdb_label.conftest import label
from tests.ommdb_label.test_release_build import KEY, RELEASE_TOML

SESSION = "601_breathing-lap_4444"
LAPTOP = "lab-laptop-7"
ON_LAPTOP = {"/belt/force", "/clock/tracking"}


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    root = tmp_path_factory.mktemp("two-hosts")
    record_fake(root / "recorded", "601", "breathing-lap", "4444", "--duration", "20")
    recorded = root / "recorded" / "raw" / "601" / f"{SESSION}.mcap"
    data = root / "data"
    folder = data / "raw" / "601"
    # the robot has no belt; the laptop records the belt and its own clock tracking
    copy_log(
        recorded,
        folder / f"{SESSION}.mcap",
        lambda tp, t, p, d: None if tp == "/belt/force" else (t, p, d),
    )
    copy_log(
        recorded,
        folder / f"{SESSION}.{LAPTOP}.mcap",
        lambda tp, t, p, d: (t, p, d) if tp in ON_LAPTOP else None,
        renamed(SESSION, "601", host=LAPTOP, protocol="{}"),
    )
    truth = true_regions(load_session(data, SessionId.parse(SESSION)))
    cleaned = Cleaned([r for r in truth if r.label != DEVIANCE])
    write_labels(data, SESSION, "a@lab", 1, cleaned)
    late = Cleaned([type(r)(r.start_s + 0.3, r.end_s + 0.3, r.label) for r in cleaned.regions])
    write_labels(data, SESSION, "b@lab", 2, late)
    (data / "participants.tsv").write_text(
        "participant\tage\tgender\tvideo_consent\n601\t33\tfemale\tno\n"
    )
    (data / "release.toml").write_text(RELEASE_TOML)
    return data


def laptop_belt(data):
    topics, metadata, _ = read_raw(data / "raw" / "601" / f"{SESSION}.{LAPTOP}.mcap")
    assert {m["host"] for m in metadata} == {LAPTOP}
    rows = sorted(topics["/belt/force"], key=lambda r: r[2])
    return np.array([r[2] for r in rows]), np.array([f["force_n"] for f in json_payloads(rows)])


def test_the_task_shows_the_laptops_belt(data, tmp_path):
    done = label("export", "--data", str(data), "--to-dir", str(tmp_path / "tasks"))
    assert done.returncode == 0, done.stderr
    (task,) = json.loads((tmp_path / "tasks" / "tasks.json").read_text())
    _, force = laptop_belt(data)
    assert task["data"]["belt"]["force"] == list(np.round(force, 4))
    assert len(task["predictions"][0]["result"]) >= 4  # 20 s of 4444, pre-annotated


def test_agreement_on_the_laptops_belt_grid(data):
    done = label("agreement", "--data", str(data), "--json")
    assert done.returncode == 0, done.stderr
    (pair,) = json.loads(done.stdout)["sessions"]
    session = load_session(data, SessionId.parse(SESSION))
    assert session.stream("belt").host == LAPTOP
    times, _ = laptop_belt(data)
    t = session.seconds(times)
    a = discretise(t, [r for r in true_regions(session) if r.label != DEVIANCE])
    b = discretise(
        t,
        [
            type(r)(r.start_s + 0.3, r.end_s + 0.3, r.label)
            for r in true_regions(session)
            if r.label != DEVIANCE
        ],
    )
    both = (a >= 0) & (b >= 0)
    assert pair["samples"] == both.sum()
    assert pair["kappa4"] == pytest.approx(cohen_kappa_score(a[both], b[both]), abs=1e-9)


def test_the_release_carries_the_laptops_belt_and_not_its_name(data, tmp_path):
    report = build_release(data, tmp_path / "out", "1.0.0", KEY.encode(), jobs=1)
    assert report.problems == [] and report.excluded == []
    (row,) = pq.read_table(report.root / "sessions.parquet").to_pylist()
    table = pq.read_table(report.root / "data" / f"{row['session']}.parquet")
    _, force = laptop_belt(data)
    released = table.column("belt_force_n").to_numpy()
    assert np.isin(released, force).all()  # every value is one the laptop recorded
    assert len(np.unique(released)) > 0.4 * len(released)
    for path in report.root.rglob("*"):
        if path.is_file():
            assert LAPTOP.encode() not in path.read_bytes(), path
    assert verify_release(report.root, data) == []
