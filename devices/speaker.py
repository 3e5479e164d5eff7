"""Speakers that play the protocol's chimes."""

from __future__ import annotations

import shutil
import subprocess
import threading

from devices.base import DeviceError, NoticeBoard


class AplaySpeaker:
    """Plays chimes through ALSA's `aplay` (alsa-utils), as raw 16-bit mono PCM on stdin.

    Each chime gets its own short-lived aplay process fed by a daemon thread, so `play`
    returns at once and a chime may overlap the tail of the one before."""

    name = "speaker"

    def __init__(self, device: str = "default") -> None:
        self.device = device
        self.notices = NoticeBoard()
        self._exe: str | None = None

    def open(self) -> None:
        self._exe = shutil.which("aplay")
        if self._exe is None:
            raise DeviceError("speaker: aplay not found; sudo apt install alsa-utils")

    def play(self, chime) -> None:
        args = [
            self._exe or "aplay",
            "-q",
            "-D",
            self.device,
            "-t",
            "raw",
            "-f",
            "S16_LE",
            "-r",
            str(chime.sample_rate),
            "-c",
            "1",
        ]
        threading.Thread(
            target=self._feed, args=(chime.name, args, chime.pcm16()), daemon=True
        ).start()

    def _feed(self, name: str, args: list[str], pcm: bytes) -> None:
        """A chime that cannot play must not stop the session; it is noted in the log."""
        try:
            done = subprocess.run(args, input=pcm, capture_output=True, timeout=10, check=False)
        except (OSError, subprocess.TimeoutExpired) as e:
            self.notices.post("warning", f"chime {name} did not play ({e})")
            return
        if done.returncode != 0:
            detail = done.stderr.decode(errors="replace").strip().splitlines()
            self.notices.post(
                "warning", f"chime {name} did not play ({detail[0] if detail else done.returncode})"
            )

    def close(self) -> None:
        pass
