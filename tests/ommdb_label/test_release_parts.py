import re
from collections import Counter

import numpy as np
import pytest

from ommdb_label.release.pseudonyms import age_band, pseudonym
from ommdb_label.release.splits import SessionRow, condition_folds, participant_folds

KEY = b"0123456789abcdef0123456789abcdef"
CONDITIONS = ["not-breathing-table", "not-breathing-lap", "breathing-table", "breathing-lap"]


def test_pseudonyms_are_keyed_stable_and_reveal_nothing():
    assert pseudonym("101", KEY) == pseudonym("101", KEY)
    assert pseudonym("101", KEY) != pseudonym("102", KEY)
    assert pseudonym("101", KEY) != pseudonym("101", KEY[::-1])
    assert re.fullmatch(r"P[0-9a-f]{8}", pseudonym("101", KEY))
    assert len({pseudonym(str(i), KEY) for i in range(1000)}) == 1000
    with pytest.raises(ValueError, match="at least 32 characters"):
        pseudonym("101", b"short")


@pytest.mark.parametrize(
    ("age", "band"),
    [
        (18, "18-20"),
        (20, "18-20"),
        (21, "21-23"),
        (28, "27-29"),
        (None, "unknown"),
        (float("nan"), "unknown"),
    ],
)
def test_age_bands(age, band):
    assert age_band(age) == band


def paper_like_rows(seed=0):
    """47 participants, 280 sessions, some sessions lost (paper 3.3-3.4)."""
    rng = np.random.default_rng(seed)
    rows = []
    for p in range(47):
        for c in CONDITIONS:
            for k in ("323", "4444", "535"):
                if rng.random() < 0.5 * 280 / (47 * 12) + 0.5:
                    rows.append(SessionRow(f"{p}_{c}_{k}", f"P{p:03d}", c))
    return rows


def test_five_participant_disjoint_folds_balanced_by_condition():
    rows = paper_like_rows()
    folds = participant_folds(rows, k=5, seed=1)
    assert set(folds.values()) == set(range(5))
    assert set(folds) == {r.participant for r in rows}  # every participant in exactly one fold
    per_fold = {
        f: Counter(r.condition for r in rows if folds[r.participant] == f) for f in range(5)
    }
    for c in CONDITIONS:
        counts = [per_fold[f][c] for f in range(5)]
        assert max(counts) - min(counts) <= 4, (c, counts)
    people = Counter(folds.values())
    assert max(people.values()) - min(people.values()) <= 2
    assert participant_folds(rows, k=5, seed=1) == folds


def test_condition_folds_hold_out_20_and_10_percent_per_condition():
    rows = paper_like_rows()
    split = condition_folds(rows, seed=2)
    assert set(split) == {r.session for r in rows}
    for c in CONDITIONS:
        mine = [split[r.session] for r in rows if r.condition == c]
        share = Counter(mine)
        assert share["test"] == round(0.2 * len(mine)) and share["validation"] == round(
            0.1 * len(mine)
        )


def test_the_primary_annotator_is_configurable():
    from ommdb_label.label_store import AnnotatorLabels
    from ommdb_label.release.build import primary_first

    a, b = (AnnotatorLabels("s", name, 1, [], [], []) for name in ("alice@lab", "bob@lab"))
    assert [x.annotator for x in primary_first([b, a], [])] == ["alice@lab", "bob@lab"]
    assert [x.annotator for x in primary_first([a, b], ["bob@lab"])] == ["bob@lab", "alice@lab"]
    assert [x.annotator for x in primary_first([a], ["bob@lab"])] == ["alice@lab"]
