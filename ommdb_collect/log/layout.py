"""Where a session's logs live and what they are called (DESIGN.md 3, 9).

`DATA/raw/<participant>/<session>.mcap` is the robot's log; another host's share of the same
session is `<session>.<host>.mcap`; `collect recover` writes `<name>.recovered.mcap` beside a
broken one, and the copy stands in for it."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from ommdb_collect.log.errors import SessionIdError
from ommdb_collect.log.vocabulary import CADENCES, CONDITIONS, EXTENSION_CONDITIONS

PARTICIPANT_RE = re.compile(r"[A-Za-z0-9]{1,16}")
SESSION_RE = re.compile(
    r"(?P<participant>[A-Za-z0-9]{1,16})_(?P<condition>[a-z-]+)_(?P<cadence>\d+)"
    r"(?:_r(?P<take>[2-9]|[1-9]\d+))?"
)
HOST_RE = re.compile(r"[A-Za-z0-9-]{1,63}")
RECOVERED = ".recovered"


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
        known = m and m["condition"] in (*CONDITIONS, *EXTENSION_CONDITIONS)
        if not known or m["cadence"] not in CADENCES:
            raise SessionIdError(
                f"malformed session id {text!r}; use <participant>_<condition>_<cadence>[_rN], "
                "e.g. 101_breathing-lap_4444"
            )
        return cls(m["participant"], m["condition"], m["cadence"], int(m["take"] or 1))


def raw_dir(data_dir: Path, participant: str) -> Path:
    return data_dir / "raw" / participant


def log_name(session: SessionId, host: str | None = None) -> str:
    return f"{session}.{host}.mcap" if host else f"{session}.mcap"


def clean_host(name: str) -> str:
    """A host name as it may appear in a file name and in metadata: the short name with
    anything but letters, digits and '-' replaced."""
    cleaned = re.sub(r"[^A-Za-z0-9-]", "-", name.split(".")[0])[:63].strip("-")
    return cleaned or "host"


def recovered_path(path: Path) -> Path:
    return path.with_name(f"{path.stem}{RECOVERED}{path.suffix}")


def is_recovered(path: Path) -> bool:
    return path.name.endswith(f"{RECOVERED}{path.suffix}")


def session_files(data_dir: Path, session: SessionId) -> list[Path]:
    """The robot's log first, then any other hosts' `<session>.<host>.mcap`; where
    `collect recover` made a `.recovered.mcap` copy of a log, the copy stands in for it."""
    folder = raw_dir(data_dir, session.participant)
    main = folder / log_name(session)
    others = sorted(p for p in folder.glob(f"{session}.*.mcap") if not is_recovered(p))
    logs = ([main] if main.exists() else []) + others
    return [recovered_path(p) if recovered_path(p).exists() else p for p in logs]


def list_sessions(data_dir: Path) -> list[SessionId]:
    """Every session with at least one log under DATA/raw, in name order."""
    found = set()
    for path in (data_dir / "raw").glob("*/*.mcap"):
        stem = path.name.split(".")[0]
        if is_recovered(path) or not SESSION_RE.fullmatch(stem):
            continue
        try:
            found.add(SessionId.parse(stem))
        except SessionIdError:
            continue  # a file that only looks like a session log
    return sorted(found, key=str)
