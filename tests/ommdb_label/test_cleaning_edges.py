"""Edges of cleaning annotations that the other tests left open: each test names, in a comment, the
changed line of ommdb_label/cleaning.py it catches (mutation testing, docs/mutation-testing.md).
The clean cycle's deviance check is in test_cleaning.py."""

from ommdb_label.cleaning import clean
from ommdb_label.phases import Region
from tests.ommdb_label.test_cleaning import kinds, region


def test_other_results_of_the_task_are_neither_regions_nor_issues():
    # cleaning.py:39 `== "timeserieslabels"` -> `<=` / `>=`: "choices" sorts before it and
    # "videorectangle" after it; either would come back as a malformed region
    c = clean(
        [
            {"type": "choices", "value": {"choices": ["usable"]}},
            {"type": "videorectangle", "value": {"sequence": []}},
            region(0, 4, "Inhale"),
        ]
    )
    assert c.regions == [Region(0, 4, "inhale")]
    assert c.issues == []


def test_a_region_without_a_start_is_left_out_for_a_person():
    # cleaning.py:63 the issue's `fixed` False -> True: nothing was fixed, it was left out
    c = clean([region(None, 4, "Inhale"), region(4, 8, "Top Hold")])
    assert c.regions == [Region(4, 8, "top-hold")]
    assert kinds(c) == [("missing-end", False)]


def test_no_label_or_two_labels_are_unknown_labels():
    # cleaning.py:67 `len(labels) == 1` -> `<= 1` (no label: IndexError) / `>= 1` (two labels:
    # the first silently taken)
    no_label = region(0, 4, "Inhale")
    no_label["value"]["timeserieslabels"] = []
    two = region(4, 8, "Top Hold")
    two["value"]["timeserieslabels"] = ["Top Hold", "Exhale"]
    c = clean([no_label, two, region(8, 12, "Exhale")])
    assert c.regions == [Region(8, 12, "exhale")]
    assert kinds(c) == [("unknown-label", False), ("unknown-label", False)]


def test_a_last_region_without_an_end_leaves_the_ones_listed_after_it():
    # cleaning.py:91 `continue` -> `break`: results come in drawing order, not time order
    c = clean([region(8, None, "Exhale"), region(0, 4, "Inhale"), region(4, 8, "Top Hold")])
    assert c.regions == [Region(0, 4, "inhale"), Region(4, 8, "top-hold")]
    assert kinds(c) == [("missing-end", False)]


def test_the_overlap_is_reported_with_its_length():
    # cleaning.py:157 `min(ends) - max(starts)` -> `+` / `*`
    c = clean([region(0, 4.5, "Inhale"), region(4, 8, "Top Hold")])
    assert c.issues[0].message == "inhale and top-hold overlap by 0.50 s at 4.00 s; top-hold kept"


def test_a_deviance_covering_a_gap_with_room_to_spare_keeps_it_open_and_no_other_gap():
    # cleaning.py:179 the deviance test `a <= prev.end_s and r.start_s <= b`: `a ==`, `a >=`,
    # `r.start_s ==`, `r.start_s >=` (a deviance wider than the gap) and `or` (any deviance
    # keeping every later gap open)
    c = clean(
        [
            region(0, 4, "Inhale"),
            region(3.5, 6.5, "Deviance"),
            region(6, 8, "Top Hold"),
            region(8, 11, "Exhale"),
            region(14, 16, "Inhale"),
        ]
    )
    assert c.regions == [
        Region(0, 4, "inhale"),
        Region(6, 8, "top-hold"),
        Region(8, 11, "exhale"),
        Region(11, 14, "bottom-hold"),
        Region(14, 16, "inhale"),
    ]
    assert kinds(c) == [("large-gap", True)]


def test_a_gap_of_exactly_the_small_gap_limit_is_closed():
    # cleaning.py:183 `gap <= SMALL_GAP_S` -> `<` (docs/labeling-guide.md: "gap up to 0.3 s")
    c = clean([region(0, 0.2, "Inhale"), region(0.5, 4, "Top Hold")])
    assert c.regions == [Region(0, 0.5, "inhale"), Region(0.5, 4, "top-hold")]
    assert kinds(c) == [("small-gap", True)]


def test_gaps_after_the_second_region_extend_or_split_the_region_before_them():
    # cleaning.py:184 and :198 `filled[-1]` -> `filled[0]` (`filled[not 1]`, `filled[-0]`)
    small = clean([region(0, 4, "Inhale"), region(4, 8, "Top Hold"), region(8.2, 12, "Exhale")])
    assert small.regions == [
        Region(0, 4, "inhale"),
        Region(4, 8.2, "top-hold"),
        Region(8.2, 12, "exhale"),
    ]
    split = clean([region(0, 4, "Inhale"), region(4, 8, "Top Hold"), region(9, 12, "Exhale")])
    assert split.regions == [
        Region(0, 4, "inhale"),
        Region(4, 8.5, "top-hold"),
        Region(8.5, 12, "exhale"),
    ]


def test_a_large_gap_before_a_phase_that_skips_one_is_filled_not_split():
    # cleaning.py:196 `implied == r.label` -> `>=`: "top-hold" >= "exhale"
    c = clean([region(0, 4, "Inhale"), region(6, 10, "Exhale")])
    assert c.regions == [
        Region(0, 4, "inhale"),
        Region(4, 6, "top-hold"),
        Region(6, 10, "exhale"),
    ]
    assert kinds(c) == [("large-gap", True)]


def test_a_split_gap_is_reported_fixed_and_the_regions_after_it_are_kept():
    # cleaning.py:206 the split's `fixed` True -> False; :209 `continue` -> `break`
    c = clean([region(0, 4, "Inhale"), region(5, 8, "Top Hold"), region(8, 12, "Exhale")])
    assert c.regions == [
        Region(0, 4.5, "inhale"),
        Region(4.5, 8, "top-hold"),
        Region(8, 12, "exhale"),
    ]
    assert kinds(c) == [("large-gap", True)]


def test_phases_either_side_of_a_deviance_are_neither_merged_nor_checked_for_order():
    # cleaning.py:226 and :235 `abs(...) < 1e-9` -> `!=` / `< 1.000000001`: only touching
    # regions are merged, or checked for order
    same = clean([region(0, 4, "Inhale"), region(4, 4.5, "Deviance"), region(4.5, 8, "Inhale")])
    assert same.regions == [Region(0, 4, "inhale"), Region(4.5, 8, "inhale")]
    assert same.issues == []
    skipped = clean([region(0, 4, "Inhale"), region(4, 4.5, "Deviance"), region(4.5, 8, "Exhale")])
    assert skipped.regions == [Region(0, 4, "inhale"), Region(4.5, 8, "exhale")]
    assert skipped.issues == []
