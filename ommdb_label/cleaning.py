"""Validate and clean one annotator's regions for one session (DESIGN.md 7).

Label Studio accepts any label and any geometry, so imported regions are checked: unknown
labels, missing ends, point and reversed regions, overlaps, gaps (small ones closed, large
ones filled with the phase the cycle implies) and out-of-order phases. Deviance is kept apart.
Every change and every region left out is an Issue: nothing is dropped silently.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Any

from ommdb_label.phases import DEVIANCE, PHASES4, STUDIO_LABELS, Region, next_phase

SMALL_GAP_S = 0.3


@dataclass(frozen=True)
class Issue:
    # unknown-label, missing-end, point, reversed, overlap, small-gap, large-gap, out-of-order
    kind: str
    time_s: float
    message: str
    fixed: bool  # True: cleaned automatically; False: left out or left as it is, for a person


@dataclass
class Cleaned:
    regions: list[Region] = field(default_factory=list)  # phases only, ordered, no overlaps
    deviance: list[Region] = field(default_factory=list)
    issues: list[Issue] = field(default_factory=list)


def parse_regions(result: list[dict[str, Any]], out: Cleaned) -> list[Region]:
    """Label Studio `timeserieslabels` results to Regions; bad ones become issues."""
    regions = []
    raw = [r for r in result if r.get("type") == "timeserieslabels"]
    starts = sorted(
        float(r["value"]["start"])
        for r in raw
        if isinstance(r.get("value"), dict)
        and _numbers(r["value"].get("start"))
        and r["value"].get("start") is not None
    )
    for r in raw:
        value = r.get("value")
        if not isinstance(value, dict) or not _numbers(value.get("start"), value.get("end")):
            out.issues.append(
                Issue(
                    "malformed",
                    0.0,
                    f"region {r.get('id')} has no usable start and end ({value!r}); left out",
                    False,
                )
            )
            continue
        labels = value.get("timeserieslabels") or []
        start, end = value.get("start"), value.get("end")
        if start is None:
            out.issues.append(
                Issue("missing-end", 0.0, f"region {r.get('id')} has no start; left out", False)
            )
            continue
        start = float(start)
        known = isinstance(labels, list) and len(labels) == 1 and isinstance(labels[0], str)
        if not known or labels[0] not in STUDIO_LABELS:
            out.issues.append(
                Issue(
                    "unknown-label",
                    start,
                    f"unknown label {labels!r} at {start:.2f} s; "
                    f"valid: {', '.join(STUDIO_LABELS)}; left out",
                    False,
                )
            )
            continue
        label = STUDIO_LABELS[labels[0]]
        if end is None:
            later = [s for s in starts if s > start]
            if not later:
                out.issues.append(
                    Issue(
                        "missing-end",
                        start,
                        f"{label} at {start:.2f} s has no end and nothing follows; left out",
                        False,
                    )
                )
                continue
            end = later[0]
            out.issues.append(
                Issue(
                    "missing-end",
                    start,
                    f"{label} at {start:.2f} s had no end; ended at the next region ({end:.2f} s)",
                    True,
                )
            )
        end = float(end)
        if end == start or value.get("instant"):
            out.issues.append(
                Issue("point", start, f"point {label} at {start:.2f} s; left out", False)
            )
            continue
        if end < start:
            start, end = end, start
            out.issues.append(
                Issue(
                    "reversed",
                    start,
                    f"{label} {end:.2f}-{start:.2f} s was reversed; swapped",
                    True,
                )
            )
        regions.append(Region(start, end, label))
    return regions


def _numbers(*values: Any) -> bool:
    """None (a missing end) or a real number; anything else is malformed."""
    return all(
        v is None or (isinstance(v, int | float) and not isinstance(v, bool) and v == v)
        for v in values
    )


def clean(result: list[dict[str, Any]]) -> Cleaned:
    out = Cleaned()
    regions = parse_regions(result, out)
    out.deviance = sorted((r for r in regions if r.label == DEVIANCE), key=lambda r: r.start_s)
    phases = sorted((r for r in regions if r.label != DEVIANCE), key=lambda r: (r.start_s, r.end_s))
    phases = _resolve_overlaps(phases, out)
    phases = _fill_gaps(phases, out)
    out.regions = _merge_same(phases)
    _check_order(out.regions, out)
    return out


def _resolve_overlaps(phases: list[Region], out: Cleaned) -> list[Region]:
    """Cut the timeline at every boundary; each piece goes to the latest-starting region that
    covers it (the later drawing wins), so no overlap survives, however many regions stack."""
    cuts = sorted({t for r in phases for t in (r.start_s, r.end_s)})
    pieces: list[Region] = []
    reported: set[tuple[int, int]] = set()
    for a, b in itertools.pairwise(cuts):
        covering = [i for i, r in enumerate(phases) if r.start_s <= a and b <= r.end_s]
        if not covering:
            continue
        # the latest start wins; of two with one start, the shorter (drawn inside the other)
        winner = max(covering, key=lambda i: (phases[i].start_s, -phases[i].end_s, i))
        for loser in covering:
            if loser != winner and (loser, winner) not in reported:
                reported.add((loser, winner))
                lose, win = phases[loser], phases[winner]
                overlap = min(lose.end_s, win.end_s) - max(lose.start_s, win.start_s)
                out.issues.append(
                    Issue(
                        "overlap",
                        max(lose.start_s, win.start_s),
                        f"{lose.label} and {win.label} overlap by {overlap:.2f} s "
                        f"at {max(lose.start_s, win.start_s):.2f} s; {win.label} kept",
                        True,
                    )
                )
        pieces.append(Region(a, b, phases[winner].label))
    return _merge_same(pieces)


def _fill_gaps(phases: list[Region], out: Cleaned) -> list[Region]:
    if not phases:
        return phases
    filled = [phases[0]]
    deviant = [(d.start_s, d.end_s) for d in out.deviance]
    for r in phases[1:]:
        prev = filled[-1]
        gap = r.start_s - prev.end_s
        if gap <= 1e-9 or any(a <= prev.end_s and r.start_s <= b for a, b in deviant):
            filled.append(r)  # contiguous, or the gap is deviance
            continue
        at = prev.end_s
        if gap <= SMALL_GAP_S:
            filled[-1] = Region(prev.start_s, r.start_s, prev.label)
            out.issues.append(
                Issue(
                    "small-gap",
                    at,
                    f"gap of {gap:.2f} s after {prev.label} at {at:.2f} s closed",
                    True,
                )
            )
            filled.append(r)
            continue
        implied = next_phase(prev.label)
        if implied == r.label:  # nothing missing between them: split the gap
            middle = (prev.end_s + r.start_s) / 2
            filled[-1] = Region(prev.start_s, middle, prev.label)
            filled.append(Region(middle, r.end_s, r.label))
            out.issues.append(
                Issue(
                    "large-gap",
                    at,
                    f"gap of {gap:.2f} s between {prev.label} and {r.label} "
                    f"at {at:.2f} s split between them",
                    True,
                )
            )
            continue
        filled.append(Region(prev.end_s, r.start_s, implied))
        out.issues.append(
            Issue(
                "large-gap",
                at,
                f"gap of {gap:.2f} s at {at:.2f} s filled with {implied}, as the cycle implies",
                True,
            )
        )
        filled.append(r)
    return filled


def _merge_same(phases: list[Region]) -> list[Region]:
    merged: list[Region] = []
    for r in phases:
        if merged and merged[-1].label == r.label and abs(merged[-1].end_s - r.start_s) < 1e-9:
            merged[-1] = Region(merged[-1].start_s, r.end_s, r.label)
        else:
            merged.append(r)
    return merged


def _check_order(phases: list[Region], out: Cleaned) -> None:
    for prev, r in itertools.pairwise(phases):
        if r.label != next_phase(prev.label) and abs(r.start_s - prev.end_s) < 1e-9:
            out.issues.append(
                Issue(
                    "out-of-order",
                    r.start_s,
                    f"{prev.label} then {r.label} at {r.start_s:.2f} s; "
                    f"expected {next_phase(prev.label)}; kept for review",
                    False,
                )
            )


__all__ = ["PHASES4", "SMALL_GAP_S", "Cleaned", "Issue", "clean"]
