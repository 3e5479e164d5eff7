import numpy as np
import pytest
from sklearn.metrics import cohen_kappa_score, confusion_matrix

from ommdb_label.agreement import cohen_kappa, confusion, discretise, pair_agreement, to_three
from ommdb_label.phases import DEVIANT, UNLABELED, Region


@pytest.mark.parametrize("seed", range(5))
def test_kappa_equals_scikit_learn(seed):
    rng = np.random.default_rng(seed)
    a = rng.integers(0, 4, 500)
    b = np.where(rng.random(500) < 0.8, a, rng.integers(0, 4, 500))
    assert cohen_kappa(a, b, 4) == pytest.approx(cohen_kappa_score(a, b))
    assert np.array_equal(confusion(a, b, 4), confusion_matrix(a, b, labels=range(4)))


def test_discretise_on_the_sample_grid():
    t = np.arange(0, 10, 0.05)
    regions = [Region(0, 4, "inhale"), Region(4, 8, "top-hold"), Region(6, 7, "deviance")]
    codes = discretise(t, regions)
    assert (codes[t < 4] == 0).all() and (codes[(t >= 4) & (t < 6)] == 1).all()
    assert (codes[(t >= 6) & (t < 7)] == DEVIANT).all()
    assert (codes[t >= 8] == UNLABELED).all()
    assert list(to_three(np.array([0, 1, 2, 3, -1, -2]))) == [0, 1, 2, 1, -1, -2]


def test_pair_agreement_compares_only_samples_both_labeled():
    t = np.arange(0, 16, 0.05)
    a = [
        Region(0, 4, "inhale"),
        Region(4, 8, "top-hold"),
        Region(8, 12, "exhale"),
        Region(12, 16, "bottom-hold"),
    ]
    b = [
        Region(0, 4.5, "inhale"),
        Region(4.5, 8, "top-hold"),
        Region(8, 12, "exhale"),
        Region(12, 14, "bottom-hold"),
        Region(14, 16, "deviance"),
    ]
    p = pair_agreement("s", ("x", "y"), t, a, b)
    da, db = discretise(t, a), discretise(t, b)
    both = (da >= 0) & (db >= 0)
    assert p.samples == both.sum() == 280
    assert p.percent4 == pytest.approx(np.mean(da[both] == db[both]))
    assert p.kappa4 == pytest.approx(cohen_kappa_score(da[both], db[both]))
    assert p.kappa3 == pytest.approx(cohen_kappa_score(to_three(da[both]), to_three(db[both])))


def test_kappa_of_a_single_class_is_undefined_like_scikit_learn():
    a = np.zeros(50, dtype=int)
    assert np.isnan(cohen_kappa(a, a, 4))
    assert np.isnan(cohen_kappa(np.array([], dtype=int), np.array([], dtype=int), 4))
