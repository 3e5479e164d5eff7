"""The one read model of a recorded session: every reader (Label Studio tasks, agreement,
the release, verify) goes through `load_session`.

A session may be recorded by several hosts, each writing its own log with the same session
id (DESIGN.md 4). `load_session` opens each log once, decodes every message once, and gives
each stream as NumPy arrays on the realtime clock (each sample's `publish_time`).

Rules, in one place:
- **One host per stream.** Each stream comes from the host that recorded most of its samples
  (ties: the robot, whose log is listed first). Two hosts' samples of one sensor are never
  interleaved, so a belt recorded on the laptop wins over a stray belt on the robot.
- **Time zero** (`origin_ns`) is the start of recording on the robot (its log's `started_ns`).
- **Cues**: a cue lasts until the next one, the last one for its planned duration, then no
  cue (`NO_CUE`). Label Studio tasks and the release both use `cue_timeline()`.
- Logs of several hosts are merged only when every one of them was recorded with chrony
  synchronised; logs of different sessions are never merged.
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ommdb_collect.log import topics
from ommdb_collect.log.errors import LogError, MissingStreamError, UnsynchronisedClockError
from ommdb_collect.log.layout import SessionId, session_files
from ommdb_collect.log.metadata import TRUTH_RECORD, SessionMetadata
from ommdb_collect.log.reader import LogMessage, SessionLog, stream_messages
from ommdb_collect.log.records import (
    BeltRecord,
    CameraFrameRecord,
    CueRecord,
    EstimateRecord,
    EventRecord,
    ImuRecord,
    MotorRecord,
)
from ommdb_collect.log.vocabulary import NO_CUE, PHASES

# stream name -> the record its messages hold, which names the columns a stream keeps
SAMPLED = {
    "belt": BeltRecord,
    "imu": ImuRecord,
    "motor": MotorRecord,
    "estimate": EstimateRecord,  # with `collect run --estimator`
}
STREAMS: dict[str, tuple[str, tuple[str, ...]]] = {
    **{name: (record.topic, record.columns) for name, record in SAMPLED.items()},
    "camera": (topics.CAMERA, ("frame",)),  # the frame's index in `Session.frames`
}
_TOPIC_STREAM = {topic: name for name, (topic, _) in STREAMS.items()}
_DECODE = {record.topic: record.decode_columns for record in SAMPLED.values()}


@dataclass(frozen=True)
class Stream:
    name: str
    host: str
    columns: tuple[str, ...]
    times_ns: np.ndarray  # int64 realtime ns, non-decreasing
    values: np.ndarray  # float, one row per sample, one column per name in `columns`

    def column(self, name: str) -> np.ndarray:
        return self.values[:, self.columns.index(name)]

    def __len__(self) -> int:
        return len(self.times_ns)


@dataclass(frozen=True)
class CueTimeline:
    """Cued phase codes (index into PHASES) over time: each cue from its actual start until
    the next, the last one for its planned duration; NO_CUE before the first and after."""

    starts_ns: np.ndarray
    ends_ns: np.ndarray
    codes: np.ndarray

    @classmethod
    def from_cues(cls, cues: list[CueRecord]) -> CueTimeline:
        ordered = sorted(cues, key=lambda c: c.actual_start_ns)
        starts = np.array([c.actual_start_ns for c in ordered], dtype=np.int64)
        last_end = (
            [ordered[-1].actual_start_ns + round(ordered[-1].planned_duration_s * 1e9)]
            if ordered
            else []
        )
        ends = np.concatenate([starts[1:], np.array(last_end, dtype=np.int64)])
        codes = np.array([PHASES.index(c.phase) for c in ordered], dtype=int)
        return cls(starts, ends, codes)

    def at(self, times_ns: np.ndarray) -> np.ndarray:
        out = np.full(len(times_ns), NO_CUE, dtype=int)
        if len(self.starts_ns) == 0:
            return out
        which = np.searchsorted(self.starts_ns, times_ns, side="right") - 1
        inside = (which >= 0) & (times_ns < self.ends_ns[np.clip(which, 0, None)])
        out[inside] = self.codes[which[inside]]
        return out


@dataclass(frozen=True)
class TimedEvent:
    time_ns: int  # when it was logged (log time)
    host: str
    event: EventRecord


@dataclass(frozen=True)
class HostLog:
    path: Path
    metadata: SessionMetadata

    @property
    def host(self) -> str:
        return self.metadata.host


@dataclass
class Session:
    id: SessionId
    logs: list[HostLog]  # the robot's first
    streams: dict[str, Stream]
    cues: list[CueRecord]
    events: list[TimedEvent]
    frames: list[bytes | None] | None = None  # camera JPEGs in stream order, when asked for
    truth: list[dict] | None = None  # the fake participant's phases (fake rig only)
    hosts_seen: list[str] = field(default_factory=list)

    @property
    def metadata(self) -> SessionMetadata:
        """The robot's metadata: what the session was and how it ended."""
        return self.logs[0].metadata

    @property
    def origin_ns(self) -> int:
        return self.metadata.started_ns

    def stream(self, name: str) -> Stream:
        """A stream that must be there: a missing or empty one is a LogError."""
        s = self.streams.get(name)
        if s is None or len(s) == 0:
            files = ", ".join(log.path.name for log in self.logs)
            raise MissingStreamError(f"session {self.id}: no {name} samples in {files}")
        return s

    def cue_timeline(self) -> CueTimeline:
        return CueTimeline.from_cues(self.cues)

    def seconds(self, times_ns: np.ndarray) -> np.ndarray:
        """Seconds from the origin: the time base of labels and Label Studio tasks."""
        return (np.asarray(times_ns) - self.origin_ns) / 1e9


