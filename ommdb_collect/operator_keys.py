"""Keys the operator presses during a session: `m` logs an operator mark, a session event
with a note ("participant coughed" can be written down against its mark number later)."""

from __future__ import annotations

import os
import select
import termios
import threading
import tty
from collections.abc import Callable
from typing import Any

MARK_KEY = b"m"


class OperatorMarks:
    """Reads single keys from a terminal in cbreak mode on a thread of its own, while a
    session runs; leaves the terminal as it found it."""

    def __init__(
        self,
        post: Callable[..., None],
        elapsed_s: Callable[[], float],
        fd: int | None = None,
    ) -> None:
        self.post = post  # Recorder.event
        self.elapsed_s = elapsed_s
        self.fd = fd
        self.marks = 0
        self._stop = threading.Event()
        self._saved: Any = None
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        if self.fd is None or not os.isatty(self.fd):
            return
        self._saved = termios.tcgetattr(self.fd)
        tty.setcbreak(self.fd)
        self._thread = threading.Thread(target=self._loop, name="operator-keys", daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self.fd], [], [], 0.2)
            if not ready:
                continue
            key = os.read(self.fd, 1)
            if not key:
                return
            if key.lower() == MARK_KEY:
                self.marks += 1
                at = self.elapsed_s()
                self.post(
                    "mark",
                    f"operator mark {self.marks} at {at:.1f} s",
                    number=self.marks,
                    note="pressed m in the live view",
                )

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(1.0)
        if self._saved is not None:
            termios.tcsetattr(self.fd, termios.TCSADRAIN, self._saved)
            self._saved = None
