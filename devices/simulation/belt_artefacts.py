"""What a worn respiration belt senses besides breathing, for the harder fake belt: the
strap settling (a baseline trend and slow wander), the sway of a robot held in the lap pulling
on it, and bumps when the participant shifts in the seat. The segmenter is measured against
these, since on a real belt they are what makes pre-annotation hard."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

SWAY_COUPLING_N_PER_M_S2 = 2.0  # the robot's vertical sway in the lap tugs the strap
BUMP_EVERY_S = {True: 12.0, False: 30.0}  # lap, table: mean time between shifts in the seat
SPAN_S = 900.0  # artefacts are drawn for this long after the rig starts


@dataclass(frozen=True)
class Bump:
    at_s: float
    duration_s: float
    force_n: float

    def value(self, t_s: float) -> float:
        u = (t_s - self.at_s) / self.duration_s
        return self.force_n * math.sin(math.pi * u) if 0.0 <= u <= 1.0 else 0.0


class BeltArtefacts:
    def __init__(self, seed: int, in_lap: bool) -> None:
        rng = np.random.default_rng(seed)
        self.trend_n_per_min = float(rng.uniform(-0.8, 0.8))
        self._wander = [
            (float(rng.uniform(0.2, 0.6)), float(rng.uniform(40, 150)), float(rng.uniform(0, 6.3)))
            for _ in range(2)
        ]
        count = rng.poisson(SPAN_S / BUMP_EVERY_S[in_lap])
        self.bumps = sorted(
            (
                Bump(
                    float(rng.uniform(0, SPAN_S)),
                    float(rng.uniform(0.2, 0.8)),
                    float(rng.choice([-1, 1]) * rng.uniform(0.3, 1.2)),
                )
                for _ in range(count)
            ),
            key=lambda b: b.at_s,
        )

    def force_n(self, t_s: float, vertical_acceleration_m_s2: float = 0.0) -> float:
        wander = sum(a * math.sin(2 * math.pi * t_s / p + ph) for a, p, ph in self._wander)
        bumps = sum(b.value(t_s) for b in self.bumps if b.at_s <= t_s <= b.at_s + b.duration_s)
        sway = SWAY_COUPLING_N_PER_M_S2 * vertical_acceleration_m_s2
        return self.trend_n_per_min * t_s / 60.0 + wander + bumps + sway
