"""Speakers that play the protocol's chimes."""

from __future__ import annotations

import threading
from dataclasses import dataclass

from devices.clock import Clock


@dataclass(frozen=True)
class Played:
    realtime_ns: int
    name: str
    duration_s: float


class FakeSpeaker:
    """Keeps what it was asked to play and when, instead of making a sound."""

    def __init__(self, clock: Clock) -> None:
        self.clock = clock
        self.played: list[Played] = []
        self._lock = threading.Lock()

    def play(self, chime) -> None:
        with self._lock:
            self.played.append(Played(self.clock.realtime_ns(), chime.name, chime.duration_s))
