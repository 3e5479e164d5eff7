"""Creating a session's log file: the next free take, created exclusively, 0600 in 0700
folders; nothing is ever overwritten (DESIGN.md 3, 9)."""

from __future__ import annotations

import socket
from pathlib import Path
from typing import BinaryIO

from ommdb_collect.errors import UsageError
from ommdb_collect.log.layout import (
    HOST_RE,
    PARTICIPANT_RE,
    SessionId,
    clean_host,
    log_name,
    raw_dir,
)
from ommdb_collect.log.private_files import create_private, private_folder


def check_participant(value: str) -> str:
    if not PARTICIPANT_RE.fullmatch(value):
        raise UsageError(
            f"malformed participant id {value!r}; use 1-16 letters or digits, e.g. 101"
        )
    return value


def check_host(host: str) -> str:
    if not HOST_RE.fullmatch(host):
        raise UsageError(f"malformed host name {host!r}; use letters, digits and '-'")
    return host


def host_name() -> str:
    """This host's name as it appears in file names and metadata."""
    return clean_host(socket.gethostname())


def _folder(data_dir: Path, participant: str) -> Path:
    """DATA/raw/<participant>/, each folder this makes private whatever the umask."""
    return private_folder(raw_dir(data_dir, participant))


def _create(path: Path) -> BinaryIO:
    return create_private(path, "wb")


def create_host_log(
    data_dir: Path, session: SessionId, host: str
) -> tuple[SessionId, Path, BinaryIO]:
    """Open `<session>.<host>.mcap` for a second recording host; it must not exist yet."""
    check_host(host)
    path = _folder(data_dir, session.participant) / log_name(session, host)
    return session, path, _create(path)


def create_log(
    data_dir: Path, participant: str, condition: str, cadence: str, host: str | None = None
) -> tuple[SessionId, Path, BinaryIO]:
    """Open a new log for the next free take of this session, created exclusively so that a
    second recorder racing for the same name gets the take after it."""
    folder = _folder(data_dir, participant)
    take = 1
    while True:
        session = SessionId(participant, condition, cadence, take)
        path = folder / log_name(session, host)
        try:
            return session, path, _create(path)
        except FileExistsError:
            take += 1
