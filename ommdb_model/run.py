"""A training run: every fold of a plan trained on one release, each saved and reported in a
new folder as it ends, and the run's summary and Table 2 written beside them."""

from __future__ import annotations

import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path

import numpy as np
import torch

from ommdb_collect.console import say
from ommdb_model import ablation, report
from ommdb_model.errors import ModelInputError
from ommdb_model.evaluation import breakdown, fitted_lag, person_blind, predict, scores
from ommdb_model.features import Inputs, raw_inputs
from ommdb_model.flow import release_flows
from ommdb_model.folds import Fold, folds_of
from ommdb_model.model_file import SavedModel, save
from ommdb_model.release_data import Release
from ommdb_model.training import Trained, TrainingSettings, check_windows, fit


@dataclass(frozen=True)
class RunPlan:
    """What a run is asked: the fold scheme (and its first `only_folds` folds, 0 for all), how
    each fold trains, the part left out (an ablation, or ""), and the cores it may use."""

    scheme: str
    only_folds: int
    settings: TrainingSettings
    without: str
    jobs: int


def train_run(release: Release, plan: RunPlan, cache: Path, out: Path) -> dict:
    """Train, save and report every fold into `out`, made only once the inputs are known to
    hold enough windows; returns the run's record, the top level of results.json."""
    folds = folds_of(release, plan.scheme)[: plan.only_folds or None]
    torch.set_num_threads(plan.jobs)
    used = {s["session"] for f in folds for s in (*f.train, *f.validation, *f.test)}
    inputs = release_inputs(
        Release(release.folder, [s for s in release.sessions if s["session"] in used]),
        cache,
        plan.jobs,
    )
    for fold in folds:  # before `out` is made
        check_windows(
            [inputs[s["session"]] for s in fold.train],
            [inputs[s["session"]] for s in fold.validation],
            plan.settings.window,
        )
    name = release.folder.resolve().name
    out.mkdir(parents=True)
    start = time.perf_counter()
    results = _train_folds(release, name, folds, inputs, plan, out)
    every_condition = [r for r in results if not r.only]  # the mean's folds
    run = {
        "release": name,
        "folds": plan.scheme,
        "settings": plan.settings.__dict__,
        "without": plan.without,
        "threads": max(r.threads for r in results),  # a fold's
        "folds_side_by_side": min(plan.jobs, len(folds)),
        "versions": {"torch": torch.__version__, "opencv": _opencv_version()},
        "train_seconds": time.perf_counter() - start,
        "figure_session": folds[0].test[0]["session"],
        "summary": report.summary(every_condition),
        "table2": report.table2(results),
    }
    report.write(out, run, results)
    return run


def release_inputs(release: Release, cache: Path, jobs: int) -> dict[str, Inputs]:
    flows = release_flows(release, cache / "flow", jobs)
    inputs = {}
    for s in release.sessions:
        rows = release.rows(s)
        if len(rows.t) != len(flows[s["session"]]):
            raise ModelInputError(
                f"{release.video_path(s)}: {len(flows[s['session']])} frames for "
                f"{len(rows.t)} rows; run `label verify` on the release"
            )
        inputs[s["session"]] = raw_inputs(rows, flows[s["session"]])
    return inputs


def _train_fold(
    fold: Fold, inputs: dict[str, Inputs], settings: TrainingSettings, without: str = ""
) -> tuple[Trained, dict[str, np.ndarray], report.FoldResult]:
    """The model trains and is tested on the inputs `without` a part; the guesses that read
    no person keep every column."""

    def pick(part: list[dict]) -> list[Inputs]:
        return [inputs[s["session"]] for s in part]

    def seen(part: list[dict]) -> list[Inputs]:
        return [ablated(s, without) for s in pick(part)]

    trained = fit(seen(fold.train), seen(fold.validation), settings)
    test = pick(fold.test)
    guesses = {s.session: predict(trained.net, trained.scaling, s) for s in seen(fold.test)}
    lag = fitted_lag(pick(fold.train))
    result = report.FoldResult(
        fold.name,
        {"train": len(fold.train), "validation": len(fold.validation), "test": len(fold.test)},
        scores(
            np.concatenate([s.labels for s in test]),
            np.concatenate([guesses[s.session] for s in test]),
            person_blind(pick(fold.train), test),
        ),
        trained.best_epoch,
        len(trained.history),
        trained.seconds,
        breakdown(test, guesses, lag),
        fold.only,
        torch.get_num_threads(),
    )
    return trained, guesses, result


