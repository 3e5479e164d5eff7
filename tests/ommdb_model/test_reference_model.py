"""The reference model in its tiny form (CI's): it trains on a small release, saves each fold,
and a saved fold scores again to the same figure; its parts are checked against independent
references. Its score on the fake study is measured, not tested (docs/reference-model.md)."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from sklearn.metrics import confusion_matrix, f1_score

torch = pytest.importorskip("torch", reason="the model extra: pip install -e '.[model]'")
cv2 = pytest.importorskip("cv2", reason="the model extra: pip install -e '.[model]'")

from ommdb_estimate.features import MotorStream, Scaling, session_flow, session_motor  # noqa: E402
from ommdb_model.errors import ModelInputError  # noqa: E402
from ommdb_model.evaluation import scores, session_logits, window_logits  # noqa: E402
from ommdb_model.features import IGNORED, Inputs, fit_scaling, raw_inputs, scaled  # noqa: E402
from ommdb_model.model_file import load, save  # noqa: E402
from ommdb_model.network import BreathingPhaseNet  # noqa: E402
from ommdb_model.release_data import Release  # noqa: E402
from ommdb_model.training import TrainingSettings, fit  # noqa: E402
from ommdb_model.windows import Packed  # noqa: E402
from tests.ommdb_label.test_verify_faults import truth_labeled_release  # noqa: E402
from tests.ommdb_model.conftest import model  # noqa: E402

WINDOWED = ("flow", "imu", "motor", "labels")
PEOPLE = {
    "611": ("breathing-table", "yes"),
    "612": ("not-breathing-table", "yes"),  # two of a condition: a camera to swap with
    "613": ("not-breathing-table", "yes"),
}


@pytest.fixture(scope="module")
def release(tmp_path_factory):
    return truth_labeled_release(tmp_path_factory.mktemp("model") / "data", PEOPLE, seconds=20)


@pytest.fixture(scope="module")
def run(release, tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "out"
    cache = out.parent / "cache"
    args = ("--folds", "participant", "--out", str(out), "--cache", str(cache))
    done = model("train", str(release), *args, "--max-epochs", "2", "--jobs", "2")
    assert done.returncode == 0, done.stderr
    return out, cache, done


def test_trains_saves_and_reports_every_fold(run):
    out, _, done = run
    lines = [line for line in done.stdout.splitlines() if "macro F1" in line]
    folds = [
        line for line in lines if line.startswith("participant fold") and "test sessions" in line
    ]
    assert len(folds) == 3 and all("always hold" in line for line in folds)
    assert lines[-1].startswith("mean macro F1") and "best naive baseline" in lines[-1]
    results = json.loads((out / "results.json").read_text())
    assert len(results["fold_results"]) == 3
    for fold in results["fold_results"]:
        assert fold["epochs"] == 2 and fold["sessions"] == {"train": 1, "validation": 1, "test": 1}
        confusion = np.array(fold["confusion"])
        assert confusion.sum() == fold["frames"] > 150
    assert results["settings"]["window"] == 100  # 10 s, chosen on validation (the paper's 1 s)
    for name in ("confusion.png", f"{results['figure_session']}.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    table = (out / "report.md").read_text()
    assert table.count("| participant fold ") == 3 and "best naive baseline" in table
    assert sorted(p.name for p in out.glob("fold-*/model.pt")) == ["model.pt"] * 3
    # two folds at a time, each on one thread (as each fold found it), saved where its
    # results say
    assert results["folds_side_by_side"] == 2
    assert [f["threads"] for f in results["fold_results"]] == [1, 1, 1]
    names = [load(out / f"fold-{k}" / "model.pt").fold for k in range(3)]
    assert names == [f["name"] for f in results["fold_results"]] == sorted(names)


def test_a_saved_fold_scores_again_to_the_same_figure(run, release):
    out, cache, _ = run
    results = json.loads((out / "results.json").read_text())
    done = model("evaluate", str(out / "fold-1" / "model.pt"), str(release), "--cache", str(cache))
    assert done.returncode == 0, done.stderr
    assert f"macro F1 {results['fold_results'][1]['macro_f1']:.3f}" in done.stdout


def fold_testing(out, condition: str) -> int:
    """The fold whose test session is of `condition`."""
    for k in range(3):
        if condition in load(out / f"fold-{k}" / "model.pt").test_sessions[0]:
            return k
    raise AssertionError(condition)


def test_evaluate_scores_the_same_sessions_with_the_camera_late_and_swapped(run, release, tmp_path):
    """Each figure equals the saved model's score on inputs built here from the release's own
    frames: the flow late by whole rows, or the other not-breathing-table session's flow. The
    fold's weights are drawn afresh: two epochs learn to say hold whatever the picture, and an
    untrained network's guesses move with every input. Not every draw's do: seeds 1 and 3
    say one class throughout, and seed 0 scored the windows as the whole session (0.254) on
    round 35's frames; the guard below names such a draw."""
    out, cache, _ = run
    trained = load(out / f"fold-{fold_testing(out, 'not-breathing-table')}" / "model.pt")
    torch.manual_seed(2)
    path = tmp_path / "model.pt"
    save(path, replace(trained, net=BreathingPhaseNet(trained.net.flow_shape).eval()))
    args = ("--cache", str(cache), "--shift-flow", "1,3", "--swap-camera", "--windows")
    args += ("--jobs", "1")
    done = model("evaluate", str(path), str(release), *args)
    assert done.returncode == 0, done.stderr
    saved, the_release = load(path), Release.open(release)
    by_name = {s["session"]: s for s in the_release.sessions}

    def own(name: str) -> Inputs:
        s = by_name[name]
        return raw_inputs(the_release.rows(s), session_flow(the_release.frames(s)))

    (test_name,) = saved.test_sessions
    test = own(test_name)
    (partner,) = [n for n in by_name if "not-breathing-table" in n and n != test_name]
    swapped_flow = np.zeros_like(test.flow)
    n = min(len(test.flow), len(own(partner).flow))
    swapped_flow[:n] = own(partner).flow[:n]
    late = [np.concatenate([np.zeros_like(test.flow[:k]), test.flow[:-k]]) for k in (1, 3)]

    def f1(flow) -> float:
        guess = session_logits(saved.net, saved.scaling, replace(test, flow=flow)).argmax(1)
        return scores(test.labels, guess).macro_f1

    def windows_f1() -> float:
        def rows(i: int) -> Inputs:
            return replace(test, **{f: getattr(test, f)[i : i + 10] for f in WINDOWED})

        chunks = [
            session_logits(saved.net, saved.scaling, rows(i))
            for i in range(0, len(test.labels), 10)
        ]
        return scores(test.labels, np.concatenate(chunks).argmax(1)).macro_f1

    lines = done.stdout.strip().splitlines()
    names = ["", ": flow 1 row late", ": flow 3 rows late", ": camera swapped"]
    names.append(": 10-row windows from a zero state")
    flows = [test.flow, *late, swapped_flow]
    figures = [f"{f1(flow):.3f}" for flow in flows] + [f"{windows_f1():.3f}"]
    assert len(set(figures)) == len(figures), figures  # else two lines could swap unseen
    assert len(lines) == 5
    for line, name, figure in zip(lines, names, figures, strict=True):
        assert line == (
            f"{saved.fold}{name}: 1 test sessions, {(test.labels != IGNORED).sum()} frames: "
            f"macro F1 {figure} (not-breathing-table {figure})"
        )


