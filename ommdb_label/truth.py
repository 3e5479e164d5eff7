"""The fake participant's true phases, as the fake rig wrote them into its log: the reference
for the segmenter's accuracy, for the simulated annotators, and for the companion body."""

from __future__ import annotations

import numpy as np

from ommdb_collect.log.session import Session
from ommdb_label.phases import DEVIANCE, PHASE3, PHASES3, UNLABELED, Region


def true_regions(session: Session) -> list[Region]:
    """Phases (and deviance) in seconds from the session's origin; empty for a real rig."""
    regions: list[Region] = []
    for p in session.truth or []:
        start, end = (float(x) for x in session.seconds([p["start_ns"], p["end_ns"]]))
        regions.append(Region(start, end, p["phase"]))
        if p["deviant"]:
            regions.append(Region(start, end, DEVIANCE))
    return regions


BODY_STILL_MM_S = 1.0  # slower than this, the body holds (a cued move of 17 mm takes 3-5 s)
GRID_NS = 100_000_000  # the 10 Hz of the release and of the live estimate


def true_phases3(session: Session, times_ns: np.ndarray) -> np.ndarray:
    """The phase the fake participant really breathed at `times_ns`, as indices into PHASES3;
    UNLABELED where the truth has none (before the cues, resting after them)."""
    codes = np.full(len(times_ns), UNLABELED)
    for p in session.truth or []:
        inside = (times_ns >= p["start_ns"]) & (times_ns < p["end_ns"])
        codes[inside] = PHASES3.index(PHASE3[p["phase"]])
    return codes


def body_phases3(session: Session, times_ns: np.ndarray) -> np.ndarray:
    """The phase the robot's body shows at `times_ns`: rising inhale, falling exhale, still
    hold (its measured position, smoothed over 0.3 s)."""
    motor = session.stream("motor")
    t, mm = motor.times_ns, motor.column("position_mm")
    window = max(1, round(0.3 / (float(np.median(np.diff(t))) / 1e9)))
    smoothed = np.convolve(mm, np.ones(window) / window, mode="same")
    return velocity_phases3(np.interp(times_ns, t, np.gradient(smoothed, t / 1e9)))


def velocity_phases3(velocity_mm_s: np.ndarray) -> np.ndarray:
    """The phase a body moving at `velocity_mm_s` shows, as indices into PHASES3."""
    codes = np.full(len(velocity_mm_s), PHASES3.index("hold"))
    codes[velocity_mm_s > BODY_STILL_MM_S] = PHASES3.index("inhale")
    codes[velocity_mm_s < -BODY_STILL_MM_S] = PHASES3.index("exhale")
    return codes


def body_follows_person(session: Session) -> float:
    """The share of the breathing (10 Hz, where the truth has a phase) in which the robot's
    body shows the phase the person really breathed: the companion condition's measure,
    and the cue-driven robot's for comparison."""
    truth = session.truth or []
    if not truth:
        raise ValueError(f"session {session.id}: no simulated truth; a fake rig's log has it")
    grid = np.arange(truth[0]["start_ns"], truth[-1]["end_ns"], GRID_NS)
    true = true_phases3(session, grid)
    breathed = true != UNLABELED
    return float((body_phases3(session, grid)[breathed] == true[breathed]).mean())
