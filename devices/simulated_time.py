"""Simulated time for the fake rig: a clock that moves only when every actor waits on it.

Each thread that takes part (an *actor*) is started by the clock (`spawn`), and the thread
that made the clock is the first. One actor runs at a time; the others wait on the clock for
a deadline, for an event, or for another actor to end (`join`). When the running actor
waits, the clock hands over to the next one whose wait is over: its event is set, or its
deadline has come. If none is, time jumps to the earliest deadline. The order of hand-overs
depends only on the actors' own code, never on the host's scheduler, so a session recorded
twice gives the same messages, and it runs as fast as the host computes it.

Threads the clock did not start (a terminal's key reader, the live view's refresh) may read
it but not wait on it. An actor must not wait on anything but the clock (a lock another actor
holds across a clock wait, a queue it fills) or the session stops for good.
"""

from __future__ import annotations

import itertools
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime

from devices.clock import NS_PER_S

# Simulated sessions happen in 2030, at an instant derived from the session's seed, so a fake
# log is never mistaken for one recorded today: a day of the year and a second of the day.
SIM_EPOCH_NS = round(datetime(2030, 1, 1, tzinfo=UTC).timestamp()) * NS_PER_S
MONOTONIC_ORIGIN_NS = 1_000 * NS_PER_S  # as if the host had been up for a while
POLL_S = 0.05  # how often a waiting actor looks for an event set outside the simulation


def realtime_origin_ns(seed: int) -> int:
    """The simulated realtime at which a session with this seed starts."""
    day, second = divmod(seed % (365 * 86_400), 86_400)
    return SIM_EPOCH_NS + (day * 86_400 + second) * NS_PER_S


@dataclass(eq=False)
class _Actor:
    name: str
    go: threading.Event = field(default_factory=threading.Event)
    deadline_ns: int | None = None
    until: Callable[[], bool] | None = None  # a wait ended early when this becomes true
    queued: int = 0  # when it began to wait: the first to wait goes first among equals
    done: bool = False
    woken_early: bool = False


class SimulatedClock:
    """A deterministic clock for threads that wait only on it (see the module's docstring)."""

    def __init__(self, seed: int = 0, monotonic_origin_ns: int = MONOTONIC_ORIGIN_NS) -> None:
        self._now = monotonic_origin_ns
        self._to_real = realtime_origin_ns(seed) - monotonic_origin_ns
        self._lock = threading.Lock()
        self._order = itertools.count()
        self._local = threading.local()
        self._waiting: list[_Actor] = []
        self._actor_of: dict[threading.Thread, _Actor] = {}
        first = _Actor(threading.current_thread().name)
        self._local.actor = first
        self._running: _Actor | None = first
        self.handovers = 0

    # -- reading ------------------------------------------------------------------------------
    def monotonic_ns(self) -> int:
        return self._now

    def realtime_ns(self) -> int:
        return self._now + self._to_real

    def step_realtime(self, seconds: float) -> None:
        """Move realtime against monotonic, as a chrony step does."""
        self._to_real += round(seconds * NS_PER_S)

    # -- waiting ------------------------------------------------------------------------------
    def sleep_until(self, monotonic_ns: int, stop: threading.Event | None = None) -> bool:
        """Wait until `monotonic_ns`; False when `stop` was set first."""
        if stop is not None and stop.is_set():
            return False
        return not self._wait(monotonic_ns, stop.is_set if stop is not None else None)

    def spawn(self, target: Callable[[], object], name: str) -> threading.Thread:
        """Start `target` on a thread that is an actor from this moment; it first runs when
        the actors before it in line have waited."""
        actor = _Actor(name)
        with self._lock:
            self._line_up(actor, self._now, None)

        def run() -> None:
            self._local.actor = actor
            self._wait_for_turn(actor)
            try:
                target()
            finally:
                self._leave(actor)

        thread = threading.Thread(target=run, name=name, daemon=True)
        self._actor_of[thread] = actor
        thread.start()
        return thread

    def join(self, thread: threading.Thread, timeout_s: float | None = None) -> bool:
        """Wait, in simulated time, for an actor to end; False if it is still running."""
        actor = self._actor_of.get(thread)
        if actor is None:
            thread.join(timeout_s)
            return not thread.is_alive()
        if not actor.done:
            deadline = None if timeout_s is None else self._now + round(timeout_s * NS_PER_S)
            self._wait(deadline, lambda: actor.done)
        if actor.done:
            thread.join()  # it has left the simulation; only its thread's end is left
        return actor.done

    # -- the hand-over ------------------------------------------------------------------------
    def _wait(self, deadline_ns: int | None, until: Callable[[], bool] | None) -> bool:
        """Give up the turn until the deadline or `until()`; True when woken by `until`."""
        actor = self._me()
        with self._lock:
            self._line_up(actor, deadline_ns, until)
            self._running = None
            self._hand_over()
        self._wait_for_turn(actor)
        return actor.woken_early

    def _me(self) -> _Actor:
        actor = getattr(self._local, "actor", None)
        if actor is None:
            raise RuntimeError(
                f"thread {threading.current_thread().name!r} waits on a simulated clock that "
                "did not start it; start it with clock.spawn"
            )
        return actor

    def _line_up(self, actor: _Actor, deadline_ns: int | None, until) -> None:
        actor.deadline_ns, actor.until, actor.queued = deadline_ns, until, next(self._order)
        actor.woken_early = False
        actor.go.clear()
        self._waiting.append(actor)

    def _wait_for_turn(self, actor: _Actor) -> None:
        """Block until handed the turn. An event set outside the simulation (a signal, the
        operator) is noticed on the next poll when no actor runs."""
        while not actor.go.wait(POLL_S):
            with self._lock:
                if self._running is None:
                    self._hand_over()

    def _leave(self, actor: _Actor) -> None:
        with self._lock:
            actor.done = True
            self._running = None
            self._hand_over()

    def _hand_over(self) -> None:
        """Under the lock, with no actor running: wake the next one, moving time if needed."""
        if not self._waiting:
            return
        woken = [a for a in self._waiting if a.until is not None and a.until()]
        due = [a for a in self._waiting if a.deadline_ns is not None and a.deadline_ns <= self._now]
        if woken or due:
            actor = min(woken + due, key=lambda a: a.queued)
            actor.woken_early = actor in woken
        else:
            timed = [a for a in self._waiting if a.deadline_ns is not None]
            if not timed:
                return  # every actor waits for an event: one from outside, or a deadlock
            actor = min(timed, key=lambda a: (a.deadline_ns, a.queued))
            self._now = actor.deadline_ns
        self._waiting.remove(actor)
        self._running = actor
        self.handovers += 1
        actor.go.set()