def test_evaluate_on_the_validation_sessions_scores_the_next_folds_participant(run, release):
    """Settings are chosen on validation sessions (issue 22, item 4): each participant fold
    validates on the next fold's participant, whose session is that fold's test."""
    out, cache, _ = run
    done = model(
        "evaluate",
        str(out / "fold-0" / "model.pt"),
        str(release),
        "--cache",
        str(cache),
        "--split",
        "validation",
    )
    assert done.returncode == 0, done.stderr
    saved, the_release = load(out / "fold-0" / "model.pt"), Release.open(release)
    (name,) = load(out / "fold-1" / "model.pt").test_sessions
    (session,) = [s for s in the_release.sessions if s["session"] == name]
    validation = raw_inputs(the_release.rows(session), session_flow(the_release.frames(session)))
    guess = session_logits(saved.net, saved.scaling, validation).argmax(1)
    figure = scores(validation.labels, guess).macro_f1
    assert "participant fold 0: 1 validation sessions" in done.stdout
    assert f"macro F1 {figure:.3f} ({validation.condition} {figure:.3f})" in done.stdout
    bad = model("evaluate", str(out / "fold-0" / "model.pt"), str(release), "--split", "train")
    assert bad.returncode == 2 and "--split train: use test or validation" in bad.stderr


