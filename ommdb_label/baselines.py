"""Guesses that read no person, to tell which figures do: the pre-annotations' agreement
(bench/bench_segmenter.py), the release card's baselines and the reference model's report all
come from here, so each claim is measured against the same yardsticks.

- cue + lag: the cued phase, later by the lag fitted on the training sessions only (the other
  participants' or folds'), since a participant's own best lag is read from their belt;
- motor slope: the robot body's motion read as breathing (rising: inhale, falling: exhale,
  still: the hold after it); it means something only where the body breathes;
- the paper's naive classifiers (5.1): always hold, random, and random weighted by the class
  distribution (0.15, 0.34 and 0.33 on its data).

Everything works on phase codes on a regular grid: 0.. for phases, negative for frames not
scored (-1 unlabeled or not cued, -2 deviance). Pure numpy, so the model can use it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

UNLABELED = -1
HOLD3 = 1  # the 3-class code of a hold
INHALE4, TOP_HOLD4, EXHALE4, BOTTOM_HOLD4 = range(4)
MOTOR_SMOOTHING_S = 0.5
MOTOR_STILL_MM_S = 0.5  # the body moves 17 mm over 3-5 s: 3-6 mm/s; this is still
NAIVE_RUNS = 10  # the paper averages its random classifiers over 10 draws
RELEASE_ROW_S = 0.1  # the release's grid (DESIGN.md 8)
# cue + lag's search on that grid: from 1 s early to 2 s late, in rows
RELEASE_LAGS = range(round(-1.0 / RELEASE_ROW_S), round(2.0 / RELEASE_ROW_S) + 1)


def macro_f1(truth: np.ndarray, guess: np.ndarray, classes: int = 3) -> float:
    scores = []
    for c in range(classes):
        tp = np.sum((guess == c) & (truth == c))
        fp = np.sum((guess == c) & (truth != c))
        fn = np.sum((guess != c) & (truth == c))
        scores.append(0.0 if tp == 0 else 2 * tp / (2 * tp + fp + fn))
    return float(np.mean(scores))


def agreement(truth: np.ndarray, guess: np.ndarray) -> float:
    """Share of the frames both label on which they agree; nan where none are."""
    both = (truth >= 0) & (guess >= 0)
    return float(np.mean(truth[both] == guess[both])) if both.any() else float("nan")


def shifted(codes: np.ndarray, samples: int) -> np.ndarray:
    """`codes` later by `samples` (earlier if negative), unlabelled where nothing shifts in."""
    out = np.full_like(codes, UNLABELED)
    if samples >= 0:
        out[samples:] = codes[: len(codes) - samples]
    else:
        out[:samples] = codes[-samples:]
    return out


def fit_lag(sessions: Sequence[tuple[np.ndarray, np.ndarray]], lags: range) -> int:
    """The lag (samples) by which the cue agrees best with the truth over all of
    `sessions` (truth, cue) together; 0 when there are none."""
    if not sessions or not len(lags):
        return 0

    def pooled(k: int) -> float:
        hits = sum(int(np.sum((t >= 0) & (t == shifted(c, k)))) for t, c in sessions)
        return hits / max(1, sum(int(np.sum(t >= 0)) for t, _ in sessions))

    return max(lags, key=pooled)


def cue_lag(
    sessions: Sequence[tuple[np.ndarray, np.ndarray]], groups: Sequence[str], lags: range
) -> list[np.ndarray]:
    """Each session's cue shifted by the lag fitted on the sessions of the other groups
    (participants or folds): a lag fitted on a session's own truth would read its person.
    With one group, the lag is fitted on all sessions."""
    lag_of: dict[str, int] = {}
    for group in set(groups):
        training = [s for s, g in zip(sessions, groups, strict=True) if g != group]
        lag_of[group] = fit_lag(training or list(sessions), lags)
    return [shifted(cue, lag_of[g]) for (_, cue), g in zip(sessions, groups, strict=True)]


def motor_slope(motor_mm: np.ndarray, period_s: float) -> np.ndarray:
    """4-phase codes from the body's motion: rising inhale, falling exhale, a hold while it
    is still (top after rising, bottom after falling)."""
    window = max(1, round(MOTOR_SMOOTHING_S / period_s) | 1)
    kernel = np.ones(window) / window
    smooth = np.convolve(np.pad(motor_mm, window // 2, mode="edge"), kernel, mode="valid")
    slope = np.gradient(smooth, period_s) if len(smooth) > 1 else np.zeros(len(smooth))
    codes = np.full(len(slope), BOTTOM_HOLD4)
    last = BOTTOM_HOLD4
    for i, v in enumerate(slope):
        if v > MOTOR_STILL_MM_S:
            last = codes[i] = INHALE4
        elif v < -MOTOR_STILL_MM_S:
            last = codes[i] = EXHALE4
        else:
            codes[i] = TOP_HOLD4 if last == INHALE4 else BOTTOM_HOLD4
    return codes


def naive(truth: np.ndarray, classes: int = 3, seed: int = 0) -> dict[str, float]:
    """Macro F1 of always hold, random, and random weighted by the class distribution, on
    the scored frames of `truth` (3-class codes)."""
    labeled = truth[truth >= 0]
    if len(labeled) == 0:
        return {"always_hold": 0.0, "random": 0.0, "weighted_random": 0.0}
    shares = np.bincount(labeled, minlength=classes) / len(labeled)

    def drawn(p: np.ndarray | None) -> float:
        rng = np.random.default_rng(seed)  # each classifier its own draws, repeatable
        guesses = (rng.choice(classes, len(labeled), p=p) for _ in range(NAIVE_RUNS))
        return float(np.mean([macro_f1(labeled, g, classes) for g in guesses]))

    return {
        "always_hold": macro_f1(labeled, np.full(len(labeled), HOLD3), classes),
        "random": drawn(None),
        "weighted_random": drawn(shares),
    }
