"""The companion body (`collect run --condition companion-lap --estimator MODEL.onnx`): an
extension beyond the study's four conditions, for the paper's companion mode (section 1), in
which the robot breathes with the person instead of leading them.

Each live estimate (10 Hz) may change the body's course: up to full travel over an inhale,
down to rest over an exhale, a stop where it is over a hold. The estimates are smoothed
(an exponential mean of the class probabilities), a new course must win `settle` estimates
in a row, and an estimate whose smoothed top probability is under `sure` counts as a hold,
so an unsure estimator leaves the body still rather than shaking it. Moves go at the speed
of the cadence's inhale, never faster than the fastest cued move of the study (17 mm in
3 s), and only between rest and full travel: the cue-driven robot's own limits.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from devices.base import DeviceError
from protocols.runner import BODY_TRAVEL_MM, Body, CueSink

FASTEST_MOVE_S = 3.0  # 323's inhale and exhale: the study's fastest body move
SURE = 0.6
SETTLE = 2  # 200 ms at 10 Hz
SMOOTHING = 0.5  # the newest estimate's weight in the mean
STOP_S = 0.3  # a hold: the body eases to a stop where it is
HOLD = "hold"


@dataclass(frozen=True)
class CompanionSettings:
    inhale_s: float  # the cadence's: the speed of a whole travel
    travel_mm: float = BODY_TRAVEL_MM
    sure: float = SURE
    settle: int = SETTLE
    smoothing: float = SMOOTHING

    @property
    def speed_mm_s(self) -> float:
        return self.travel_mm / max(self.inhale_s, FASTEST_MOVE_S)


class CompanionBody:
    """Fed every estimate by the live estimate's thread; moves only between `start()` (the
    cadence begins) and `stop()` (before the runner returns the body to rest)."""

    def __init__(
        self,
        body: Body,
        settings: CompanionSettings,
        position_mm: Callable[[], float | None],
        sink: CueSink,
    ) -> None:
        self.body, self.settings, self.position_mm, self.sink = body, settings, position_mm, sink
        self.course = HOLD
        self.moves = 0
        self._mean: dict[str, float] = {}
        self._candidate, self._votes = HOLD, 0
        self._active = False
        self._lock = threading.Lock()  # a move never starts after stop() has returned

    def start(self, *_cadence: object) -> None:
        with self._lock:
            self._active = True

    def stop(self) -> None:
        with self._lock:
            self._active = False

    def follow(self, probabilities: Mapping[str, float]) -> None:
        wanted = self._smoothed(probabilities)
        if wanted == self._candidate:
            self._votes += 1
        else:
            self._candidate, self._votes = wanted, 1
        if self._votes < self.settings.settle or wanted == self.course:
            return
        with self._lock:
            if self._active:
                self._steer(wanted)

    def _smoothed(self, probabilities: Mapping[str, float]) -> str:
        a = self.settings.smoothing
        self._mean = {k: a * p + (1 - a) * self._mean.get(k, p) for k, p in probabilities.items()}
        phase = max(self._mean, key=self._mean.__getitem__)
        return phase if self._mean[phase] >= self.settings.sure else HOLD

    def _steer(self, course: str) -> None:
        here = self.position_mm()
        here = 0.0 if here is None else min(max(here, 0.0), self.settings.travel_mm)
        goal = {"inhale": self.settings.travel_mm, "exhale": 0.0}.get(course, here)
        duration = max(abs(goal - here) / self.settings.speed_mm_s, STOP_S)
        self.course = course  # a missed move is not retried at 10 Hz: the next course tries
        try:
            self.body.move_to_mm(goal, duration)
        except DeviceError as e:  # the verdict counts missed moves
            self.sink.event("dropout", f"body move missed: {e}", device="motor", missed="move")
            return
        self.moves += 1