def test_a_camera_with_none_to_swap_with_or_a_shift_of_none_is_one_line_and_exit_2(run, release):
    out, cache, _ = run
    lone = out / f"fold-{fold_testing(out, '_breathing-table')}" / "model.pt"
    done = model("evaluate", str(lone), str(release), "--cache", str(cache), "--swap-camera")
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1
    assert "no other breathing-table session to swap its camera with" in done.stderr
    for bad in ("0", "2,x"):
        shift = model("evaluate", str(lone), str(release), "--shift-flow", bad)
        assert shift.returncode == 2
        assert f"--shift-flow {bad}: give whole rows of 1 or more" in shift.stderr


def baselines(stdout: str, k: int) -> str:
    """Fold k's line from its first baseline on."""
    line = next(x for x in stdout.splitlines() if x.startswith(f"participant fold {k}: 1 test"))
    return line[line.index("(cue + lag") : line.index("; best epoch")]


def test_a_model_trained_without_the_camera_never_saw_it_and_is_not_exported(
    run, release, tmp_path
):
    trained, cache, full = run
    out = tmp_path / "blind"
    args = ("--folds", "participant", "--out", str(out), "--cache", str(cache), "--jobs", "1")
    done = model(
        "train",
        str(release),
        *args,
        "--max-epochs",
        "1",
        "--only-folds",
        "1",
        "--without",
        "camera",
    )
    assert done.returncode == 0, done.stderr
    assert json.loads((out / "results.json").read_text())["without"] == "camera"
    saved = load(out / "fold-0" / "model.pt")
    assert saved.without == "camera"
    assert (saved.scaling.flow_mean, saved.scaling.flow_std) == (0.0, 1.0)  # all zeros
    assert saved.scaling.imu_std.min() > 0  # the IMU was there
    export = model("export", str(out / "fold-0" / "model.pt"), "--out", str(tmp_path / "m.onnx"))
    assert export.returncode == 2 and not (tmp_path / "m.onnx").exists()
    assert "an ablation, trained without the camera; export a full model" in export.stderr
    k = fold_testing(trained, "_breathing-table")  # where the motor slope is a guess
    still = model(
        *("train", str(release), "--folds", "participant", "--out", str(tmp_path / "still")),
        *("--cache", str(cache), "--jobs", "1", "--max-epochs", "1", "--only-folds", str(k + 1)),
        *("--without", "imu-motor"),
    )
    assert still.returncode == 0, still.stderr
    # the guesses that read no person keep the motor the model was trained without
    assert "motor slope nan" not in baselines(full.stdout, k)
    assert baselines(still.stdout, k) == baselines(full.stdout, k)
    bad = model(
        "train",
        str(release),
        "--folds",
        "participant",
        "--out",
        str(tmp_path / "o"),
        "--without",
        "belt",
    )
    assert bad.returncode == 2 and "--without belt: use camera or imu-motor" in bad.stderr


