"""Faults the fake rig brings on itself at a session time, so a test can cut a session at an
exact instant even in simulated time, where a whole session takes a few host seconds: a
stopping signal (Ctrl+C, a dropped ssh connection) or SIGKILL (a power cut).

Session time counts from the moment the rig's devices are open, just before recording starts.
"""

from __future__ import annotations

import os
import signal
import threading
from dataclasses import dataclass

from devices.clock import Clock, seconds_to_ns

HANDLED_WITHIN_S = 5.0  # host seconds a signal's handler gets to set the session's stop


@dataclass(frozen=True)
class ProcessFaults:
    signal_at_s: float | None = None
    signal_name: str = "SIGINT"
    kill_at_s: float | None = None

    @property
    def any(self) -> bool:
        return self.signal_at_s is not None or self.kill_at_s is not None


def arm(clock: Clock, faults: ProcessFaults, stop: threading.Event) -> None:
    """Start the thread that brings on `faults`, each at its session time from now."""
    opened = clock.monotonic_ns()
    due = sorted(
        (at, what)
        for at, what in ((faults.signal_at_s, "signal"), (faults.kill_at_s, "kill"))
        if at is not None
    )

    def bring_on() -> None:
        for at, what in due:
            if not clock.sleep_until(opened + seconds_to_ns(at), stop):
                return
            if what == "kill":
                os.kill(os.getpid(), signal.SIGKILL)
            signum = signal.Signals[faults.signal_name]
            signal.pthread_kill(threading.main_thread().ident, signum)
            # hold the turn until the handler has run, so the stop lands at this instant
            stop.wait(HANDLED_WITHIN_S)

    clock.spawn(bring_on, "fake-faults")
