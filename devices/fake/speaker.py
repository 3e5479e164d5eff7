"""The fake speaker: keeps what it was asked to play, and when."""

from __future__ import annotations

import threading
from dataclasses import dataclass

from devices.base import NoticeBoard
from devices.clock import Clock


@dataclass(frozen=True)
class Played:
    realtime_ns: int
    name: str
    duration_s: float


class FakeSpeaker:
    """Keeps what it was asked to play and when, instead of making a sound."""

    name = "speaker"

    def __init__(self, clock: Clock) -> None:
        self.clock = clock
        self.notices = NoticeBoard()
        self.played: list[Played] = []
        self._lock = threading.Lock()

    def open(self) -> str:
        return "fake speaker (keeps what it is asked to play)"

    def play(self, chime) -> None:
        with self._lock:
            self.played.append(Played(self.clock.realtime_ns(), chime.name, chime.duration_s))

    def close(self) -> None:
        pass