def _train_folds(
    release: Release,
    name: str,
    folds: list[Fold],
    inputs: dict[str, Inputs],
    plan: RunPlan,
    out: Path,
) -> list[report.FoldResult]:
    """With `jobs` cores, that many folds train side by side on one torch thread each: this
    small network makes poor use of a second thread. Three epochs of a fold took 19 s on 2
    threads, and two folds side by side 27 s (docs/reference-model.md, "A fresh study")."""
    side_by_side = min(plan.jobs, len(folds))
    args = [
        (release, name, fold, i, inputs, plan.settings, out, plan.without)
        for i, fold in enumerate(folds)
    ]
    if side_by_side == 1:
        return [_fold_to_disk(*a) for a in args]
    # fork: the parent has run no torch operation, so no thread pool is copied mid-use
    threads = max(1, plan.jobs // side_by_side)
    with ProcessPoolExecutor(
        side_by_side, get_context("fork"), initializer=torch.set_num_threads, initargs=(threads,)
    ) as pool:
        futures = [pool.submit(_fold_to_disk, *a) for a in args]
        try:
            return [f.result() for f in futures]
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)  # the folds not yet begun
            raise


def _fold_to_disk(
    release: Release,
    name: str,
    fold: Fold,
    i: int,
    inputs: dict[str, Inputs],
    settings: TrainingSettings,
    out: Path,
    without: str,
) -> report.FoldResult:
    """Train one fold, save it as fold-i/model.pt and print its line; the first fold also
    draws its first test session (the paper's Figure 5)."""
    say(
        f"{fold.name}: training on {len(fold.train)} sessions, validating on {len(fold.validation)}"
    )
    trained, guesses, result = _train_fold(fold, inputs, settings, without)
    names = [s["session"] for s in fold.test]
    (out / f"fold-{i}").mkdir()
    save(
        out / f"fold-{i}" / "model.pt",
        SavedModel(trained.net, trained.scaling, name, fold.name, names, without),
    )
    if i == 0:
        report.session_png(out / f"{names[0]}.png", release.rows(fold.test[0]), guesses[names[0]])
    s = result.scores
    say(
        f"{fold.name}: {len(names)} test sessions, {s.frames} frames: macro F1 "
        f"{s.macro_f1:.3f} (cue + lag {s.cue_lag:.3f}, motor slope {s.motor_slope:.3f}, "
        f"always hold {s.always_hold:.3f}, random {s.random:.3f}, weighted random "
        f"{s.weighted_random:.3f}); best epoch {result.best_epoch} of "
        f"{result.epochs}, {result.seconds:.0f} s"
    )
    off = result.breakdown["off_cue"]
    say(
        f"{fold.name}: off-cue frames {off['frames']} ({off['share']:.1%} of the cued): macro F1 "
        f"{off['model']:.3f} (cue + lag 0 by definition, weighted random "
        f"{off['weighted_random']:.3f})"
    )
    for condition, c in result.breakdown["by_condition"].items():
        say(
            f"{fold.name}: {condition}: macro F1 {c['model']:.3f} (cue + lag {c['cue_lag']:.3f}, "
            f"motor slope {c['motor_slope']:.3f}, weighted random {c['weighted_random']:.3f})"
        )
    return result


def ablated(session: Inputs, part: str) -> Inputs:
    return ablation.without(session, part) if part else session


def _opencv_version() -> str:
    import cv2

    return cv2.__version__