def load_session(data_dir: Path, session: SessionId, frames: bool = False) -> Session:
    paths = session_files(data_dir, session)
    if not paths:
        raise LogError(f"{data_dir}: no log of session {session}")
    return read_session(paths, frames)


class _Collected:
    """What the messages of a session's logs hold, gathered by host as they are read."""

    def __init__(self, frames: bool, frames_every: int = 1) -> None:
        self.frames = frames
        self.frames_every = frames_every  # keep every n-th JPEG, None for the others
        self.samples: dict[tuple[str, str], tuple[list[int], list[list[float]]]] = {}
        self.jpegs: dict[str, list[tuple[int, bytes]]] = {}
        self.cues: list[CueRecord] = []
        self.events: list[TimedEvent] = []

    def add(self, path: Path, host: str, messages: Iterable[LogMessage]) -> None:
        for m in messages:
            if m.topic == topics.CAMERA:
                times, _ = self.samples.setdefault((host, "camera"), ([], []))
                times.append(m.publish_time_ns)
                if self.frames:
                    kept = self.jpegs.setdefault(host, [])
                    jpeg = None
                    if len(kept) % self.frames_every == 0:
                        jpeg = CameraFrameRecord.decode_jpeg(m.data)
                    kept.append((m.publish_time_ns, jpeg))
                continue
            data = _json(path, m.data)
            if m.topic == topics.CUE:
                self.cues.append(CueRecord.from_payload(data))
            elif m.topic == topics.EVENT:
                self.events.append(TimedEvent(m.log_time_ns, host, EventRecord.from_payload(data)))
            elif m.topic in _TOPIC_STREAM:
                times, values = self.samples.setdefault((host, _TOPIC_STREAM[m.topic]), ([], []))
                times.append(m.publish_time_ns)
                values.append(_DECODE[m.topic](data))

    def session(self, logs: list[HostLog], truth: list[dict] | None) -> Session:
        streams = _streams(logs, self.samples)
        kept = None
        if self.frames and "camera" in streams:
            chosen = sorted(self.jpegs.get(streams["camera"].host, []), key=lambda f: f[0])
            kept = [jpeg for _, jpeg in chosen]
        return Session(
            SessionId.parse(logs[0].metadata.session_id),
            logs,
            streams,
            sorted(self.cues, key=lambda c: c.actual_start_ns),
            sorted(self.events, key=lambda e: e.time_ns),
            kept,
            truth,
            [log.host for log in logs],
        )


def read_session(paths: list[Path], frames: bool = False) -> Session:
    """The session recorded in `paths` (the robot's log first); `frames` keeps the JPEGs."""
    logs: list[HostLog] = []
    collected = _Collected(frames)
    truth = None
    for path in paths:
        with SessionLog(path) as log:
            meta = log.metadata
            if meta is None:
                raise LogError(f"{path}: no session metadata; run `collect recover {path}`")
            logs.append(HostLog(Path(path), meta))
            _check(logs)
            truth = truth if truth is not None else _truth(log)
            collected.add(path, meta.host, log.messages(decode=False, ordered=False))
    return collected.session(logs, truth)


def session_so_far(path: Path, metadata: SessionMetadata, frames_every: int = 0) -> Session:
    """A log still being written, before it is finished: what its flushed chunks hold. The
    verdict reads the session this way, before the end record is written. With
    `frames_every` = n, every n-th camera frame is kept (the others are None)."""
    collected = _Collected(frames_every > 0, max(1, frames_every))
    collected.add(path, metadata.host, stream_messages(path))
    return collected.session([HostLog(Path(path), metadata)], None)


def _json(path: Path, data: bytes) -> dict:
    try:
        return json.loads(data)
    except ValueError as e:
        raise LogError(f"{path}: a message is not valid JSON ({e})") from e


def _truth(log: SessionLog) -> list[dict] | None:
    record = log.metadata_record(TRUTH_RECORD)
    return json.loads(record["phases"]) if record else None


def _check(logs: list[HostLog]) -> None:
    ids = {log.metadata.session_id for log in logs}
    if len(ids) > 1:
        raise LogError(f"logs of different sessions cannot be merged: {', '.join(sorted(ids))}")
    if len(logs) > 1:
        for log in logs:
            if not log.metadata.clock_synchronised:
                raise UnsynchronisedClockError(
                    f"{log.path}: recorded on {log.host} with an unsynchronised clock; its "
                    "times cannot be merged with another host's (DESIGN.md 4)"
                )


def _streams(logs: list[HostLog], samples: dict) -> dict[str, Stream]:
    """Each stream from the host with most of its samples; ties go to the earlier log."""
    order = {log.host: i for i, log in enumerate(logs)}
    counts = Counter({key: len(times) for key, (times, _) in samples.items()})
    streams: dict[str, Stream] = {}
    for name, (_, columns) in STREAMS.items():
        candidates = [(host, n) for (host, s), n in counts.items() if s == name]
        if not candidates:
            continue
        host, _ = min(candidates, key=lambda hn: (-hn[1], order.get(hn[0], 0)))
        times, values = samples[(host, name)]
        t = np.array(times, dtype=np.int64)
        order_idx = np.argsort(t, kind="stable")
        if name == "camera":
            v = np.arange(len(t), dtype=float)[:, None]
        else:
            v = np.array(values, dtype=float).reshape(len(t), len(columns))[order_idx]
        streams[name] = Stream(name, host, columns, t[order_idx], v)
    return streams
