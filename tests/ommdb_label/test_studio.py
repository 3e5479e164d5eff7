"""Export, annotation by two users, import and agreement against a real Label Studio."""

from __future__ import annotations

import json
import shutil
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import httpx
import numpy as np
import pyarrow.parquet as pq
import pytest
from label_studio_sdk import LabelStudio
from sklearn.metrics import cohen_kappa_score

from ommdb_collect.log.layout import SessionId
from ommdb_collect.log.session import load_session
from ommdb_label.belt_series import belt_series
from tests.conftest import record_fake
from tests.ommdb_label.conftest import free_port, label

SESSIONS = [("breathing-lap", "4444"), ("not-breathing-table", "323"), ("breathing-table", "535")]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    data = tmp_path_factory.mktemp("studio") / "data"
    for condition, cadence in SESSIONS:
        record_fake(data, "201", condition, cadence, "--duration", "40")
    return data


@pytest.fixture(scope="module")
def labeled(recorded, label_studio):
    env = label_studio.env(OMMDB_LS_PROJECT="ommdb-test")
    outputs = []
    for args in (
        ["export", "--overlap", "0.5", "--seed", "3"],
        ["export", "--overlap", "0.5", "--seed", "3"],
        ["simulate-annotators"],
        ["import"],
        ["agreement", "--json"],
    ):
        done = label(*args, "--data", str(recorded), env=env)
        assert done.returncode == 0, (args, done.stderr)
        outputs.append(done)
    return recorded, outputs


def client(server) -> LabelStudio:
    return LabelStudio(base_url=server.url, api_key=server.token)


def project(server):
    return next(p for p in client(server).projects.list() if p.title == "ommdb-test")


def test_export_creates_the_project_and_adds_each_session_once(labeled, label_studio):
    _data, (first, second, *_rest) = labeled
    assert "3 new tasks" in first.stdout and "overlap 2 sessions" in first.stdout
    assert "0 new tasks, 3 already there" in second.stdout
    p = project(label_studio)
    assert "TimeSeriesLabels" in p.label_config and 'valueType="json"' in p.label_config
    assert "sudden inflection" in p.expert_instruction
    tasks = list(client(label_studio).tasks.list(project=p.id, fields="all"))
    assert len(tasks) == 3
    for t in tasks:
        belt = t.data["belt"]
        assert len(belt["time"]) == len(belt["force"]) == len(belt["smoothed"]) == len(belt["cue"])
        assert len(belt["time"]) > 40 * 20
        assert t.predictions and t.predictions[0].model_version.startswith("ommdb")


def test_import_writes_cleaned_labels_per_annotator(labeled):
    data, outputs = labeled
    assert "imported 5 annotations" in outputs[3].stdout  # 3 sessions, 2 of them twice
    folders = sorted(p.name for p in (data / "labels").iterdir() if p.is_dir())
    assert len(folders) == 3
    overlap = json.loads((data / "labels" / "overlap.json").read_text())["sessions"]
    for session in folders:
        files = sorted(p.name for p in (data / "labels" / session).glob("*.json"))
        assert len(files) == (2 if session in overlap else 1)
        record = json.loads((data / "labels" / session / files[0]).read_text())
        assert record["session"] == session and record["regions"]
        labels = {r["label"] for r in record["regions"]}
        assert labels <= {"inhale", "top-hold", "exhale", "bottom-hold"}


def test_agreement_kappa_equals_scikit_learn(labeled):
    data, outputs = labeled
    report = json.loads(outputs[4].stdout)
    assert len(report["sessions"]) == 2
    for pair in report["sessions"]:
        series = belt_series(load_session(data, SessionId.parse(pair["session"])))
        codes = []
        for annotator in pair["annotators"]:
            path = data / "labels" / pair["session"] / f"{annotator.replace('@', '_')}.json"
            record = json.loads(path.read_text())
            order = ["inhale", "top-hold", "exhale", "bottom-hold"]
            c = np.full(len(series.t_s), -1)
            for r in record["regions"]:
                c[(series.t_s >= r["start_s"]) & (series.t_s < r["end_s"])] = order.index(
                    r["label"]
                )
            for r in record["deviance"]:
                c[(series.t_s >= r["start_s"]) & (series.t_s < r["end_s"])] = -2
            codes.append(c)
        both = (codes[0] >= 0) & (codes[1] >= 0)
        assert pair["samples"] == both.sum()
        assert pair["kappa4"] == pytest.approx(cohen_kappa_score(codes[0][both], codes[1][both]))
        assert pair["percent4"] > 0.85
    assert 0.8 < report["mean"]["kappa4"] <= 1


