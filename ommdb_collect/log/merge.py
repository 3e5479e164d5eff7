"""One session recorded by several hosts (the robot, and the belt on a laptop): each host
writes its own log with the same session id, and readers merge them on the realtime clock.

Realtime stamps from two hosts agree only as well as their clocks do, so logs are merged only
when every one of them was recorded with chrony synchronised (DESIGN.md 4).
"""

from __future__ import annotations

import heapq
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

from ommdb_collect.log.metadata import SessionMetadata
from ommdb_collect.log.reader import LogError, LogMessage, SessionLog
from ommdb_collect.log.recover import is_recovered, recovered_path
from ommdb_collect.session import SessionId, log_name, raw_dir


@dataclass(frozen=True)
class HostMessage:
    host: str
    message: LogMessage


def session_files(data_dir: Path, session: SessionId) -> list[Path]:
    """The robot's log first, then any other hosts' `<session>.<host>.mcap`; where
    `collect recover` made a `.recovered.mcap` copy of a log, the copy stands in for it."""
    folder = raw_dir(data_dir, session.participant)
    main = folder / log_name(session)
    others = sorted(p for p in folder.glob(f"{session}.*.mcap") if not is_recovered(p))
    logs = ([main] if main.exists() else []) + others
    return [recovered_path(p) if recovered_path(p).exists() else p for p in logs]


class MergedSession:
    def __init__(self, paths: Iterable[Path]) -> None:
        self.logs = [SessionLog(p) for p in paths]
        if not self.logs:
            raise LogError("no logs to merge")
        try:
            self.metadata = [self._metadata(log) for log in self.logs]
            self._check()
        except LogError:
            self.close()
            raise

    @staticmethod
    def _metadata(log: SessionLog) -> SessionMetadata:
        meta = log.metadata
        if meta is None:
            raise LogError(f"{log.path}: no session metadata; run `collect recover {log.path}`")
        return meta

    def _check(self) -> None:
        ids = {m.session_id for m in self.metadata}
        if len(ids) > 1:
            raise LogError(f"logs of different sessions cannot be merged: {', '.join(sorted(ids))}")
        if len(self.logs) > 1:
            for log, meta in zip(self.logs, self.metadata, strict=True):
                if not meta.clock_synchronised:
                    raise LogError(
                        f"{log.path}: recorded on {meta.host} with an unsynchronised clock; its "
                        "times cannot be merged with another host's (DESIGN.md 4)"
                    )

    def __enter__(self) -> MergedSession:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    def close(self) -> None:
        for log in self.logs:
            log.close()

    @property
    def hosts(self) -> list[str]:
        return [m.host for m in self.metadata]

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[HostMessage]:
        """Every host's messages in one realtime (log time) order."""
        wanted = list(topics) if topics is not None else None
        streams = [
            (HostMessage(meta.host, m) for m in log.messages(wanted))
            for log, meta in zip(self.logs, self.metadata, strict=True)
        ]
        yield from heapq.merge(*streams, key=lambda hm: hm.message.log_time_ns)
