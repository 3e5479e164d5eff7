"""The four robot ego-motion conditions of OMMDB (paper 3.2.1)."""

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


CONDITIONS: dict[str, Condition] = {
    c.name: c
    for c in (
        Condition("not-breathing-table", False, Placement.TABLE, "RNB Table"),
        Condition("not-breathing-lap", False, Placement.LAP, "RNB Lap"),
        Condition("breathing-table", True, Placement.TABLE, "RB Table"),
        Condition("breathing-lap", True, Placement.LAP, "RB Lap"),
    )
}


def parse_condition(value: str) -> Condition:
    try:
        return CONDITIONS[value]
    except KeyError:
        raise ProtocolError(
            f"unknown condition {value!r}; valid: {', '.join(CONDITIONS)}"
        ) from None