def test_the_key_never_reaches_output_or_files(labeled, label_studio):
    data, outputs = labeled
    for done in outputs:
        assert label_studio.token not in done.stdout + done.stderr
    for path in data.rglob("*"):
        if path.is_file():
            assert label_studio.token.encode() not in path.read_bytes(), path


def test_import_from_an_export_file_gives_the_same_labels(labeled, label_studio, tmp_path):
    data, _ = labeled
    p = project(label_studio)
    export = httpx.get(
        f"{label_studio.url}/api/projects/{p.id}/export?exportType=JSON",
        headers={"Authorization": f"Token {label_studio.token}"},
        timeout=60,
    )
    export_file = tmp_path / "export.json"
    export_file.write_bytes(export.content)
    other = tmp_path / "data"
    shutil.copytree(data / "raw", other / "raw")  # the sessions, without their labels
    done = label("import", "--from-file", str(export_file), "--data", str(other))
    assert done.returncode == 0, done.stderr

    # a JSON export names annotators by user id only (no emails), so compare the labels
    def labels(root):
        found = {}
        for path in root.glob("labels/*/*.json"):
            record = json.loads(path.read_text())
            found.setdefault(path.parent.name, []).append((record["regions"], record["deviance"]))
        return {k: sorted(v, key=json.dumps) for k, v in found.items()}

    assert labels(other) == labels(data)
    assert sorted(p.name for p in other.glob("labels/*/*.json"))[0].startswith("user-")


def test_a_malformed_export_is_one_line(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"not": "a list"}')
    done = label("import", "--from-file", str(bad), "--data", str(tmp_path / "d"))
    assert done.returncode == 1
    assert done.stderr.strip().splitlines() == [
        f"error: {bad}: not a Label Studio JSON export (want a list of tasks with 'data'); "
        "export the project as JSON"
    ]


def test_unreachable_server_and_wrong_key_are_one_line(recorded, label_studio):
    dead = f"http://127.0.0.1:{free_port()}"
    done = label("export", "--data", str(recorded), "--url", dead, env=label_studio.env())
    assert done.returncode == 1
    assert done.stderr.strip().splitlines() == [
        f"error: {dead}: cannot reach Label Studio (ConnectError); is it running?"
    ]
    wrong = label(
        "export", "--data", str(recorded), env=label_studio.env(LABEL_STUDIO_API_KEY="0" * 40)
    )
    assert wrong.returncode == 1
    line = wrong.stderr.strip().splitlines()[-1]
    assert line.startswith(f"error: {label_studio.url}: key refused") and "0" * 40 not in line


def test_to_dir_writes_import_files_and_never_overwrites(recorded, tmp_path):
    out = tmp_path / "files"
    done = label("export", "--data", str(recorded), "--to-dir", str(out), "--overlap", "0.5")
    assert done.returncode == 0, done.stderr
    tasks = json.loads((out / "tasks.json").read_text())
    assert len(tasks) == 3 and all("belt" in t["data"] and t["predictions"] for t in tasks)
    root = ET.fromstring((out / "labeling-config.xml").read_text())
    assert {e.get("value") for e in root.iter("Label")} == {
        "Inhale",
        "Top Hold",
        "Exhale",
        "Bottom Hold",
        "Deviance",
    }
    again = label("export", "--data", str(recorded), "--to-dir", str(out))
    assert again.returncode == 1 and "exists; nothing is overwritten" in again.stderr


