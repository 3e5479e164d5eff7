"""`python -m ommdb_model`: train the reference model on a release's folds and report it
beside the naive baselines; score a saved fold again (docs/reference-model.md)."""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Annotated

import numpy as np
import torch
import typer

from ommdb_collect.console import err, new_app, run_app, say
from ommdb_estimate.features import Scaling
from ommdb_model.ablation import PARTS, shifted_flow, swapped_flow
from ommdb_model.errors import ModelInputError
from ommdb_model.evaluation import condition_f1, predict, predict_windows, scores
from ommdb_model.features import Inputs
from ommdb_model.folds import folds_of
from ommdb_model.model_file import SavedModel, load
from ommdb_model.network import BreathingPhaseNet
from ommdb_model.release_data import Release
from ommdb_model.run import RunPlan, ablated, release_inputs, train_run
from ommdb_model.training import TrainingSettings
from ommdb_model.windows import TRAINING_WINDOW, WINDOW

Predictor = Callable[[BreathingPhaseNet, Scaling, Inputs], np.ndarray]
app = new_app("The paper's breathing-phase model, trained on a release as a reference.")
CORES = os.cpu_count() or 1
DEFAULT_CACHE = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "ommdb_model"
CacheOpt = Annotated[
    Path, typer.Option("--cache", help="where computed optical flow is kept, by video file hash")
]
JobsOpt = Annotated[
    int, typer.Option("--jobs", min=1, help="processes computing flow; torch threads")
]
TrainJobsOpt = Annotated[
    int,
    typer.Option(
        "--jobs", min=1, help="processes computing flow; folds trained side by side, a thread each"
    ),
]


@app.command()
def train(
    release: Annotated[Path, typer.Argument(help="a release folder (ommdb-X.Y.Z)")],
    folds: Annotated[
        str, typer.Option(help="participant (5 folds), or condition (the paper's Table 2)")
    ],
    out: Annotated[Path, typer.Option(help="a new folder for the models and the report")] = Path(
        "model-run"
    ),
    cache: CacheOpt = DEFAULT_CACHE,
    max_epochs: Annotated[int, typer.Option(min=1, help="epochs at most per fold")] = 60,
    learning_rate: Annotated[float, typer.Option(help="AdamW's; the paper used 1e-4")] = 1e-3,
    patience: Annotated[int, typer.Option(min=1, help="epochs without a better val. loss")] = 8,
    only_folds: Annotated[int, typer.Option(min=0, help="the first N folds only (0: all)")] = 0,
    jobs: TrainJobsOpt = CORES,
    seed: Annotated[int, typer.Option(help="seed of weights and window order")] = 0,
    without: Annotated[
        str, typer.Option(help="an ablation: train and test without camera, or imu-motor")
    ] = "",
    window: Annotated[
        int, typer.Option(min=2, help="rows (10 Hz) a training window holds; the paper's 10")
    ] = TRAINING_WINDOW,
    batch_rows: Annotated[
        int, typer.Option(min=1, help="rows a training step learns from, rounded to whole windows")
    ] = TrainingSettings.batch_rows,
) -> None:
    """Train and test each fold; print per-fold macro F1 beside the naive baselines."""
    if out.exists():
        raise ModelInputError(f"--out {out}: exists; give a new folder (a run never overwrites)")
    if without and without not in PARTS:
        raise ModelInputError(f"--without {without}: use {' or '.join(PARTS)}")
    settings = TrainingSettings(
        learning_rate=learning_rate,
        max_epochs=max_epochs,
        patience=patience,
        seed=seed,
        window=window,
        batch_rows=batch_rows,
    )
    plan = RunPlan(
        scheme=folds, only_folds=only_folds, settings=settings, without=without, jobs=jobs
    )
    run = train_run(Release.open(release), plan, cache, out)
    total = run["summary"]
    _say_table2(run["table2"])
    say(
        f"mean macro F1 {total['mean_macro_f1']:.3f} over {total['folds_in_mean']} fold(s); "
        f"best naive baseline {total['best_naive_baseline']:.3f} "
        f"({total['ratio_to_best_naive']:.2f}x); {run['train_seconds']:.0f} s of training; "
        f"report in {out / 'report.md'}"
    )


def _say_table2(rows: list[dict]) -> None:
    for row in rows:
        same = (
            f"same {row['same']:.3f}, all {row['all']:.3f}, delta {row['delta']:+.3f}"
            if not np.isnan(row["same"])
            else f"no model of its own (the split has no session of it to train, validate "
            f"or test on), all {row['all']:.3f}"
        )
        say(f"table 2: {row['condition']}: {same} (cue + lag {row['cue_lag']:.3f})")


