"""Speakers that play the protocol's chimes."""

from __future__ import annotations

import re
import shutil
import subprocess
import threading

from devices.base import DeviceError, NoticeBoard


class AplaySpeaker:
    """Plays chimes through ALSA's `aplay` (alsa-utils), as raw 16-bit mono PCM on stdin.

    Each chime gets its own short-lived aplay process fed by a daemon thread, so `play`
    returns at once and a chime may overlap the tail of the one before. `open` plays 50 ms
    of silence and waits for it, so a card that is missing, busy or named wrongly fails
    before the session, not as chimes that never sound (each would only be a warning)."""

    SILENCE_S = 0.05
    RATE = 48000

    name = "speaker"

    def __init__(self, device: str = "default") -> None:
        self.device = device
        self.notices = NoticeBoard()
        self._exe: str | None = None

    def open(self) -> str:
        self._exe = shutil.which("aplay")
        if self._exe is None:
            raise DeviceError("speaker: aplay not found; sudo apt install alsa-utils")
        silence = bytes(2 * round(self.SILENCE_S * self.RATE))
        try:
            done = subprocess.run(
                self._args(self.RATE), input=silence, capture_output=True, timeout=5, check=False
            )
        except (OSError, subprocess.TimeoutExpired) as e:
            raise DeviceError(f"speaker: aplay on {self.device} did not finish ({e})") from e
        if done.returncode != 0:
            lines = done.stderr.decode(errors="replace").strip().splitlines()
            raise DeviceError(
                f"speaker: {self.device} cannot play ({lines[0] if lines else done.returncode}); "
                "`aplay -L` lists the cards: set [speaker] device to plughw:CARD=<name>"
            )
        played = f"played {self.SILENCE_S * 1000:.0f} ms of silence on {self.device}"
        if re.fullmatch(r"(plug)?hw:\d+(,\d+)?", self.device):
            played += "; name the card (plughw:CARD=<name>): card numbers change with USB"
        return played

    def _args(self, sample_rate: int) -> list[str]:
        return [
            self._exe or "aplay",
            "-q",
            "-D",
            self.device,
            "-t",
            "raw",
            "-f",
            "S16_LE",
            "-r",
            str(sample_rate),
            "-c",
            "1",
        ]

    def play(self, chime) -> None:
        threading.Thread(
            target=self._feed,
            args=(chime.name, self._args(chime.sample_rate), chime.pcm16()),
            daemon=True,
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
