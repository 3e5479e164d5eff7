"""Breathing phases and the three OMMDB cadences (paper 3.2.1, DESIGN.md 3)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

from protocols.errors import ProtocolError


class Phase(StrEnum):
    INHALE = "inhale"
    TOP_HOLD = "top-hold"
    EXHALE = "exhale"
    BOTTOM_HOLD = "bottom-hold"

    @property
    def is_hold(self) -> bool:
        return self in (Phase.TOP_HOLD, Phase.BOTTOM_HOLD)


PHASE_ORDER = (Phase.INHALE, Phase.TOP_HOLD, Phase.EXHALE, Phase.BOTTOM_HOLD)
DEFAULT_BRIEF_HOLD_S = 1.0


@dataclass(frozen=True)
class Cadence:
    """Phase durations in seconds, in the order inhale, top hold, exhale, bottom hold."""

    name: str
    inhale_s: float
    top_hold_s: float
    exhale_s: float
    bottom_hold_s: float

    def duration(self, phase: Phase) -> float:
        return {
            Phase.INHALE: self.inhale_s,
            Phase.TOP_HOLD: self.top_hold_s,
            Phase.EXHALE: self.exhale_s,
            Phase.BOTTOM_HOLD: self.bottom_hold_s,
        }[phase]

    @property
    def cycle_s(self) -> float:
        return self.inhale_s + self.top_hold_s + self.exhale_s + self.bottom_hold_s

    def as_dict(self) -> dict[str, float]:
        return {phase.value: self.duration(phase) for phase in PHASE_ORDER}


CADENCE_NAMES = ("323", "4444", "535")


def parse_cadence(value: str, brief_hold_s: float = DEFAULT_BRIEF_HOLD_S) -> Cadence:
    """The cadence named `value`; the 'pause briefly' of 323 and 535 lasts `brief_hold_s`."""
    if not (math.isfinite(brief_hold_s) and 0 < brief_hold_s <= 10):
        raise ProtocolError(
            f"--brief-hold must be more than 0 and at most 10 s, got {brief_hold_s}"
        )
    cadences = {
        "323": Cadence("323", 3.0, 2.0, 3.0, brief_hold_s),
        "4444": Cadence("4444", 4.0, 4.0, 4.0, 4.0),
        "535": Cadence("535", 5.0, 3.0, 5.0, brief_hold_s),
    }
    try:
        return cadences[value]
    except KeyError:
        raise ProtocolError(
            f"unknown cadence {value!r}; valid: {', '.join(CADENCE_NAMES)}"
        ) from None
