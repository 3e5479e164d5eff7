"""The fake participant's true phases, as the fake rig wrote them into its log: the reference
for the segmenter's accuracy and for the simulated annotators."""

from __future__ import annotations

from ommdb_collect.log.session import Session
from ommdb_label.phases import DEVIANCE, Region


def true_regions(session: Session) -> list[Region]:
    """Phases (and deviance) in seconds from the session's origin; empty for a real rig."""
    regions: list[Region] = []
    for p in session.truth or []:
        start, end = (float(x) for x in session.seconds([p["start_ns"], p["end_ns"]]))
        regions.append(Region(start, end, p["phase"]))
        if p["deviant"]:
            regions.append(Region(start, end, DEVIANCE))
    return regions