def test_bad_input_is_one_line_and_exit_2(run, release, tmp_path):
    out, cache, _ = run
    again = model("train", str(release), "--folds", "participant", "--out", str(out))
    assert again.returncode == 2 and "exists; give a new folder" in again.stderr
    assert len(again.stderr.strip().splitlines()) == 1
    no_release = model(
        "train", str(tmp_path), "--folds", "participant", "--out", str(tmp_path / "o")
    )
    assert no_release.returncode == 2 and "no sessions.parquet" in no_release.stderr
    (tmp_path / "x.pt").write_bytes(b"not a model")
    bad = model("evaluate", str(tmp_path / "x.pt"), str(release))
    assert bad.returncode == 2 and "not a model saved by" in bad.stderr
    folds = model("train", str(release), "--folds", "random", "--out", str(tmp_path / "o"))
    assert folds.returncode == 2 and "use participant or condition" in folds.stderr
    few = model("train", str(release), "--folds", "condition", "--out", str(tmp_path / "o"))
    assert few.returncode == 2 and len(few.stderr.strip().splitlines()) == 1
    assert "no video session in the condition split's validation, test" in few.stderr
    long = model(
        "train", str(release), "--folds", "participant", "--out", str(tmp_path / "o"),
        "--cache", str(cache), "--window", "1000",
    )  # fmt: skip
    assert long.returncode == 2 and len(long.stderr.strip().splitlines()) == 1
    assert "the training sessions hold no window of 1000 rows" in long.stderr
    assert not (tmp_path / "o").exists()


def test_no_video_is_named(tmp_path):
    release = truth_labeled_release(tmp_path / "data", {"621": ("breathing-lap", "no")}, 12)
    done = model("train", str(release), "--folds", "participant", "--out", str(tmp_path / "o"))
    assert done.returncode == 2 and "no session has video" in done.stderr


def test_scores_agree_with_scikit_learn():
    rng = np.random.default_rng(3)
    truth = rng.choice([0, 1, 2, IGNORED], 2000, p=[0.3, 0.4, 0.2, 0.1])
    guess = np.where(rng.random(2000) < 0.6, np.clip(truth, 0, 2), rng.integers(0, 3, 2000))
    s = scores(truth, guess)
    keep = truth != IGNORED
    assert s.macro_f1 == pytest.approx(f1_score(truth[keep], guess[keep], average="macro"))
    assert s.per_class_f1 == pytest.approx(list(f1_score(truth[keep], guess[keep], average=None)))
    assert (s.confusion == confusion_matrix(truth[keep], guess[keep])).all()
    assert s.frames == keep.sum()


def test_the_motor_velocity_is_the_change_since_the_frame_before_in_spans_a_second():
    """Frames at 10 Hz: 0, 1, 3 and 6 mm are 0, 10, 20 and 30 mm/s, the first one still as
    the first flow is; a session gives what the live stream gives frame by frame."""
    positions = np.array([0.0, 1.0, 3.0, 6.0], np.float32)
    motor = session_motor(positions)
    assert motor.shape == (4, 2) and motor.dtype == np.float32
    assert motor[:, 0].tolist() == positions.tolist()
    assert motor[:, 1] == pytest.approx([0.0, 10.0, 20.0, 30.0])
    stream = MotorStream()
    assert np.array_equal(np.stack([stream.next(float(p)) for p in positions]), motor)
    assert session_motor(np.zeros(0, np.float32)).shape == (0, 2)
    scaling = Scaling.fit(
        [np.zeros((4, 2, 1, 1))], [np.zeros((4, 6))], [motor + np.array([2.0, 0.0])]
    )
    assert (scaling.motor_min, scaling.motor_max) == (2.0, 8.0)  # the position's span, 6 mm
    _, _, scaled_motor = scaling.scale(np.zeros((4, 2, 1, 1)), np.zeros((4, 6)), motor)
    assert scaled_motor[:, 0] == pytest.approx([-1 / 3, -1 / 6, 1 / 6, 2 / 3])
    assert scaled_motor[:, 1] == pytest.approx([0.0, 10 / 6, 20 / 6, 30 / 6])


def test_flow_sees_a_texture_move_down():
    """A texture moving 4 px down per frame at full size moves 1 px at the quarter size the
    flow is computed at."""
    rng = np.random.default_rng(0)
    noise = cv2.GaussianBlur(rng.uniform(0, 255, (480, 640)).astype(np.float32), (0, 0), 6)
    texture = ((noise - noise.min()) / np.ptp(noise) * 255).astype(np.uint8)
    frames = [
        cv2.imencode(".jpg", np.dstack([texture[60 - 4 * k : 420 - 4 * k]] * 3))[1].tobytes()
        for k in range(4)
    ]
    flow = session_flow(frames)
    assert flow.shape == (4, 2, 9, 16)
    assert np.abs(flow[0]).max() == 0
    middle = flow[1:, :, 2:-2, 2:-2]
    assert np.median(middle[:, 1]) == pytest.approx(1.0, abs=0.05)  # y: down
    assert abs(np.median(middle[:, 0])) < 0.02  # x: still