def test_a_task_renders_in_chromium_with_the_pre_annotations(recorded, label_studio, tmp_path):
    """A config the UI cannot show is a bug: open a pre-annotated task in headless Chromium."""
    webdriver = pytest.importorskip("selenium.webdriver")
    from selenium.webdriver.common.by import By

    for exe in ("/usr/bin/chromium", "/usr/bin/chromedriver"):
        if not Path(exe).exists():
            pytest.fail(f"{exe} missing: apt install chromium chromium-driver (scripts/setup)")
    env = label_studio.env(OMMDB_LS_PROJECT="ommdb-render")
    assert label("export", "--data", str(recorded), "--overlap", "0", env=env).returncode == 0
    p = next(p for p in client(label_studio).projects.list() if p.title == "ommdb-render")
    task = next(iter(client(label_studio).tasks.list(project=p.id, fields="all")))
    opts = webdriver.ChromeOptions()
    for flag in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--window-size=1600,1000",
        f"--user-data-dir={tmp_path / 'chrome'}",
    ):
        opts.add_argument(flag)
    opts.binary_location = "/usr/bin/chromium"
    browser = webdriver.Chrome(
        service=webdriver.ChromeService("/usr/bin/chromedriver"), options=opts
    )
    try:
        browser.get(f"{label_studio.url}/user/login/")
        browser.find_element(By.NAME, "email").send_keys(label_studio.admin)
        browser.find_element(By.NAME, "password").send_keys(label_studio.password)
        browser.find_element(By.CSS_SELECTOR, "button[type=submit], input[type=submit]").click()
        time.sleep(1)
        browser.get(f"{label_studio.url}/projects/{p.id}/data?task={task.id}")
        expected = len(task.predictions[0].result)
        seen = {}
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            seen = browser.execute_script("""return {
                curves: Array.from(document.querySelectorAll('svg path'))
                    .filter(p => (p.getAttribute('d') || '').length > 1000).length,
                listed: document.querySelectorAll('.lsf-tree__node_type_timeseriesregion').length,
                regions: document.querySelectorAll('svg .region').length,
                title: document.body.innerText.includes('Session 201_')};""")
            if seen["curves"] >= 3 and seen["regions"] >= expected and seen["title"]:
                break
            time.sleep(1)
        browser.save_screenshot(str(tmp_path / "task.png"))
    finally:
        browser.quit()
    assert seen["title"], seen
    assert seen["curves"] >= 3, seen  # force, smoothed force and cue channels drawn
    # every pre-annotated region drawn over the channels, and listed in the panel (the
    # panel's list is virtual: it holds only the rows in view)
    assert expected > 5 and seen["regions"] == expected, seen
    assert seen["listed"] >= 1, seen  # how many rows show depends on the window


def test_a_release_from_workflow_labels_builds_and_verifies(labeled, tmp_path):
    import os

    from tests.ommdb_label.test_release_build import RELEASE_TOML

    data, _ = labeled
    (data / "participants.tsv").write_text(
        "participant\tage\tgender\tvideo_consent\n201\t24\tfemale\tno\n"
    )
    (data / "release.toml").write_text(RELEASE_TOML)
    env = {**os.environ, "OMMDB_PSEUDONYM_KEY": "s" * 40}
    done = label(
        "build", "--data", str(data), "--out", str(tmp_path), "--version", "0.1.0", env=env
    )
    assert done.returncode == 0, done.stdout + done.stderr
    root = tmp_path / "ommdb-0.1.0"
    sessions = pq.read_table(root / "sessions.parquet").to_pylist()
    assert len(sessions) == 3 and sum(r["annotators"] == 2 for r in sessions) == 2
    assert not (root / "video").exists()  # no consent, no video
    assert label("verify", str(root), "--data", str(data)).returncode == 0


def test_region_times_survive_the_server_round_trip_within_a_millisecond(labeled):
    """What the simulated annotators posted through the server is what import wrote: a shift
    in export or import would move both annotators alike and leave kappa unchanged."""
    from ommdb_label.simulated_annotators import PAIR

    data, _ = labeled
    compared = 0
    for folder in sorted(p for p in (data / "labels").iterdir() if p.is_dir()):
        session = load_session(data, SessionId.parse(folder.name))
        for annotator in PAIR:
            path = folder / f"{annotator.email.replace('@', '_')}.json"
            if not path.exists():
                continue
            posted = [r for r in annotator.label(session) if r.label != "deviance"]
            stored = json.loads(path.read_text())["regions"]
            assert [r["label"] for r in stored] == [r.label for r in posted]
            for got, want in zip(stored, posted, strict=True):
                assert abs(got["start_s"] - want.start_s) < 1e-3, (folder.name, got, want)
                assert abs(got["end_s"] - want.end_s) < 1e-3, (folder.name, got, want)
                compared += 1
    assert compared > 30
