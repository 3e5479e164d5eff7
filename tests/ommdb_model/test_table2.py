"""The paper's Table 2 by one command (issue 22, item 3): `train --folds condition` trains a
model on every condition's training sessions and one on each condition's alone, and prints
per test condition the two on the same test sessions. The figures are checked against the
saved models scored again here with scikit-learn."""

from __future__ import annotations

import json

import numpy as np
import pytest
from sklearn.metrics import f1_score

torch = pytest.importorskip("torch", reason="the model extra: pip install -e '.[model]'")
cv2 = pytest.importorskip("cv2", reason="the model extra: pip install -e '.[model]'")

from ommdb_estimate.features import session_flow  # noqa: E402
from ommdb_model.evaluation import session_logits  # noqa: E402
from ommdb_model.features import IGNORED, raw_inputs  # noqa: E402
from ommdb_model.model_file import load  # noqa: E402
from ommdb_model.release_data import Release  # noqa: E402
from tests.ommdb_label.test_verify_faults import truth_labeled_release  # noqa: E402
from tests.ommdb_model.conftest import model  # noqa: E402

CONDITIONS = ("breathing-table", "not-breathing-lap")
# 6 sessions a condition: the split's round(20%) and round(10%) give each 4 to train on, a
# validation and a test session. Breathing-lap's 3 give a test session and none to validate
# on: the all-conditions model tests it, and it has no model of its own.
PEOPLE = {f"6{30 + i}": (CONDITIONS[i // 6], "yes") for i in range(12)}
PEOPLE |= {f"6{50 + i}": ("breathing-lap", "yes") for i in range(3)}


@pytest.fixture(scope="module")
def release(tmp_path_factory):
    return truth_labeled_release(tmp_path_factory.mktemp("table2") / "data", PEOPLE, seconds=12)


def macro_f1(saved, the_release: Release, names: list[str]) -> float:
    truth, guess = [], []
    for s in the_release.sessions:
        if s["session"] in names:
            inputs = raw_inputs(the_release.rows(s), session_flow(the_release.frames(s)))
            truth.append(inputs.labels)
            guess.append(session_logits(saved.net, saved.scaling, inputs).argmax(1))
    truth, guess = np.concatenate(truth), np.concatenate(guess)
    keep = truth != IGNORED
    return f1_score(truth[keep], guess[keep], labels=[0, 1, 2], average="macro", zero_division=0)


@pytest.mark.slow
def test_condition_folds_print_the_same_and_the_all_conditions_model_per_test_condition(
    release, tmp_path
):
    out, cache = tmp_path / "run", tmp_path / "cache"
    done = model(
        "train", str(release), "--folds", "condition", "--out", str(out),
        "--cache", str(cache), "--max-epochs", "2", "--jobs", "2",
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    results = json.loads((out / "results.json").read_text())
    folds = results["fold_results"]
    assert [f["name"] for f in folds] == [
        "condition split",
        *(f"condition split, {c} only" for c in CONDITIONS),
    ]
    assert folds[0]["sessions"] == {"train": 10, "validation": 2, "test": 3}
    assert [f["sessions"] for f in folds[1:]] == [{"train": 4, "validation": 1, "test": 1}] * 2
    assert [f["threads"] for f in folds] == [1, 1, 1]  # side by side
    the_release = Release.open(release)
    every = load(out / "fold-0" / "model.pt")
    lines = [line for line in done.stdout.splitlines() if line.startswith("table 2: ")]
    assert len(lines) == 3
    lap = [s for s in every.test_sessions if "_breathing-lap_" in s]
    assert lines[0] == (
        "table 2: breathing-lap: no model of its own (the split has no session of it to train, "
        f"validate or test on), all {macro_f1(every, the_release, lap):.3f} (cue + lag "
        f"{folds[0]['by_condition']['breathing-lap']['cue_lag']:.3f})"
    )
    for k, condition in enumerate(CONDITIONS, start=1):
        same = load(out / f"fold-{k}" / "model.pt")
        assert same.test_sessions == [s for s in every.test_sessions if f"_{condition}_" in s]
        same_f1 = macro_f1(same, the_release, same.test_sessions)
        all_f1 = macro_f1(every, the_release, same.test_sessions)
        assert lines[k].startswith(
            f"table 2: {condition}: same {same_f1:.3f}, all {all_f1:.3f}, "
            f"delta {all_f1 - same_f1:+.3f} (cue + lag "
        )
    # the mean and the confusion are the all-conditions model's alone: each frame once
    assert f"mean macro F1 {folds[0]['macro_f1']:.3f} over 1 fold" in done.stdout
    assert results["summary"]["folds_in_mean"] == 1 and len(folds) == 3
    assert np.sum(results["confusion"]) == folds[0]["frames"]
    assert "| test condition | same F1 | all F1 | delta F1 |" in (out / "report.md").read_text()
    # a one-condition model validates on its condition's validation session
    again = model(
        "evaluate", str(out / "fold-1" / "model.pt"), str(release), "--cache", str(cache),
        "--split", "validation",
    )  # fmt: skip
    assert again.returncode == 0, again.stderr
    assert "condition split, breathing-table only: 1 validation sessions" in again.stdout