def inputs(n: int, seed: int, label: int | None = None) -> Inputs:
    rng = np.random.default_rng(seed)
    labels = rng.integers(0, 3, n) if label is None else np.full(n, label)
    return Inputs(
        f"s{seed}",
        rng.normal(size=(n, 2, 8, 12)).astype(np.float32),
        rng.normal(size=(n, 6)).astype(np.float32),
        rng.random((n, 2)).astype(np.float32),
        labels,
    )


def test_window_outputs_are_each_window_run_alone_from_a_zero_state():
    torch.manual_seed(1)
    net = BreathingPhaseNet((8, 12)).eval()
    session = inputs(47, 4)  # four windows of 10 and one of 7
    scaling = fit_scaling([session])

    def rows(i: int) -> Inputs:
        return replace(session, **{f: getattr(session, f)[i : i + 10] for f in WINDOWED})

    alone = np.concatenate([session_logits(net, scaling, rows(i)) for i in range(0, 47, 10)])
    windowed = window_logits(net, scaling, session)
    assert windowed.shape == (47, 3)
    assert np.allclose(windowed, alone, atol=1e-6)
    assert not np.allclose(windowed, session_logits(net, scaling, session), atol=1e-3)


def test_windows_are_a_second_every_half_second_within_a_session():
    sessions = [inputs(23, 1, label=0), inputs(15, 2, label=2)]
    packed = Packed.of(sessions)
    assert packed.starts.tolist() == [0, 5, 10, 23, 28]
    labels = packed.batch(packed.starts)[3]
    assert labels.shape == (5, 10)
    assert (labels[:3] == 0).all() and (labels[3:] == 2).all()  # no window crosses sessions


def test_longer_windows_hold_their_rows_and_start_every_half_window():
    sessions = [inputs(23, 1, label=0), inputs(15, 2, label=2)]
    packed = Packed.of(sessions, window=8, stride=4)
    assert packed.starts.tolist() == [0, 4, 8, 12, 23, 27]
    flow, _, _, labels = packed.batch(packed.starts)
    assert labels.shape == (6, 8) and flow.shape == (6, 8, 2, 8, 12)
    assert (flow[1] == torch.from_numpy(sessions[0].flow[4:12])).all()
    assert (labels[:4] == 0).all() and (labels[4:] == 2).all()


def test_scaling_comes_from_the_training_sessions_alone():
    train, test = inputs(50, 1), inputs(50, 2)
    test = Inputs(test.session, test.flow * 10 + 5, test.imu, test.motor * 3, test.labels)
    scaling = fit_scaling([train])
    test_scaled = scaled(scaling, test)
    assert abs(test_scaled.flow.mean()) > 2  # the test session's own statistics were not used
    assert scaled(scaling, train).imu.std(axis=0) == pytest.approx(np.ones(6), abs=1e-5)
    again = Scaling.from_dict(json.loads(json.dumps(scaling.to_dict())))
    assert (scaled(again, test).motor == test_scaled.motor).all()
    trained = fit([train], [test], TrainingSettings(max_epochs=1, window=10))
    assert trained.scaling.flow_mean == scaling.flow_mean  # not the validation session's
    assert (trained.scaling.imu_std == scaling.imu_std).all()


def test_sessions_too_short_for_a_window_are_refused_not_trained_on():
    """A validation loss over no window would be 0 at every epoch, and the first kept."""
    with pytest.raises(ModelInputError, match="the validation sessions hold no window of 60"):
        fit([inputs(80, 1)], [inputs(50, 2)], TrainingSettings(max_epochs=1, window=60))
    with pytest.raises(ModelInputError, match="the training sessions hold no window of 100"):
        fit([inputs(80, 1)], [inputs(150, 2)], TrainingSettings(max_epochs=1))


