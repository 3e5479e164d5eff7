"""Signals that end a session: SIGINT (Ctrl+C), SIGTERM and SIGHUP (a dropped ssh
connection) all ask the session to stop, so the log is finished and the body returns to rest
(DESIGN.md 11)."""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager

STOPPING_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
STOPPING_SIGNAL_NAMES = tuple(s.name for s in STOPPING_SIGNALS)


@contextmanager
def stop_on_signals(stop: threading.Event) -> Iterator[Callable[[], str]]:
    """While inside, each stopping signal sets `stop`; yields the stop reason's getter."""
    reason = {"text": "stopped"}

    def on_signal(signum: int, _frame: object) -> None:
        reason["text"] = f"interrupted by {signal.Signals(signum).name}"
        stop.set()

    previous = {s: signal.signal(s, on_signal) for s in STOPPING_SIGNALS}
    try:
        yield lambda: reason["text"]
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