@app.command()
def evaluate(
    model: Annotated[Path, typer.Argument(help="a fold's model.pt from `train`")],
    release: Annotated[Path, typer.Argument(help="the release it was trained on")],
    cache: CacheOpt = DEFAULT_CACHE,
    jobs: JobsOpt = CORES,
    shift_flow: Annotated[
        str, typer.Option(help="also score with the flow this many rows late, e.g. 1,3,10")
    ] = "",
    swap_camera: Annotated[
        bool, typer.Option(help="also score with another session's flow of the same condition")
    ] = False,
    windows: Annotated[
        bool, typer.Option(help="also score the paper's 1 s windows, each from a zero state")
    ] = False,
    split: Annotated[
        str, typer.Option(help="test, or validation: the sessions to choose settings on")
    ] = "test",
) -> None:
    """Score a saved fold again on its test (or validation) sessions, and the same sessions
    with the camera late or swapped (ablation.py)."""
    shifts = _rows_list(shift_flow)
    torch.set_num_threads(jobs)
    saved = load(model)
    the_release = Release.open(release)
    names = _split_sessions(the_release, saved, split)
    known = {s["session"] for s in the_release.sessions}
    missing = [s for s in names if s not in known]
    if missing:
        raise ModelInputError(
            f"{release}: has no video session {missing[0]} of {model}'s {split} sessions; "
            "give the release the model was trained on"
        )
    inputs = _test_inputs(the_release, saved, names, swap_camera, cache, jobs)
    test = [inputs[s] for s in names]
    variants = [("", test, predict)]
    variants += [
        (f"flow {k} row{'s' * (k > 1)} late", [shifted_flow(i, k) for i in test], predict)
        for k in shifts
    ]
    if swap_camera:
        variants.append(("camera swapped", swapped_flow(test, list(inputs.values())), predict))
    if windows:
        variants.append((f"{WINDOW}-row windows from a zero state", test, predict_windows))
    for name, sessions, guess in variants:
        _say_scores(saved, name, sessions, guess, split)


def _split_sessions(release: Release, saved: SavedModel, split: str) -> list[str]:
    """The fold's test sessions (saved with it), or its validation sessions (the fold named
    again from the release's splits)."""
    if split == "test":
        return saved.test_sessions
    if split != "validation":
        raise ModelInputError(f"--split {split}: use test or validation")
    scheme = "condition" if saved.fold.startswith("condition split") else "participant"
    fold = next((f for f in folds_of(release, scheme) if f.name == saved.fold), None)
    if fold is None:
        raise ModelInputError(
            f"{release.folder}: has no {saved.fold}; give the release the model was trained on"
        )
    return [s["session"] for s in fold.validation]


def _test_inputs(
    release: Release, saved: SavedModel, names: list[str], partners: bool, cache: Path, jobs: int
) -> dict[str, Inputs]:
    """The sessions `names`, and with `partners` every session of their conditions (to swap
    cameras with), taken out as the fold was trained."""
    conditions = {s["condition"] for s in release.sessions if s["session"] in names}
    wanted = [
        s
        for s in release.sessions
        if s["session"] in names or (partners and s["condition"] in conditions)
    ]
    inputs = release_inputs(Release(release.folder, wanted), cache, jobs)
    return {k: ablated(v, saved.without) for k, v in inputs.items()}


def _say_scores(
    saved: SavedModel, name: str, sessions: list[Inputs], guess: Predictor, split: str
) -> None:
    guesses = {i.session: guess(saved.net, saved.scaling, i) for i in sessions}
    s = scores(
        np.concatenate([i.labels for i in sessions]),
        np.concatenate([guesses[i.session] for i in sessions]),
    )
    per_condition = ", ".join(f"{c} {f1:.3f}" for c, f1 in condition_f1(sessions, guesses).items())
    say(
        f"{saved.fold}{': ' + name if name else ''}: {len(sessions)} {split} sessions, "
        f"{s.frames} frames: macro F1 {s.macro_f1:.3f} ({per_condition})"
    )


def _rows_list(text: str) -> list[int]:
    try:
        rows = [int(k) for k in text.split(",") if k.strip()]
    except ValueError:
        rows = [0]
    if any(k < 1 for k in rows):
        raise ModelInputError(f"--shift-flow {text}: give whole rows of 1 or more, e.g. 1,3,10")
    return rows


@app.command()
def export(
    model: Annotated[Path, typer.Argument(help="a fold's model.pt from `train`")],
    out: Annotated[Path, typer.Option(help="a new .onnx file")] = Path("model.onnx"),
) -> None:
    """Write the fold as ONNX, one frame a call with the LSTM state carried, for the robot."""
    from ommdb_model.export import export_onnx  # onnx loads only for this command

    saved = load(model)
    if saved.without:
        raise ModelInputError(
            f"{model}: an ablation, trained without the {saved.without}; export a full model"
        )
    export_onnx(saved, out)
    say(f"{out}: {saved.fold} of {saved.release}, one frame a call; scaling and flow inside")


def main() -> None:
    sys.exit(run_app(app, err, (ModelInputError,)))
