"""Session ids and where their logs live (DESIGN.md 3, 9); nothing is ever overwritten."""

from __future__ import annotations

import os
import re
import socket
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from protocols.cadence import CADENCE_NAMES
from protocols.conditions import CONDITIONS

PARTICIPANT_RE = re.compile(r"[A-Za-z0-9]{1,16}")
SESSION_RE = re.compile(
    r"(?P<participant>[A-Za-z0-9]{1,16})_(?P<condition>[a-z-]+)_(?P<cadence>\d+)(?:_r(?P<take>[2-9]|[1-9]\d+))?"
)
HOST_RE = re.compile(r"[A-Za-z0-9-]{1,63}")


def check_participant(value: str) -> str:
    if not PARTICIPANT_RE.fullmatch(value):
        raise ValueError(
            f"malformed participant id {value!r}; use 1-16 letters or digits, e.g. 101"
        )
    return value


@dataclass(frozen=True)
class SessionId:
    participant: str
    condition: str
    cadence: str
    take: int = 1

    def __str__(self) -> str:
        base = f"{self.participant}_{self.condition}_{self.cadence}"
        return base if self.take == 1 else f"{base}_r{self.take}"

    @classmethod
    def parse(cls, text: str) -> SessionId:
        m = SESSION_RE.fullmatch(text)
        if not m or m["condition"] not in CONDITIONS or m["cadence"] not in CADENCE_NAMES:
            raise ValueError(
                f"malformed session id {text!r}; use <participant>_<condition>_<cadence>[_rN], "
                "e.g. 101_breathing-lap_4444"
            )
        return cls(m["participant"], m["condition"], m["cadence"], int(m["take"] or 1))


def raw_dir(data_dir: Path, participant: str) -> Path:
    return data_dir / "raw" / participant


def log_name(session: SessionId, host: str | None = None) -> str:
    return f"{session}.{host}.mcap" if host else f"{session}.mcap"


def host_name() -> str:
    """This host's name as it may appear in a file name."""
    name = socket.gethostname().split(".")[0]
    cleaned = re.sub(r"[^A-Za-z0-9-]", "-", name)[:63].strip("-")
    return cleaned or "host"


def create_host_log(
    data_dir: Path, session: SessionId, host: str
) -> tuple[SessionId, Path, BinaryIO]:
    """Open `<session>.<host>.mcap` for a second recording host; it must not exist yet."""
    if not HOST_RE.fullmatch(host):
        raise ValueError(f"malformed host name {host!r}; use letters, digits and '-'")
    folder = raw_dir(data_dir, session.participant)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / log_name(session, host)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    return session, path, os.fdopen(fd, "wb")


def create_log(
    data_dir: Path, participant: str, condition: str, cadence: str, host: str | None = None
) -> tuple[SessionId, Path, BinaryIO]:
    """Open a new log for the next free take of this session, created exclusively so that a
    second recorder racing for the same name gets the take after it."""
    folder = raw_dir(data_dir, participant)
    folder.mkdir(parents=True, exist_ok=True)
    take = 1
    while True:
        session = SessionId(participant, condition, cadence, take)
        path = folder / log_name(session, host)
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            take += 1
            continue
        return session, path, os.fdopen(fd, "wb")
