"""Motion of a robot held in a lap: slow sway and tilt as sums of sinusoids, so position,
acceleration and angular velocity are exact derivatives of one another and the camera's shake
agrees with what the IMU feels."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class _Wave:
    amplitude: float
    frequency_hz: float
    phase: float

    def value(self, t: float) -> float:
        return self.amplitude * math.sin(2 * math.pi * self.frequency_hz * t + self.phase)

    def rate(self, t: float) -> float:
        w = 2 * math.pi * self.frequency_hz
        return self.amplitude * w * math.cos(w * t + self.phase)

    def acceleration(self, t: float) -> float:
        w = 2 * math.pi * self.frequency_hz
        return -self.amplitude * w * w * math.sin(w * t + self.phase)


class LapMotion:
    """Sway (m) along x, y, z and tilt (rad) about x, y, z of a robot on someone's lap."""

    def __init__(self, seed: int, sway_m: float = 0.003, tilt_rad: float = 0.0025) -> None:
        rng = np.random.default_rng(seed)

        def waves(amplitude: float) -> tuple[_Wave, ...]:
            return tuple(
                _Wave(
                    float(amplitude * rng.uniform(0.3, 1.0)),
                    float(rng.uniform(0.15, 1.2)),
                    float(rng.uniform(0, 2 * math.pi)),
                )
                for _ in range(3)
            )

        self._sway = tuple(waves(sway_m) for _ in range(3))
        self._tilt = tuple(waves(tilt_rad) for _ in range(3))

    def acceleration(self, t_s: float) -> tuple[float, float, float]:
        return tuple(sum(w.acceleration(t_s) for w in axis) for axis in self._sway)  # type: ignore[return-value]

    def angular_velocity(self, t_s: float) -> tuple[float, float, float]:
        return tuple(sum(w.rate(t_s) for w in axis) for axis in self._tilt)  # type: ignore[return-value]

    def most_tilt_rad(self) -> tuple[float, float, float]:
        """The furthest each axis can tilt: its waves' amplitudes summed, reached where they
        crest together."""
        return tuple(sum(w.amplitude for w in axis) for axis in self._tilt)  # type: ignore[return-value]

    def tilt(self, t_s: float) -> tuple[float, float, float]:
        return tuple(sum(w.value(t_s) for w in axis) for axis in self._tilt)  # type: ignore[return-value]