def test_the_state_carries_across_a_whole_session():
    """Predicting in chunks with the state carried equals one pass over the session."""
    torch.manual_seed(0)
    net = BreathingPhaseNet((8, 12)).eval()
    session = inputs(250, 4)
    scaling = fit_scaling([session])
    chunked = session_logits(net, scaling, session)
    s = scaled(scaling, session)
    with torch.no_grad():
        logits, _ = net(*(torch.from_numpy(a)[None] for a in (s.flow, s.imu, s.motor)))
    assert chunked == pytest.approx(logits[0].numpy(), abs=1e-5)


def test_the_flow_cache_is_keyed_by_the_video_itself(release, tmp_path):
    """Two releases with the same session names (the same pseudonym key) but other frames
    must not share cached flow."""
    import shutil

    import pyarrow.parquet as pq

    from ommdb_model.flow import release_flows
    from ommdb_model.release_data import Release

    other = tmp_path / "other"
    shutil.copytree(release, other)
    video = sorted((other / "video").glob("*.parquet"))[0]
    table = pq.read_table(video)
    pq.write_table(table.take(list(range(table.num_rows))[::-1]), video)  # frames reversed
    cache = tmp_path / "cache"
    first = release_flows(Release.open(release), cache, 1)
    second = release_flows(Release.open(other), cache, 1)
    name = video.stem
    assert not np.array_equal(first[name], second[name])
    assert all(np.array_equal(first[n], second[n]) for n in first if n != name)


def test_the_report_sets_the_guesses_that_read_no_person_beside_the_model(run):
    """Cue + lag with its lag from the training sessions only, the motor's slope on the
    breathing conditions' test sessions, and the paper's three naive classifiers."""
    out, _, done = run
    folds = [line for line in done.stdout.splitlines() if line.startswith("participant fold")]
    assert all("cue + lag" in line and "weighted random" in line for line in folds if "F1" in line)
    results = json.loads((out / "results.json").read_text())
    for fold in results["fold_results"]:
        assert 0.0 < fold["cue_lag"] <= 1.0  # fake participants follow the cue, late
        assert {"always_hold", "random", "weighted_random", "motor_slope"} <= set(fold)
    assert "cue + lag" in (out / "report.md").read_text()
    assert results["summary"]["mean_cue_lag"] == pytest.approx(
        np.mean([f["cue_lag"] for f in results["fold_results"]])
    )


