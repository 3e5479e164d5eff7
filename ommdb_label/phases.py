"""The label set shared by Label Studio, cleaning, agreement and the release (DESIGN.md 7)."""

from __future__ import annotations

from dataclasses import dataclass

from ommdb_collect.log.vocabulary import NO_CUE, PHASES
from ommdb_collect.log.vocabulary import PHASES3 as PHASES3  # the 3-class names, here too

DEVIANCE = "deviance"
STUDIO_LABELS: dict[str, str] = {  # Label Studio value -> phase name
    "Inhale": "inhale",
    "Top Hold": "top-hold",
    "Exhale": "exhale",
    "Bottom Hold": "bottom-hold",
    "Deviance": DEVIANCE,
}
STUDIO_NAMES = {phase: label for label, phase in STUDIO_LABELS.items()}
PHASES4 = list(PHASES)  # codes 0..3 in this order
PHASE3 = {"inhale": "inhale", "top-hold": "hold", "exhale": "exhale", "bottom-hold": "hold"}
UNLABELED = NO_CUE  # -1: no phase (no label, or no cue)
DEVIANT = -2


@dataclass(frozen=True)
class Region:
    start_s: float
    end_s: float
    label: str  # a phase name or "deviance"

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s


def next_phase(phase: str) -> str:
    return PHASES4[(PHASES4.index(phase) + 1) % len(PHASES4)]
