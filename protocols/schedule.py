"""The planned phases of a session: the cadence repeated for the session's duration."""

from __future__ import annotations

import math
from dataclasses import dataclass

from protocols.cadence import PHASE_ORDER, Cadence, Phase
from protocols.errors import ProtocolError

# Phases shorter than this at the end of a session are not cued: a chime that is cut off
# before anyone can react to it only confuses the participant and the annotators.
MIN_PHASE_S = 0.5


@dataclass(frozen=True)
class PlannedPhase:
    index: int
    cycle: int
    phase: Phase
    start_s: float
    duration_s: float

    @property
    def end_s(self) -> float:
        return self.start_s + self.duration_s


def build_schedule(cadence: Cadence, duration_s: float) -> list[PlannedPhase]:
    """Phases from 0 to `duration_s`; the last is cut to end exactly at `duration_s`."""
    if not math.isfinite(duration_s) or duration_s <= 0:
        raise ProtocolError(f"duration must be a positive number of seconds, got {duration_s}")
    schedule: list[PlannedPhase] = []
    start = 0.0
    index = 0
    while True:
        cycle, position = divmod(index, len(PHASE_ORDER))
        phase = PHASE_ORDER[position]
        remaining = duration_s - start
        if remaining < MIN_PHASE_S - 1e-9:
            break
        length = min(cadence.duration(phase), remaining)
        schedule.append(PlannedPhase(index, cycle, phase, round(start, 9), round(length, 9)))
        start += cadence.duration(phase)
        index += 1
    return schedule