def test_cue_and_lag_is_fitted_on_the_training_sessions_alone():
    from ommdb_model.evaluation import person_blind

    cue = (np.arange(400) // 40 % 4).astype(int)
    three = np.array([0, 1, 2, 1])[cue]

    def session(lag: int, condition: str = "not-breathing-table") -> Inputs:
        labels = np.full(400, IGNORED)
        labels[lag:] = three[: 400 - lag]
        base = inputs(400, lag)
        return Inputs(base.session, base.flow, base.imu, base.motor, labels, three, condition)

    test = session(5)
    assert person_blind([session(5)], [test])["cue_lag"] == pytest.approx(1.0)
    assert person_blind([session(15)], [test])["cue_lag"] < 0.85  # the training lag, not 5
    blind = person_blind([session(5)], [session(5, "breathing-lap")])
    assert 0 <= blind["motor_slope"] <= 1  # a random body: scored, where the body breathes
    assert np.isnan(person_blind([session(5)], [test])["motor_slope"])


def test_the_breakdown_scores_each_condition_and_the_off_cue_frames_as_scikit_learn_does():
    """Per test condition, and on the frames whose label is not the cue at the fold's lag:
    the model's macro F1 against scikit-learn's on the same frames, picked independently."""
    from ommdb_model.evaluation import breakdown

    rng = np.random.default_rng(4)
    cue = np.array([0, 1, 2, 1])[np.arange(300) // 25 % 4]
    test, guesses = [], {}
    for k, condition in enumerate(("breathing-lap", "not-breathing-table", "breathing-lap")):
        labels = np.where(rng.random(300) < 0.3, rng.integers(0, 3, 300), np.roll(cue, 3))
        labels[:10] = IGNORED
        base = inputs(300, 10 + k)
        test.append(Inputs(base.session, base.flow, base.imu, base.motor, labels, cue, condition))
        guesses[base.session] = np.where(
            rng.random(300) < 0.7, labels.clip(0), rng.integers(0, 3, 300)
        )
    got = breakdown(test, guesses, lag=3)

    def sk(parts, mask=None):
        truth = np.concatenate([s.labels for s in parts])
        guess = np.concatenate([guesses[s.session] for s in parts])
        keep = truth != IGNORED if mask is None else mask
        return f1_score(truth[keep], guess[keep], average="macro", labels=[0, 1, 2])

    lap = [s for s in test if s.condition == "breathing-lap"]
    assert got["by_condition"]["breathing-lap"]["model"] == pytest.approx(sk(lap))
    assert got["by_condition"]["breathing-lap"]["frames"] == 2 * 290
    table = [s for s in test if s.condition == "not-breathing-table"]
    assert got["by_condition"]["not-breathing-table"]["model"] == pytest.approx(sk(table))
    assert np.isnan(got["by_condition"]["not-breathing-table"]["motor_slope"])
    truth = np.concatenate([s.labels for s in test])
    at_lag = np.concatenate([np.roll(cue, 3) for _ in test])  # the cue 3 rows later
    at_lag[np.concatenate([np.arange(300) < 3] * 3)] = IGNORED  # nothing shifted in there
    off = (truth != IGNORED) & (at_lag != IGNORED) & (truth != at_lag)
    assert got["off_cue"]["frames"] == int(off.sum()) > 100
    assert got["off_cue"]["model"] == pytest.approx(sk(test, off))
    cued = (truth != IGNORED) & (at_lag != IGNORED)
    assert got["off_cue"]["share"] == pytest.approx(off.sum() / cued.sum())


def test_the_report_breaks_the_scores_down_by_condition_and_off_the_cue(run):
    out, _, done = run
    lines = done.stdout.splitlines()
    assert sum("off-cue frames" in line for line in lines) == 3
    results = json.loads((out / "results.json").read_text())
    for fold in results["fold_results"]:
        assert sum(c["frames"] for c in fold["by_condition"].values()) == fold["frames"]
        assert fold["off_cue"]["frames"] < fold["frames"]
    assert "| off the cue (" in (out / "report.md").read_text()


def test_a_session_replayed_through_the_exported_model_matches_the_offline_evaluation(
    run, release, tmp_path
):
    """The robot's path (ommdb_estimate: JPEG by JPEG, one ONNX call a frame, with the state
    carried) against `evaluate`'s (the release's flow, the network over the session)."""
    pytest.importorskip("onnxruntime", reason="the estimate extra: pip install -e '.[estimate]'")
    from ommdb_estimate.step import PhaseEstimator, softmax
    from ommdb_model.features import raw_inputs
    from ommdb_model.model_file import load
    from ommdb_model.release_data import Release

    out, _, _ = run
    onnx_file = tmp_path / "fold-0.onnx"
    done = model("export", str(out / "fold-0" / "model.pt"), "--out", str(onnx_file))
    assert done.returncode == 0, done.stderr
    saved = load(out / "fold-0" / "model.pt")
    the_release = Release.open(release)
    estimator = PhaseEstimator(onnx_file)
    frames_compared = 0
    for entry in [s for s in the_release.sessions if s["session"] in saved.test_sessions]:
        rows, frames = the_release.rows(entry), the_release.frames(entry)
        offline = softmax(
            session_logits(saved.net, saved.scaling, raw_inputs(rows, session_flow(frames)))
        )
        estimator.reset()
        live = np.array(
            [
                estimator.estimate(jpeg, rows.imu[i], rows.motor_mm[i]).probabilities
                for i, jpeg in enumerate(frames)
            ]
        )
        assert np.abs(live - offline).max() < 1e-4
        assert (live.argmax(axis=1) == offline.argmax(axis=1)).mean() >= 0.999
        frames_compared += len(frames)
    assert frames_compared >= 150  # one 20 s session at least
