"""Evaluation as the paper does it (4.4, 5): each test session run frame by frame from its
start, the LSTM's state carried across the whole session, and the scores taken over all the
test sessions' labeled frames together."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ommdb_label.release.card import macro_f1, naive_baselines
from ommdb_model.features import IGNORED, Inputs, Scaling
from ommdb_model.network import CLASSES, BreathingPhaseNet

CHUNK = 100  # frames per step through the session; the state carries between steps


def session_logits(net: BreathingPhaseNet, scaling: Scaling, session: Inputs) -> np.ndarray:
    """(n, 3): the network's output at every frame, run from the session's start."""
    s = scaling.apply(session)
    flow, imu, motor = (torch.from_numpy(a)[None] for a in (s.flow, s.imu, s.motor))
    state, out = None, []
    with torch.no_grad():
        for i in range(0, flow.shape[1], CHUNK):
            end = i + CHUNK
            logits, state = net(flow[:, i:end], imu[:, i:end], motor[:, i:end], state)
            out.append(logits[0].numpy())
    return np.concatenate(out)


def predict(net: BreathingPhaseNet, scaling: Scaling, session: Inputs) -> np.ndarray:
    return session_logits(net, scaling, session).argmax(axis=1)


@dataclass(frozen=True)
class Scores:
    macro_f1: float
    per_class_f1: list[float]  # inhale, hold, exhale
    confusion: np.ndarray  # rows truth, columns prediction
    always_hold: float
    random_by_distribution: float
    frames: int


def scores(truth: np.ndarray, guess: np.ndarray) -> Scores:
    keep = truth != IGNORED
    truth, guess = truth[keep], guess[keep]
    confusion = np.zeros((CLASSES, CLASSES), np.int64)
    np.add.at(confusion, (truth, guess), 1)
    made, meant = confusion.sum(axis=0), confusion.sum(axis=1)
    per_class = [
        float(2 * confusion[c, c] / (made[c] + meant[c])) if confusion[c, c] else 0.0
        for c in range(CLASSES)
    ]
    baselines = naive_baselines(truth)
    return Scores(
        macro_f1(truth, guess),
        per_class,
        confusion,
        baselines["always_hold"],
        baselines["random_by_distribution"],
        int(keep.sum()),
    )
