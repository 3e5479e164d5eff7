"""The physics the fake devices sense, in one place so they agree with each other: the
participant's chest drives the belt and the camera picture; the lap's sway and the robot's
own body motion drive the IMU and shake the camera."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from devices.clock import NS_PER_S
from devices.simulation.belt_artefacts import BeltArtefacts
from devices.simulation.egomotion import LapMotion
from devices.simulation.participant import SimulatedParticipant

FOCAL_PX = 530.0  # Pi Camera v2 at 640 px wide: 62.2 degree horizontal field of view
CHEST_RISE_PX = 7.0  # shoulders at full inhale, seen from the robot's head
# The camera rides on the body: as it rises by d, a thing at distance Z drops in the picture by
# f x d / Z. The wall behind the participant (2.5 m) drops 0.21 px per mm, and the whole view
# with it; the participant (1 m) drops 0.53 px per mm, 0.32 more than the wall.
WALL_DISTANCE_MM = 2500.0
PERSON_DISTANCE_MM = 1000.0
VIEW_PX_PER_MM = FOCAL_PX / WALL_DISTANCE_MM
BODY_RISE_PX_PER_MM = FOCAL_PX / PERSON_DISTANCE_MM - VIEW_PX_PER_MM  # the person on the wall
LAP_CHEST_COUPLING_M = 0.012  # the abdomen lifts a robot held in the lap


@dataclass(frozen=True)
class BeltFit:
    """How the belt sits on this participant: tension at rest and per unit chest expansion."""

    baseline_n: float = 4.0
    gain_n: float = 7.0
    drift_n_per_min: float = 0.3


class SimulatedWorld:
    def __init__(
        self,
        participant: SimulatedParticipant,
        lap: LapMotion | None,
        body_position_mm: Callable[[int], float] | None = None,
        body_acceleration_mm_s2: Callable[[int], float] | None = None,
        belt_fit: BeltFit | None = None,
        origin_ns: int = 0,
        belt_artefacts: BeltArtefacts | None = None,
    ) -> None:
        self.participant = participant
        self.lap = lap
        self._body_mm = body_position_mm or (lambda _t: 0.0)
        self._body_acc = body_acceleration_mm_s2 or (lambda _t: 0.0)
        self.belt_fit = belt_fit or BeltFit()
        self.origin_ns = origin_ns
        self.belt_artefacts = belt_artefacts

    def _t(self, realtime_ns: int) -> float:
        return (realtime_ns - self.origin_ns) / NS_PER_S

    def belt_force_n(self, realtime_ns: int) -> float:
        fit = self.belt_fit
        t = self._t(realtime_ns)
        drift = fit.drift_n_per_min * math.sin(2 * math.pi * t / 240.0)
        force = fit.baseline_n + fit.gain_n * self.participant.chest(realtime_ns) + drift
        if self.belt_artefacts is not None:
            sway = self.lap.acceleration(t)[2] if self.lap is not None else 0.0
            force += self.belt_artefacts.force_n(t, sway)
        return force

    def camera_offsets_px(self, realtime_ns: int) -> tuple[float, float, float]:
        """(person dy on the wall, view dx, view dy) in pixels, down and right positive; the
        lap's shake too is below a pixel, as a real sensor sees it (docs/fake-rig.md)."""
        body_mm = self._body_mm(realtime_ns)
        person_dy = -CHEST_RISE_PX * self.participant.chest(realtime_ns)
        person_dy += BODY_RISE_PX_PER_MM * body_mm
        view_dx, view_dy = 0.0, VIEW_PX_PER_MM * body_mm
        if self.lap is not None:
            tilt = self.lap.tilt(self._t(realtime_ns))
            view_dx += FOCAL_PX * tilt[1]
            view_dy += FOCAL_PX * tilt[0]
        return person_dy, view_dx, view_dy

    def most_shake_px(self) -> int:
        """The furthest the lap's tilt turns the view, in whole pixels up: the scene's bound
        on it, past which the scene would hold the view still."""
        if self.lap is None:
            return 0
        about_x, about_y, _ = self.lap.most_tilt_rad()
        return math.ceil(FOCAL_PX * max(about_x, about_y))

    def imu_motion(self, realtime_ns: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """(linear acceleration m/s^2 xyz, angular velocity rad/s xyz), gravity removed."""
        t = self._t(realtime_ns)
        ax = ay = az = 0.0
        wx = wy = wz = 0.0
        if self.lap is not None:
            ax, ay, az = self.lap.acceleration(t)
            wx, wy, wz = self.lap.angular_velocity(t)
            az += LAP_CHEST_COUPLING_M * self._chest_acceleration(realtime_ns)
        az += self._body_acc(realtime_ns) / 1000.0
        return (ax, ay, az), (wx, wy, wz)

    def _chest_acceleration(self, realtime_ns: int, h_s: float = 0.05) -> float:
        h = round(h_s * NS_PER_S)
        c = self.participant.chest
        return (c(realtime_ns + h) - 2 * c(realtime_ns) + c(realtime_ns - h)) / (h_s * h_s)


def noise(rng: np.random.Generator, sd: float, n: int = 3) -> tuple[float, ...]:
    return tuple(float(v) for v in rng.normal(0.0, sd, n))
