"""The four robot ego-motion conditions of OMMDB (paper 3.2.1), and the companion extension,
in which the body breathes with the live estimate of the person's phase instead of the cue
(DESIGN.md 3; outside the study's plan)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from protocols.errors import ProtocolError


class Placement(StrEnum):
    TABLE = "table"
    LAP = "lap"


@dataclass(frozen=True)
class Condition:
    name: str
    robot_breathing: bool
    placement: Placement
    paper_name: str
    follows_person: bool = False  # the body follows the live estimate, not the cadence


CONDITIONS: dict[str, Condition] = {
    c.name: c
    for c in (
        Condition("not-breathing-table", False, Placement.TABLE, "RNB Table"),
        Condition("not-breathing-lap", False, Placement.LAP, "RNB Lap"),
        Condition("breathing-table", True, Placement.TABLE, "RB Table"),
        Condition("breathing-lap", True, Placement.LAP, "RB Lap"),
    )
}
EXTENSIONS: dict[str, Condition] = {
    c.name: c
    for c in (
        Condition("companion-lap", True, Placement.LAP, "extension", follows_person=True),
        Condition("companion-table", True, Placement.TABLE, "extension", follows_person=True),
    )
}


def parse_condition(value: str) -> Condition:
    try:
        return (CONDITIONS | EXTENSIONS)[value]
    except KeyError:
        raise ProtocolError(
            f"unknown condition {value!r}; valid: {', '.join(CONDITIONS | EXTENSIONS)}"
        ) from None
