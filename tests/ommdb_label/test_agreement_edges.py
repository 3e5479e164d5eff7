"""Edges of agreement and Cohen's kappa that the other tests left open: each test names, in a
comment, the changed line of ommdb_label/agreement.py it catches (mutation testing,
docs/mutation-testing.md)."""

import numpy as np
import pytest
from sklearn.metrics import cohen_kappa_score, confusion_matrix

from ommdb_collect.log.layout import SessionId
from ommdb_collect.log.session import load_session
from ommdb_label.agreement import (
    MEASURES,
    cohen_kappa,
    discretise,
    pair_agreement,
    study_agreement,
    to_three,
)
from ommdb_label.cleaning import Cleaned
from ommdb_label.label_store import write_labels
from ommdb_label.phases import DEVIANT, Region
from tests.conftest import record_fake


def test_deviance_wins_over_every_phase_whatever_order_the_regions_come_in():
    # agreement.py:22, the sort key `r.label == DEVIANCE` -> `<`, `<=`, `>=`: the sort is
    # stable, so deviance listed *first* is painted over unless the key puts it last
    t = np.arange(0, 16, 0.05)
    deviance = [Region(s, s + 1, "deviance") for s in (1, 5, 9, 13)]
    phases = [
        Region(0, 4, "inhale"),
        Region(4, 8, "top-hold"),
        Region(8, 12, "exhale"),
        Region(12, 16, "bottom-hold"),
    ]
    codes = discretise(t, deviance + phases)
    inside = np.zeros(len(t), dtype=bool)
    for d in deviance:
        inside |= (t >= d.start_s) & (t < d.end_s)
    assert inside.sum() == 80
    assert (codes[inside] == DEVIANT).all()
    assert np.array_equal(codes[~inside], discretise(t, phases)[~inside])


def test_kappa_of_raters_who_never_agree_is_zero_like_scikit_learn():
    # agreement.py:44 `expected == 1` -> `expected == 0`: no shared class is kappa 0, not NaN
    # (a NaN would be skipped by the study mean and raise it)
    a, b = np.zeros(50, dtype=int), np.ones(50, dtype=int)
    assert cohen_kappa(a, b, 4) == pytest.approx(cohen_kappa_score(a, b)) == 0.0


def test_pair_agreement_leaves_out_what_either_left_unlabeled_and_counts_both_ways():
    # agreement.py:71 `a >= 0` / `b >= 0` -> `>= -1` (unlabeled compared; index -1 of the
    # confusion is its last row), :78/:80 the percent comparisons, :80 `if both.any()`,
    # :82 `confusion(a4, b4, 4)` -> 5 classes
    t = np.arange(0, 16, 0.05)
    a = [Region(0, 4, "inhale"), Region(4, 8, "top-hold"), Region(8, 15, "exhale")]  # 15-16 none
    b = [  # 0-2 none
        Region(2, 4, "exhale"),
        Region(4, 6, "inhale"),
        Region(6, 8, "bottom-hold"),
        Region(8, 10, "top-hold"),
        Region(10, 16, "exhale"),
    ]
    p = pair_agreement("s", ("x", "y"), t, a, b)
    da, db = discretise(t, a), discretise(t, b)
    both = (da >= 0) & (db >= 0)
    assert p.samples == both.sum() == 260  # 2 s to 15 s
    assert p.percent4 == pytest.approx(np.mean(da[both] == db[both])) == pytest.approx(100 / 260)
    three_a, three_b = to_three(da[both]), to_three(db[both])
    assert p.percent3 == pytest.approx(np.mean(three_a == three_b)) == pytest.approx(140 / 260)
    assert p.confusion4 == confusion_matrix(da[both], db[both], labels=range(4)).tolist()
    assert p.kappa4 == pytest.approx(cohen_kappa_score(da[both], db[both]))
    assert p.kappa3 == pytest.approx(cohen_kappa_score(three_a, three_b))


CYCLE = [
    Region(0, 3, "inhale"),
    Region(3, 5, "top-hold"),
    Region(5, 8, "exhale"),
    Region(8, 10, "bottom-hold"),
]
SHIFTED = [
    Region(0, 4, "inhale"),
    Region(4, 5, "top-hold"),
    Region(5, 7, "exhale"),
    Region(7, 10, "bottom-hold"),
]
DEVIANCE = [Region(6, 7, "deviance")]
ALL_INHALE = [Region(0, 10, "inhale")]


@pytest.fixture(scope="module")
def labeled(tmp_path_factory):
    """Three sessions: labeled by a and b (b marks deviance), by a only, and by a, b and c."""
    data = tmp_path_factory.mktemp("agreement") / "data"
    names = []
    for person in ("601", "602", "603"):
        record_fake(data, person, "breathing-table", "323", "--duration", "10")
        names.append(f"{person}_breathing-table_323")
    two, one, three = names
    write_labels(data, two, "a@lab", 1, Cleaned(CYCLE))
    write_labels(data, two, "b@lab", 2, Cleaned(SHIFTED, DEVIANCE))
    write_labels(data, one, "a@lab", 3, Cleaned(CYCLE))
    write_labels(data, three, "a@lab", 4, Cleaned(CYCLE))
    write_labels(data, three, "b@lab", 5, Cleaned(SHIFTED))
    write_labels(data, three, "c@lab", 6, Cleaned(ALL_INHALE))
    return data, names


def test_study_agreement_pairs_the_first_two_annotators_of_each_double_labeled_session(labeled):
    # agreement.py:106 `labels[0], labels[1]`, :120-:124 which sessions count, :89 @dataclass,
    # :93/:98 @property, :100 the confusion summed over sessions (axis=0)
    data, (two, _one, three) = labeled
    study = study_agreement(data)
    assert [p.session for p in study.pairs] == [two, three]  # the single-labeled one is left out
    assert [p.annotators for p in study.pairs] == [("a@lab", "b@lab")] * 2  # c is third
    for p, second in zip(study.pairs, (SHIFTED + DEVIANCE, SHIFTED), strict=True):
        session = load_session(data, SessionId.parse(p.session))
        t = session.seconds(session.stream("belt").times_ns)
        assert p == pair_agreement(p.session, p.annotators, t, CYCLE, second)
    assert study.pairs[0].samples < study.pairs[1].samples  # b's deviance is not compared
    assert study.mean == {
        k: pytest.approx(np.mean([getattr(p, k) for p in study.pairs])) for k in MEASURES
    }
    summed = np.array(study.pairs[0].confusion4) + np.array(study.pairs[1].confusion4)
    assert study.confusion4.tolist() == summed.tolist()
