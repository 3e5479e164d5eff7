"""The protocol runner: countdown, the cadence's chimes and robot breathing, the end chime.

It drives a speaker and (in `breathing-*` conditions) the body motor through small
interfaces, and reports every cue with its planned and actual time to a sink, so the runner
knows nothing of files or devices.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

from devices.base import DeviceError, DeviceRefused
from devices.clock import NS_PER_S, Clock, realtime_offset_ns, seconds_to_ns
from protocols.cadence import Cadence, Phase
from protocols.chimes import Chime, ChimeSet, default_chimes
from protocols.conditions import Condition, Placement
from protocols.schedule import PlannedPhase, build_schedule

BODY_TRAVEL_MM = 17.0  # paper 3.1.1: about 2/3" of displacement per breath


class Speaker(Protocol):
    def play(self, chime: Chime) -> None:
        """Start playing and return at once."""
        ...


class Body(Protocol):
    def move_to_mm(self, position_mm: float, duration_s: float) -> None:
        """Start a move that lasts `duration_s` and return at once."""
        ...


@dataclass(frozen=True)
class Cue:
    index: int
    cycle: int
    phase: Phase
    planned_start_ns: int
    actual_start_ns: int
    planned_duration_s: float


class CueSink(Protocol):
    def cue(self, cue: Cue) -> None: ...

    def event(self, kind: str, message: str, **fields: Any) -> None: ...


@dataclass(frozen=True)
class ProtocolSettings:
    condition: Condition
    cadence: Cadence
    duration_s: float = 90.0
    countdown_beats: int = 3
    beat_s: float = 1.0
    travel_mm: float = BODY_TRAVEL_MM
    rest_move_s: float = 2.0

    def as_dict(self) -> dict[str, Any]:
        return {
            "condition": self.condition.name,
            "robot_breathing": self.condition.robot_breathing,
            "placement": self.condition.placement.value,
            "cadence": self.cadence.name,
            "phase_durations_s": self.cadence.as_dict(),
            "duration_s": self.duration_s,
            "countdown_beats": self.countdown_beats,
            "beat_s": self.beat_s,
            "travel_mm": self.travel_mm,
            "rest_move_s": self.rest_move_s,
        }


@dataclass
class RunOutcome:
    completed: bool
    cadence_start_ns: int  # realtime of the planned start of the first phase
    cues: list[Cue] = field(default_factory=list)


def placement_instruction(condition: Condition) -> str:
    where = "on the table" if condition.placement is Placement.TABLE else "in the participant's lap"
    hands = (
        " and ask the participant to rest their hands on its body"
        if condition.robot_breathing
        else ""
    )
    return f"Place the robot {where}{hands}, then press Enter to start."


@dataclass
class RunnerState:
    """What a progress display shows; read from another thread, replaced whole."""

    phase: str = "waiting"
    cycle: int = -1
    cadence_start_mono_ns: int | None = None


class ProtocolRunner:
    def __init__(
        self,
        clock: Clock,
        settings: ProtocolSettings,
        speaker: Speaker,
        body: Body | None,
        sink: CueSink,
        stop: threading.Event,
        chimes: ChimeSet | None = None,
        on_cadence_start: Callable[[int, list[PlannedPhase]], None] | None = None,
        on_cadence_end: Callable[[], None] | None = None,
    ) -> None:
        self.clock = clock
        self.settings = settings
        self.speaker = speaker
        self.body = body if settings.condition.robot_breathing else None
        self.sink = sink
        self.stop = stop
        self.chimes = chimes or default_chimes()
        self.on_cadence_start = on_cadence_start
        self.on_cadence_end = on_cadence_end  # before the body returns to rest
        self.schedule = build_schedule(settings.cadence, settings.duration_s)
        self.state = RunnerState()

    def run(self) -> RunOutcome:
        s = self.settings
        begin_mono = self.clock.monotonic_ns()
        to_real = realtime_offset_ns(self.clock)
        t0_mono = begin_mono + seconds_to_ns(s.countdown_beats * s.beat_s)
        outcome = RunOutcome(completed=False, cadence_start_ns=t0_mono + to_real)
        self._move(0.0, s.rest_move_s)
        try:
            if not self._countdown(begin_mono):
                return outcome
            if self.on_cadence_start is not None:
                self.on_cadence_start(outcome.cadence_start_ns, self.schedule)
            self.state = RunnerState("starting", -1, t0_mono)
            for planned in self.schedule:
                cue = self._cue(planned, t0_mono, to_real)
                if cue is None:
                    return outcome
                outcome.cues.append(cue)
            end_mono = t0_mono + seconds_to_ns(s.duration_s)
            if not self.clock.sleep_until(end_mono, self.stop):
                return outcome
            self.speaker.play(self.chimes.end)
            planned = end_mono + to_real  # as Foxglove's time: no JSON integer beyond 2^53
            self.sink.event(
                "end", "end chime", planned={"sec": planned // NS_PER_S, "nsec": planned % NS_PER_S}
            )
            self.state = RunnerState("finished", -1, t0_mono)
            outcome.completed = True
            return outcome
        finally:
            if self.on_cadence_end is not None:
                self.on_cadence_end()
            self._move(0.0, s.rest_move_s)

    def _move(self, position_mm: float, duration_s: float) -> None:
        """A body that fails to move does not end the session: the chimes still guide it, and
        the event says which moves the robot missed."""
        if self.body is None:
            return
        try:
            self.body.move_to_mm(position_mm, duration_s)
        except DeviceRefused:
            raise  # the rig profile is wrong: every move would be missed; say so at once
        except DeviceError as e:
            self.sink.event("dropout", f"body move missed: {e}", device="motor", missed="move")

    def _countdown(self, begin_mono: int) -> bool:
        s = self.settings
        for beat in range(s.countdown_beats):
            at = begin_mono + seconds_to_ns(beat * s.beat_s)
            if not self.clock.sleep_until(at, self.stop):
                return False
            self.state = RunnerState(f"countdown {s.countdown_beats - beat}")
            self.speaker.play(self.chimes.countdown)
            self.sink.event("countdown", f"countdown {s.countdown_beats - beat}", beat=beat)
        return True

    def _cue(self, planned: PlannedPhase, t0_mono: int, to_real: int) -> Cue | None:
        at = t0_mono + seconds_to_ns(planned.start_s)
        if not self.clock.sleep_until(at, self.stop):
            return None
        self.speaker.play(self.chimes.phases[planned.phase])
        if not self.settings.condition.follows_person:  # else protocols/companion.py moves it
            self._breathe(planned)
        cue = Cue(
            index=planned.index,
            cycle=planned.cycle,
            phase=planned.phase,
            planned_start_ns=at + to_real,
            actual_start_ns=self.clock.realtime_ns(),
            planned_duration_s=planned.duration_s,
        )
        self.state = RunnerState(planned.phase.value, planned.cycle, t0_mono)
        self.sink.cue(cue)
        return cue

    def _breathe(self, planned: PlannedPhase) -> None:
        if planned.phase is Phase.INHALE:
            self._move(self.settings.travel_mm, planned.duration_s)
        elif planned.phase is Phase.EXHALE:
            self._move(0.0, planned.duration_s)
