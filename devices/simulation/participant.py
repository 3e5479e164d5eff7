"""A simulated participant who follows breathing instructions the way people do: late by a
personal reaction time, to a personal depth, with timing that varies from breath to breath,
and now and then not at all (a cough, a swallow). Some depart from the cue for stretches of the
session, in the ways of `departures.py`: their own pace, skipped holds, a lost count.

The participant knows nothing of cadences: it is told to reach a chest level (0 = emptied,
1 = full) by the end of each instruction, and it keeps the segments it actually breathed, so
tests and the pre-annotation benchmark can compare labels with the truth.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from devices.clock import NS_PER_S
from devices.simulation.departures import (
    STYLES,
    Departures,
    Step,
    cued_phases,
    in_order,
    restructure,
    timing_offsets,
)

RESTING_LEVEL = 0.25
RESTING_AMPLITUDE = 0.07
TOP_LEAK = -0.02  # over a hold with full lungs
BOTTOM_CREEP = 0.01  # over a hold with emptied lungs


@dataclass(frozen=True)
class Instruction:
    start_s: float
    duration_s: float
    level: float


@dataclass(frozen=True)
class Segment:
    start_s: float
    end_s: float
    level_from: float
    level_to: float
    deviant: bool = False
    phase: str = "resting"  # inhale, top-hold, exhale, bottom-hold, or resting after the end


@dataclass(frozen=True)
class TruePhase:
    start_ns: int
    end_ns: int
    phase: str  # inhale, top-hold, exhale or bottom-hold
    deviant: bool


@dataclass(frozen=True)
class ParticipantTraits:
    lag_s: float = 0.4
    depth: float = 0.9
    jitter_s: float = 0.15
    deviance_rate: float = 0.03
    resting_rate_hz: float = 0.25
    depth_sd: float = 0.04  # breath-to-breath spread of the depth
    shallow_rate: float = 0.0  # share of breaths taken at under half the usual depth
    departures: Departures = field(default_factory=Departures)  # off the cue: departures.py

    @classmethod
    def sample(
        cls,
        rng: np.random.Generator,
        follows_cue: float = 1.0,
        styles: Sequence[str] = STYLES,
    ) -> ParticipantTraits:
        """A person; with probability 1 - `follows_cue`, one who departs from the cue in one
        or two of `styles`. The departures draw from a child of `rng`, which leaves `rng`
        where it was: a person who follows keeps the traits they had before departures
        existed, and so does whatever the caller draws from `rng` next."""
        traits = cls(
            lag_s=float(rng.uniform(0.2, 0.7)),
            depth=float(rng.uniform(0.7, 1.0)),
            jitter_s=float(rng.uniform(0.05, 0.25)),
            deviance_rate=float(rng.uniform(0.0, 0.06)),
            resting_rate_hz=float(rng.uniform(0.2, 0.3)),
        )
        if follows_cue >= 1.0:
            return traits
        child = rng.spawn(1)[0]
        if child.random() < follows_cue:
            return traits
        return replace(traits, departures=Departures.sample(child, styles))

    def harder(self, rng: np.random.Generator) -> ParticipantTraits:
        """The same person breathing as people new to paced breathing do: transitions well
        early or late, uneven and shallow breaths, more coughs and lost counts."""
        return replace(
            self,
            jitter_s=float(rng.uniform(0.2, 0.4)),
            deviance_rate=float(rng.uniform(0.05, 0.12)),
            depth_sd=0.12,
            shallow_rate=float(rng.uniform(0.05, 0.2)),
        )


def _ease(u: float) -> float:
    return 0.5 - 0.5 * math.cos(math.pi * min(max(u, 0.0), 1.0))


class SimulatedParticipant:
    def __init__(self, traits: ParticipantTraits, seed: int) -> None:
        self.traits = traits
        self.seed = seed
        self._t0_ns: int | None = None
        self._segments: list[Segment] = []
        self._starts: list[float] = []

    @property
    def segments(self) -> list[Segment]:
        return list(self._segments)

    def begin(self, t0_ns: int, instructions: Sequence[Instruction]) -> None:
        """Start following `instructions`, timed from realtime `t0_ns`."""
        segments = self._plan(instructions)
        self._starts = [s.start_s for s in segments]
        self._segments = segments
        self._t0_ns = t0_ns

    def _plan(self, instructions: Sequence[Instruction]) -> list[Segment]:
        rng = np.random.default_rng(self.seed)
        tr = self.traits
        phases = cued_phases([i.level for i in instructions])
        cued = [Step(p, ins.start_s) for p, ins in zip(phases, instructions, strict=True)]
        offsets = timing_offsets(cued, tr.departures, tr.lag_s)
        steps = [
            Step(step.phase, max(0.0, step.start_s + tr.lag_s + off + rng.normal(0.0, tr.jitter_s)))
            for step, off in zip(cued, offsets, strict=True)
        ]
        steps = in_order(steps)
        end = instructions[-1].start_s + instructions[-1].duration_s + tr.lag_s if steps else 0.0
        if tr.departures.styles:
            departing = np.random.default_rng([self.seed, 1])
            steps = restructure(steps, end, tr.departures, departing, tr.resting_rate_hz)
        return self._levels(steps, end, rng)

    def _levels(self, steps: list[Step], end: float, rng: np.random.Generator) -> list[Segment]:
        """Each step as a segment from the chest level it starts at to the one it reaches."""
        level = RESTING_LEVEL
        segments = []
        for i, step in enumerate(steps):
            until = steps[i + 1].start_s if i + 1 < len(steps) else end
            if step.phase == "inhale":
                target = self._breath_in(rng) * step.depth
            elif step.phase == "exhale":
                emptied = float(np.clip(0.03 + rng.normal(0, 0.02), -0.05, 0.15))
                target = level - step.depth * (level - emptied)
            else:
                target = level + (TOP_LEAK if step.phase == "top-hold" else BOTTOM_CREEP)
            deviant = bool(rng.random() < self.traits.deviance_rate)
            segments.append(Segment(step.start_s, until, level, target, deviant, step.phase))
            level = target
        last_end = segments[-1].end_s if segments else 0.0
        segments.append(Segment(last_end, last_end + 3.0, level, RESTING_LEVEL, phase="resting"))
        return segments

    def _breath_in(self, rng: np.random.Generator) -> float:
        tr = self.traits
        depth = float(np.clip(tr.depth + rng.normal(0, tr.depth_sd), 0.4, 1.05))
        if tr.shallow_rate and rng.random() < tr.shallow_rate:
            depth *= float(rng.uniform(0.3, 0.5))
        return depth

    def true_phases(self) -> list[TruePhase]:
        """What was actually breathed, in realtime ns: each segment named by its levels, the
        return to normal breathing after the session left out."""
        if self._t0_ns is None:
            return []
        phases = []
        for seg in self._segments[:-1]:
            start = self._t0_ns + round(seg.start_s * NS_PER_S)
            end = self._t0_ns + round(seg.end_s * NS_PER_S)
            phases.append(TruePhase(start, end, seg.phase, seg.deviant))
        return phases

    def chest(self, t_ns: int) -> float:
        """Chest expansion at realtime `t_ns`: about 0 emptied, 1 full."""
        t0 = self._t0_ns
        resting = self._resting(t_ns / NS_PER_S)
        if t0 is None:
            return resting
        t = (t_ns - t0) / NS_PER_S
        i = bisect.bisect_right(self._starts, t) - 1
        if i < 0:
            return resting
        seg = self._segments[i]
        if t >= seg.end_s:
            return resting
        u = (t - seg.start_s) / max(seg.end_s - seg.start_s, 1e-6)
        if seg.phase.endswith("hold"):  # a slow leak at the top, creep at the bottom
            value = seg.level_from + (seg.level_to - seg.level_from) * u
        else:
            value = seg.level_from + (seg.level_to - seg.level_from) * _ease(u)
        if i == len(self._segments) - 1:  # back to normal breathing after the session
            value = value * (1 - u) + resting * u
        if seg.deviant:
            value += 0.12 * math.sin(2 * math.pi * 1.3 * (t - seg.start_s)) * math.sin(math.pi * u)
        return value

    def _resting(self, t_s: float) -> float:
        phase = 2 * math.pi * self.traits.resting_rate_hz * t_s + self.seed
        return RESTING_LEVEL + RESTING_AMPLITUDE * math.sin(phase)
