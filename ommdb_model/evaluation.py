"""Evaluation as the paper does it (4.4, 5): each test session run frame by frame from its
start, the LSTM's state carried across the whole session, and the scores taken over all the
test sessions' labeled frames together."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ommdb_estimate.features import Scaling
from ommdb_label.baselines import (
    RELEASE_LAGS,
    RELEASE_ROW_S,
    fit_lag,
    macro_f1,
    motor_slope,
    naive,
    shifted,
)
from ommdb_model.features import CUE_TO_THREE, IGNORED, Inputs, scaled
from ommdb_model.network import CLASSES, BreathingPhaseNet
from ommdb_model.windows import WINDOW

CHUNK = 100  # frames per step through the session; the state carries between steps


def session_logits(
    net: BreathingPhaseNet,
    scaling: Scaling,
    session: Inputs,
    chunk: int = CHUNK,
    carry_state: bool = True,
) -> np.ndarray:
    """(n, 3): the network's output at every frame, run from the session's start `chunk`
    frames a step; without `carry_state`, every chunk starts from a zero state."""
    s = scaled(scaling, session)
    flow, imu, motor = (torch.from_numpy(a)[None] for a in (s.flow, s.imu, s.motor))
    state, out = None, []
    with torch.no_grad():
        for i in range(0, flow.shape[1], chunk):
            end = i + chunk
            logits, state = net(flow[:, i:end], imu[:, i:end], motor[:, i:end], state)
            out.append(logits[0].numpy())
            state = state if carry_state else None
    return np.concatenate(out)


def predict(net: BreathingPhaseNet, scaling: Scaling, session: Inputs) -> np.ndarray:
    return session_logits(net, scaling, session).argmax(axis=1)


def window_logits(
    net: BreathingPhaseNet, scaling: Scaling, session: Inputs, window: int = WINDOW
) -> np.ndarray:
    """Each frame's output from its `window` of frames (the paper's 1 s training windows),
    every window from a zero state; the paper's test carries the state."""
    return session_logits(net, scaling, session, window, carry_state=False)


def predict_windows(net: BreathingPhaseNet, scaling: Scaling, session: Inputs) -> np.ndarray:
    return window_logits(net, scaling, session).argmax(axis=1)


@dataclass(frozen=True)
class Scores:
    macro_f1: float
    per_class_f1: list[float]  # inhale, hold, exhale
    confusion: np.ndarray  # rows truth, columns prediction
    always_hold: float
    random: float
    weighted_random: float
    frames: int
    cue_lag: float = float("nan")  # the cue shifted by the lag fitted on the training sessions
    motor_slope: float = float("nan")  # the body's motion, on the breathing conditions' frames


def scores(truth: np.ndarray, guess: np.ndarray, blind: dict[str, float] | None = None) -> Scores:
    """The model's scores beside the naive ones, and `blind`: the guesses that read no person
    (`person_blind`)."""
    keep = truth != IGNORED
    truth, guess = truth[keep], guess[keep]
    confusion = np.zeros((CLASSES, CLASSES), np.int64)
    np.add.at(confusion, (truth, guess), 1)
    made, meant = confusion.sum(axis=0), confusion.sum(axis=1)
    per_class = [
        float(2 * confusion[c, c] / (made[c] + meant[c])) if confusion[c, c] else 0.0
        for c in range(CLASSES)
    ]
    baselines = naive(truth)
    return Scores(
        macro_f1(truth, guess),
        per_class,
        confusion,
        baselines["always_hold"],
        baselines["random"],
        baselines["weighted_random"],
        int(keep.sum()),
        **(blind or {}),
    )


def fitted_lag(train: list[Inputs]) -> int:
    """The cue's lag (rows) that agrees best with the labels of the training sessions."""
    return fit_lag([(s.labels, s.cue) for s in train if s.cue is not None], RELEASE_LAGS)


def person_blind(train: list[Inputs], test: list[Inputs]) -> dict[str, float]:
    """Macro F1 on `test` of cue + lag, its lag fitted on `train` alone, and of the motor's
    slope on the sessions where the body breathes (nan where none does)."""
    return _blind(test, fitted_lag(train))


def _blind(test: list[Inputs], lag: int) -> dict[str, float]:
    out = {"cue_lag": float("nan"), "motor_slope": float("nan")}
    scored = [s for s in test if s.cue is not None]
    if scored:
        truth = np.concatenate([s.labels for s in scored])
        guess = np.concatenate([shifted(s.cue, lag) for s in scored])
        out["cue_lag"] = _f1(truth, guess)
    breathing = [s for s in test if s.condition.startswith("breathing-")]
    if breathing:
        truth = np.concatenate([s.labels for s in breathing])
        guess = np.concatenate(
            [CUE_TO_THREE[motor_slope(s.motor[:, 0], RELEASE_ROW_S)] for s in breathing]
        )
        out["motor_slope"] = _f1(truth, guess)
    return out


def breakdown(test: list[Inputs], guesses: dict[str, np.ndarray], lag: int) -> dict:
    """The model beside the guesses that read no person, per test condition, and on the
    off-cue frames: those whose label is not the cue shifted by the fold's lag. There cue +
    lag is wrong by definition, so only a model that reads the person scores."""
    by_condition = {}
    for condition in sorted({s.condition for s in test}):
        part = [s for s in test if s.condition == condition]
        got = scores(
            np.concatenate([s.labels for s in part]),
            np.concatenate([guesses[s.session] for s in part]),
            _blind(part, lag),
        )
        by_condition[condition] = {
            "frames": got.frames,
            "model": got.macro_f1,
            **{k: getattr(got, k) for k in BLIND_KEYS},
        }
    return {"by_condition": by_condition, "off_cue": _off_cue(test, guesses, lag)}


def condition_f1(test: list[Inputs], guesses: dict[str, np.ndarray]) -> dict[str, float]:
    """The model's macro F1 on each test condition's frames together."""
    return {
        c: _f1(
            np.concatenate([s.labels for s in test if s.condition == c]),
            np.concatenate([guesses[s.session] for s in test if s.condition == c]),
        )
        for c in sorted({s.condition for s in test})
    }


BLIND_KEYS = ("cue_lag", "motor_slope", "weighted_random", "always_hold", "random")


def _off_cue(test: list[Inputs], guesses: dict[str, np.ndarray], lag: int) -> dict:
    truth, guess, cued = [], [], 0
    for s in test:
        if s.cue is None:
            continue
        cue = shifted(s.cue, lag)
        scored = (s.labels != IGNORED) & (cue != IGNORED)
        off = scored & (s.labels != cue)
        truth.append(s.labels[off])
        guess.append(guesses[s.session][off])
        cued += int(scored.sum())
    truth_all = np.concatenate(truth) if truth else np.zeros(0, int)
    if not len(truth_all):
        nan = float("nan")
        return {"frames": 0, "share": 0.0, "model": nan, "cue_lag": nan, "weighted_random": nan}
    return {
        "frames": len(truth_all),
        "share": len(truth_all) / cued,
        "model": macro_f1(truth_all, np.concatenate(guess)),
        "cue_lag": 0.0,  # by definition
        "weighted_random": naive(truth_all)["weighted_random"],
    }


def _f1(truth: np.ndarray, guess: np.ndarray) -> float:
    keep = truth != IGNORED
    return macro_f1(truth[keep], guess[keep])
