"""The guesses that read no person, one module for the segmenter bench, the card and the
model: each checked against a brute-force or an independent reference."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.metrics import f1_score

from ommdb_label.baselines import (
    agreement,
    cue_lag,
    fit_lag,
    macro_f1,
    motor_slope,
    naive,
    shifted,
)
from ommdb_label.release.card import BlindInput, person_blind


def cycle(n: int, phase_s: float = 4.0, period_s: float = 0.1) -> np.ndarray:
    return (np.arange(n) * period_s // phase_s % 4).astype(int)


def brute_force_lag(sessions, lags) -> int:
    best, best_hits = None, -1
    for k in lags:
        hits = 0
        for truth, cue in sessions:
            moved = [cue[i - k] if 0 <= i - k < len(cue) else -1 for i in range(len(cue))]
            hits += sum(1 for t, g in zip(truth, moved, strict=True) if t >= 0 and t == g)
        if hits > best_hits:
            best, best_hits = k, hits
    return best


@pytest.mark.parametrize("seed", range(3))
def test_the_fitted_lag_is_the_brute_force_one(seed):
    rng = np.random.default_rng(seed)
    cue = cycle(300)
    sessions = []
    for _ in range(3):
        truth = shifted(cue, int(rng.integers(2, 9)))
        truth[rng.random(len(truth)) < 0.2] = -1  # unlabeled frames do not count
        sessions.append((truth, cue))
    lags = range(-5, 15)
    assert fit_lag(sessions, lags) == brute_force_lag(sessions, lags)


def test_cue_lag_fits_each_group_on_the_others_only():
    """Participant a follows 3 rows late, b 9 rows late: a's guess uses b's lag and b's a's,
    so a guess never reads its own person."""
    cue = cycle(400)
    sessions = [(shifted(cue, 3), cue), (shifted(cue, 9), cue)]
    guess_a, guess_b = cue_lag(sessions, ["a", "b"], range(0, 15))
    assert np.array_equal(guess_a, shifted(cue, 9))
    assert np.array_equal(guess_b, shifted(cue, 3))
    (alone,) = cue_lag(sessions[:1], ["a"], range(0, 15))  # one group: fitted on itself
    assert np.array_equal(alone, shifted(cue, 3))


def test_motor_slope_reads_the_bodys_breathing():
    """A body that rises over 4 s, holds, falls over 4 s, holds: inhale, top hold, exhale,
    bottom hold, wrong only within the smoothing at each turn."""
    t = np.arange(0, 64, 0.1)
    phase = (t // 4 % 4).astype(int)
    u = (t % 4) / 4
    mm = np.select([phase == 0, phase == 1, phase == 2], [17 * u, 17.0, 17 * (1 - u)], 0.0)
    guess = motor_slope(mm, 0.1)
    assert agreement(phase, guess) > 0.95
    still = motor_slope(np.full(100, 3.0), 0.1)
    assert set(still.tolist()) == {3}  # a still body is a bottom hold throughout


def test_agreement_leaves_out_what_either_does_not_label():
    truth = np.array([0, 1, -1, 2, -2])
    guess = np.array([0, 2, 1, -1, 2])
    assert agreement(truth, guess) == 0.5
    assert np.isnan(agreement(np.array([-1]), np.array([0])))


@pytest.mark.parametrize("seed", range(3))
def test_naive_classifiers_agree_with_scikit_learn(seed):
    rng = np.random.default_rng(seed)
    truth = rng.choice(3, 400, p=[0.3, 0.4, 0.3])
    scores = naive(np.concatenate([truth, [-1, -2]]), seed=seed + 100)  # not truth's draws
    ones = np.ones_like(truth)
    assert scores["always_hold"] == pytest.approx(
        f1_score(truth, ones, average="macro", labels=[0, 1, 2], zero_division=0)
    )
    assert macro_f1(truth, ones) == pytest.approx(scores["always_hold"])
    assert 0.25 < scores["random"] < 0.4 and 0.25 < scores["weighted_random"] < 0.4


def test_the_card_fits_cue_and_lag_on_the_other_folds_and_counts_rows_on_the_cue():
    cue = cycle(600)
    late = [shifted(cue, 4), shifted(cue, 6)]  # fold 0 follows 0.4 s late, fold 1 0.6 s
    sessions = [
        BlindInput(p4, np.where(p4 >= 0, np.array([0, 1, 2, 1])[p4], p4), cue, np.zeros(600), c)
        for p4, c in zip(late, ("not-breathing-table", "breathing-lap"), strict=True)
    ]
    blind = person_blind(sessions, ["0", "1"])
    # each fold is guessed 0.2 s off: 2 rows in every 40-row phase are wrong
    assert blind["on_cue_share"] == pytest.approx(1 - 2 / 40, abs=0.01)
    assert 0.9 < blind["cue_lag"] < 1.0
    assert blind["motor_slope"] < 0.5  # a still body reads as a hold throughout
