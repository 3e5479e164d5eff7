import pytest

from ommdb_label.cleaning import clean
from ommdb_label.phases import Region


def region(start, end, label, **extra):
    value = {"start": start, "end": end, "timeserieslabels": [label], **extra}
    return {"id": f"{label}{start}", "type": "timeserieslabels", "value": value}


def kinds(cleaned):
    return [(i.kind, i.fixed) for i in cleaned.issues]


def test_a_clean_cycle_passes_untouched():
    c = clean(
        [
            region(0, 4, "Inhale"),
            region(4, 8, "Top Hold"),
            region(8, 12, "Exhale"),
            region(12, 16, "Bottom Hold"),
        ]
    )
    assert c.issues == []
    assert [r.label for r in c.regions] == ["inhale", "top-hold", "exhale", "bottom-hold"]
    # cleaning.py:132 `r.label == DEVIANCE` -> `<=`: "bottom-hold" < "deviance" would be
    # copied into the deviance list (and kept out of agreement and training labels)
    assert c.deviance == []


def test_overlap_goes_to_the_later_region():
    c = clean([region(0, 4.5, "Inhale"), region(4, 8, "Top Hold")])
    assert c.regions == [Region(0, 4, "inhale"), Region(4, 8, "top-hold")]
    assert kinds(c) == [("overlap", True)]


def test_a_region_inside_another_splits_it_and_is_reported_out_of_order():
    c = clean([region(0, 8, "Top Hold"), region(3, 4, "Exhale")])
    assert c.regions == [Region(0, 3, "top-hold"), Region(3, 4, "exhale"), Region(4, 8, "top-hold")]
    assert ("overlap", True) in kinds(c) and ("out-of-order", False) in kinds(c)


def test_small_gaps_close_and_large_ones_fill_with_the_implied_phase():
    c = clean(
        [
            region(0, 4, "Inhale"),
            region(4.2, 8, "Top Hold"),
            region(8, 11.9, "Exhale"),
            region(14, 18, "Inhale"),
        ]
    )
    assert c.regions[0] == Region(0, 4.2, "inhale")
    assert Region(11.9, 14, "bottom-hold") in c.regions
    assert kinds(c) == [("small-gap", True), ("large-gap", True)]


def test_a_large_gap_between_consecutive_phases_is_split():
    c = clean([region(0, 4, "Inhale"), region(5, 8, "Top Hold")])
    assert c.regions == [Region(0, 4.5, "inhale"), Region(4.5, 8, "top-hold")]


def test_out_of_order_phases_are_kept_and_reported():
    c = clean([region(0, 4, "Inhale"), region(4, 8, "Exhale")])
    assert [r.label for r in c.regions] == ["inhale", "exhale"]
    assert kinds(c) == [("out-of-order", False)]
    assert "expected top-hold" in c.issues[0].message and c.issues[0].time_s == 4


def test_unknown_labels_are_reported_not_dropped_silently():
    c = clean([region(0, 4, "Inhale"), region(4, 8, "Holding")])
    assert c.regions == [Region(0, 4, "inhale")]
    assert kinds(c) == [("unknown-label", False)]
    assert "'Holding'" in c.issues[0].message and "valid: Inhale" in c.issues[0].message


def test_missing_end_ends_at_the_next_region_or_is_left_out():
    c = clean([region(0, None, "Inhale"), region(4, 8, "Top Hold"), region(8, None, "Exhale")])
    assert c.regions == [Region(0, 4, "inhale"), Region(4, 8, "top-hold")]
    assert kinds(c) == [("missing-end", True), ("missing-end", False)]


def test_point_and_reversed_regions():
    c = clean(
        [region(3, 3, "Inhale"), region(2, 2.5, "Exhale", instant=True), region(8, 4, "Top Hold")]
    )
    assert c.regions == [Region(4, 8, "top-hold")]
    assert sorted(kinds(c)) == [("point", False), ("point", False), ("reversed", True)]


def test_deviance_is_kept_apart_and_its_gap_is_not_filled():
    c = clean([region(0, 4, "Inhale"), region(4, 6, "Deviance"), region(6, 8, "Top Hold")])
    assert c.deviance == [Region(4, 6, "deviance")]
    assert c.regions == [Region(0, 4, "inhale"), Region(6, 8, "top-hold")]
    assert c.issues == []


@pytest.mark.parametrize(
    "bad", [{"type": "choices", "value": {}}, {"type": "timeserieslabels", "value": {}}]
)
def test_non_region_results(bad):
    c = clean([bad, region(0, 4, "Inhale")])
    assert c.regions == [Region(0, 4, "inhale")]


def test_three_stacked_regions_leave_no_overlap():
    c = clean([region(0, 10, "Inhale"), region(2, 4, "Top Hold"), region(3, 5, "Exhale")])
    assert c.regions == [
        Region(0, 2, "inhale"),
        Region(2, 3, "top-hold"),
        Region(3, 5, "exhale"),
        Region(5, 10, "inhale"),
    ]
    assert all(a.end_s <= b.start_s for a, b in zip(c.regions, c.regions[1:], strict=False))


def test_a_region_sharing_its_start_with_a_longer_one_is_kept():
    c = clean([region(0, 8, "Top Hold"), region(0, 3, "Inhale")])
    assert {r.label for r in c.regions} == {"top-hold", "inhale"}
    assert sum(r.duration_s for r in c.regions) == 8
    assert ("overlap", True) in kinds(c)


def test_identical_regions_collapse_to_one():
    c = clean([region(0, 4, "Inhale"), region(0, 4, "Inhale")])
    assert c.regions == [Region(0, 4, "inhale")]


@pytest.mark.parametrize(
    "bad",
    [
        {"type": "timeserieslabels", "value": None},
        {
            "type": "timeserieslabels",
            "value": {"start": "abc", "end": 2, "timeserieslabels": ["Inhale"]},
        },
        {
            "type": "timeserieslabels",
            "value": {"start": 1, "end": 2, "timeserieslabels": [["Inhale"]]},
        },
    ],
)
def test_malformed_regions_are_reported_not_crashed_on(bad):
    c = clean([bad, region(4, 8, "Top Hold")])
    assert c.regions == [Region(4, 8, "top-hold")]
    assert len(c.issues) == 1 and not c.issues[0].fixed
