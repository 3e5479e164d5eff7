"""The ways people depart from a paced-breathing cue, so the fake participant can be as
unreliable as a real one (DESIGN.md 10): a pace of their own, a pace that drifts slower, holds
skipped or cut short, moving before the chime, losing the count for a stretch, and half
breaths. The participant's truth keeps what was breathed, so pre-annotations, the verdict and
the model can be scored on whether they read the person or only the cue.

Each style is one trait with a documented range (`RANGES`, docs/fake-rig.md). They work on the
participant's plan of steps (a phase and when it starts), in two kinds: timing offsets
(anticipation, drift), which move every boundary after the cue's, and restructuring (own pace,
half breaths, skipped holds, lost count), which moves some boundaries and replaces stretches.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np

MIN_STEP_S = 0.3  # no phase is breathed shorter than this
CATCH_UP_S = 2.0  # a drifting participant rejoins the cue at the next inhale chime past this
ANTICIPATION_AFTER = 4  # steps: the first cycle is followed late, the rhythm learnt after it
RESTING_INHALE_SHARE = 0.4  # of a resting breath; exhaling takes the rest, with no holds
RESTING_DEPTH = 0.5  # a resting breath's share of the participant's paced depth
LOST_COUNT_S = (8.0, 20.0)  # how long a lost count lasts
HOLDS = ("top-hold", "bottom-hold")
MOVES = ("inhale", "exhale")

# style: (trait, low, high); a participant who has a style draws its trait uniformly
RANGES: dict[str, tuple[str, float, float]] = {
    "own-pace": ("pace_shift_s", 0.8, 1.5),  # each move this much longer, each hold shorter
    "drift": ("drift_s_per_min", 0.8, 2.5),  # lag gathered per minute, caught up at 2 s
    "skipped-holds": ("skip_hold_rate", 0.2, 0.5),  # share of holds cut to under 30%
    "anticipation": ("anticipation_s", 0.3, 0.8),  # moving this long before the chime
    "lost-count": ("lost_count_per_min", 0.6, 1.2),  # stretches of resting breathing
    "half-breaths": ("half_breath_rate", 0.5, 0.9),  # share of inhales stopped half way
}
STYLES = tuple(RANGES)


@dataclass(frozen=True)
class Departures:
    """How one participant departs from the cue; all zero: follows it."""

    pace_shift_s: float = 0.0
    drift_s_per_min: float = 0.0
    skip_hold_rate: float = 0.0
    anticipation_s: float = 0.0
    lost_count_per_min: float = 0.0
    half_breath_rate: float = 0.0

    @property
    def styles(self) -> tuple[str, ...]:
        return tuple(s for s, (trait, *_) in RANGES.items() if getattr(self, trait))

    @classmethod
    def of(cls, **styles: float) -> Departures:
        """By style name (`own_pace=1.0`), for tests and docs."""
        return cls(**{RANGES[s.replace("_", "-")][0]: v for s, v in styles.items()})

    @classmethod
    def sample(cls, rng: np.random.Generator, styles: Sequence[str] = STYLES) -> Departures:
        """One of `styles` drawn from its range, or two drawn from the lower half of theirs,
        so that the participant is off the cue for about 15-40% of a session."""
        unknown = sorted(set(styles) - set(STYLES))
        if unknown or not styles:
            raise ValueError(f"off-cue styles {list(styles)!r}: want some of {', '.join(STYLES)}")
        count = min(len(set(styles)), int(rng.integers(1, 3)))
        chosen = rng.choice(sorted(set(styles)), size=count, replace=False)
        values = {}
        for style in chosen:
            trait, low, high = RANGES[str(style)]
            values[trait] = float(rng.uniform(low, high if count == 1 else (low + high) / 2))
        return cls(**values)


assert {f.name for f in fields(Departures)} == {t for t, *_ in RANGES.values()}


@dataclass
class Step:
    """One phase as the participant breathes it, until the next step starts. `depth` is the
    share of their usual breath: under 1 for a half breath or a resting one."""

    phase: str
    start_s: float
    depth: float = 1.0


def cued_phases(levels: Sequence[float]) -> list[str]:
    """The phase each instruction asks for, from the chest levels alone: a rise is an inhale,
    a fall an exhale, staying a hold."""
    full, phases = False, []
    for level in levels:
        wants_full = level >= 0.5
        if wants_full != full:
            phases.append("inhale" if wants_full else "exhale")
        else:
            phases.append("top-hold" if full else "bottom-hold")
        full = wants_full
    return phases


def timing_offsets(steps: Sequence[Step], departures: Departures, lag_s: float) -> list[float]:
    """Seconds each step starts after the cue's time plus the participant's lag."""
    offsets = []
    drift_from = steps[0].start_s if steps else 0.0
    for i, step in enumerate(steps):
        offset = 0.0
        if departures.anticipation_s and i >= ANTICIPATION_AFTER:
            offset -= lag_s + departures.anticipation_s
        if departures.drift_s_per_min:
            extra = departures.drift_s_per_min * (step.start_s - drift_from) / 60.0
            if extra >= CATCH_UP_S and step.phase == "inhale":
                drift_from, extra = step.start_s, 0.0
            offset += extra
        offsets.append(offset)
    return offsets


def restructure(
    steps: list[Step],
    end_s: float,
    departures: Departures,
    rng: np.random.Generator,
    resting_rate_hz: float,
) -> list[Step]:
    """The plan with its holds, breaths and stretches changed as the participant's styles
    say; the starts stay in order, each phase at least `MIN_STEP_S` long."""
    steps = [Step(s.phase, s.start_s, s.depth) for s in steps]
    if departures.pace_shift_s:
        _own_pace(steps, end_s, departures.pace_shift_s)
    if departures.half_breath_rate:
        _half_breaths(steps, end_s, departures.half_breath_rate, rng)
    if departures.skip_hold_rate:
        steps = _skip_holds(steps, end_s, departures.skip_hold_rate, rng)
    if departures.lost_count_per_min:
        steps = _lose_count(steps, end_s, departures.lost_count_per_min, rng, resting_rate_hz)
    return in_order(steps)


def in_order(steps: list[Step]) -> list[Step]:
    for before, step in itertools.pairwise(steps):
        step.start_s = max(step.start_s, before.start_s + MIN_STEP_S)
    return steps


def _length(steps: list[Step], i: int, end_s: float) -> float:
    return (steps[i + 1].start_s if i + 1 < len(steps) else end_s) - steps[i].start_s


def _own_pace(steps: list[Step], end_s: float, shift_s: float) -> None:
    """A 4-4-4-4 breathed 5-3-5-3: each hold starts late, the move before it lasting longer."""
    for i in range(1, len(steps)):
        if steps[i].phase in HOLDS and steps[i - 1].phase in MOVES:
            room = _length(steps, i, end_s) - 2 * MIN_STEP_S
            steps[i].start_s += max(0.0, min(shift_s, room))


def _half_breaths(steps: list[Step], end_s: float, rate: float, rng: np.random.Generator) -> None:
    """An inhale stopped half way, the top hold begun early and at half depth."""
    for i in range(len(steps) - 1):
        if steps[i].phase == "inhale" and steps[i + 1].phase == "top-hold" and rng.random() < rate:
            length = _length(steps, i, end_s)
            steps[i + 1].start_s = steps[i].start_s + length * float(rng.uniform(0.4, 0.6))
            steps[i].depth = 0.5


def _skip_holds(
    steps: list[Step], end_s: float, rate: float, rng: np.random.Generator
) -> list[Step]:
    """A hold cut to under 30% or skipped: the move after it comes early, and the participant
    waits out the chime in the hold after that move."""
    kept: list[Step] = []
    waiting = -1  # the hold in which the participant waits out the chime: not cut again
    for i, step in enumerate(steps):
        cuttable = (
            i != waiting
            and step.phase in HOLDS
            and i + 2 < len(steps)
            and steps[i + 1].phase in MOVES
            and steps[i + 2].phase in HOLDS
        )
        if cuttable and rng.random() < rate:
            length = _length(steps, i, end_s)
            kept_s = length * float(rng.uniform(0.0, 0.3))
            early = length - (kept_s if kept_s >= MIN_STEP_S else 0.0)
            steps[i + 1].start_s -= early
            steps[i + 2].start_s -= early
            waiting = i + 2
            if kept_s < MIN_STEP_S:
                continue
        kept.append(step)
    return kept


def _lose_count(
    steps: list[Step],
    end_s: float,
    per_min: float,
    rng: np.random.Generator,
    resting_rate_hz: float,
) -> list[Step]:
    """Stretches of breathing at the resting rate, with no holds and half the depth, until
    the first inhale chime after the stretch, when the participant rejoins the cue."""
    if not steps:
        return steps
    first, last = steps[0].start_s, end_s
    count = max(1, rng.poisson(per_min * (last - first) / 60.0))
    latest = max(first + 8.0, last - 12.0)
    stretches = sorted(
        (float(rng.uniform(first + 8.0, latest)), float(rng.uniform(*LOST_COUNT_S)))
        for _ in range(count)
    )
    rejoined_s = first
    for start, length in stretches:
        if start >= last - MIN_STEP_S or start < rejoined_s:  # one lost count at a time
            continue
        before = [s for s in steps if s.start_s < start]
        rejoin = next(
            (k for k, s in enumerate(steps) if s.phase == "inhale" and s.start_s >= start + length),
            len(steps),
        )
        rejoined_s = steps[rejoin].start_s if rejoin < len(steps) else last
        full = before[-1].phase in ("inhale", "top-hold")
        resting = _resting_breaths(start, rejoined_s, full, resting_rate_hz)
        steps = before + resting + steps[rejoin:]
    return steps


def _resting_breaths(start_s: float, until_s: float, full: bool, rate_hz: float) -> list[Step]:
    period = 1.0 / rate_hz
    lengths = {
        "inhale": RESTING_INHALE_SHARE * period,
        "exhale": (1 - RESTING_INHALE_SHARE) * period,
    }
    phase = "exhale" if full else "inhale"
    t, out = start_s, []
    while t + MIN_STEP_S < until_s:
        out.append(Step(phase, t, RESTING_DEPTH))
        t += lengths[phase]
        phase = "inhale" if phase == "exhale" else "exhale"
    if out and out[-1].phase == "inhale":
        out.pop()  # no time to breathe it out before the chime: the exhale before goes on
    elif out and t < until_s - 0.5:
        out.append(Step("bottom-hold", t))  # emptied, waiting for the chime
    return out


def off_cue(
    grid_s: np.ndarray,
    cued: Sequence[tuple[str, float]],
    breathed: Sequence[tuple[str, float, float]],
    lag_s: float,
) -> np.ndarray:
    """Per grid time: does what was breathed (phase, start, end) differ from the cue (phase,
    start) shifted by `lag_s`? Outside the breathed span, False."""
    cue_starts = np.array([s for _, s in cued]) + lag_s
    cue_at = np.searchsorted(cue_starts, grid_s, side="right") - 1
    starts = np.array([s for _, s, _ in breathed])
    ends = np.array([e for _, _, e in breathed])
    at = np.searchsorted(starts, grid_s, side="right") - 1
    inside = (at >= 0) & (grid_s < ends[np.clip(at, 0, None)]) & (cue_at >= 0)
    cue_phase = np.array([p for p, _ in cued])[np.clip(cue_at, 0, None)]
    true_phase = np.array([p for p, _, _ in breathed])[np.clip(at, 0, None)]
    return inside & (cue_phase != true_phase)
