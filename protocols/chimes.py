"""Chimes synthesised with numpy: one distinct bell per phase start, countdown ticks and an
end chord. Nothing is downloaded, so every rig plays exactly the same sounds.

Each chime is a sum of decaying partials (a soft bell) with a short fade-in, so it starts
without a click and has decayed to silence by its end.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from protocols.cadence import Phase

SAMPLE_RATE = 48_000
PEAK = 0.5  # leaves head-room on small speakers


@dataclass(frozen=True)
class Chime:
    name: str
    samples: np.ndarray  # float32 mono in [-1, 1]
    sample_rate: int = SAMPLE_RATE

    @property
    def duration_s(self) -> float:
        return len(self.samples) / self.sample_rate

    def pcm16(self) -> bytes:
        return (np.clip(self.samples, -1, 1) * 32767).astype("<i2").tobytes()


# Fundamentals (Hz) of the phase bells: a rising fifth for inhale, a high bell for the top hold,
# a falling fifth for exhale and a low bell for the bottom hold.
PHASE_NOTES: dict[Phase, tuple[float, ...]] = {
    Phase.INHALE: (523.25, 783.99),  # C5 -> G5
    Phase.TOP_HOLD: (1046.50,),  # C6
    Phase.EXHALE: (783.99, 523.25),  # G5 -> C5
    Phase.BOTTOM_HOLD: (392.00,),  # G4
}
COUNTDOWN_NOTE = 659.25  # E5
END_CHORD = (523.25, 659.25, 783.99, 1046.50)  # C major, arpeggiated


def bell(frequency_hz: float, duration_s: float, sample_rate: int = SAMPLE_RATE) -> np.ndarray:
    """One bell note: partials at 1, 2.76 and 5.4 x f0 (a small bell's), decaying to silence."""
    t = np.arange(round(duration_s * sample_rate)) / sample_rate
    partials = ((1.0, 1.0, 1.0), (2.76, 0.35, 1.8), (5.4, 0.12, 3.0))
    tone = sum(
        weight
        * np.sin(2 * np.pi * ratio * frequency_hz * t)
        * np.exp(-decay * 5.0 * t / duration_s)
        for ratio, weight, decay in partials
    )
    fade_in = np.minimum(1.0, t / 0.005)
    fade_out = np.minimum(1.0, (duration_s - t) / 0.05)
    return np.asarray(tone * fade_in * np.clip(fade_out, 0, 1))


def _sequence(notes: tuple[float, ...], note_s: float, gap_s: float, tail_s: float) -> np.ndarray:
    total = round((gap_s * (len(notes) - 1) + note_s + tail_s) * SAMPLE_RATE)
    out = np.zeros(total)
    for i, f in enumerate(notes):
        start = round(i * gap_s * SAMPLE_RATE)
        note = bell(f, note_s)
        out[start : start + len(note)] += note
    return out


def _normalised(name: str, samples: np.ndarray) -> Chime:
    return Chime(name, (samples * (PEAK / np.max(np.abs(samples)))).astype(np.float32))


def phase_chime(phase: Phase) -> Chime:
    return _normalised(f"phase:{phase.value}", _sequence(PHASE_NOTES[phase], 0.45, 0.12, 0.0))


def countdown_chime() -> Chime:
    return _normalised("countdown", bell(COUNTDOWN_NOTE, 0.25))


def end_chime() -> Chime:
    return _normalised("end", _sequence(END_CHORD, 1.6, 0.15, 0.0))


@dataclass(frozen=True)
class ChimeSet:
    phases: dict[Phase, Chime]
    countdown: Chime
    end: Chime


def default_chimes() -> ChimeSet:
    return ChimeSet({p: phase_chime(p) for p in Phase}, countdown_chime(), end_chime())
