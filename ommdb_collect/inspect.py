"""Per-channel statistics of a session log: what `collect inspect` shows."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from typing import Any

from ommdb_collect.log.rates import mean_rate_hz
from ommdb_collect.log.reader import SessionLog
from ommdb_collect.log.records import EventRecord
from ommdb_collect.log.topics import EVENT


@dataclass
class ChannelReport:
    topic: str
    count: int = 0
    mean_rate_hz: float = 0.0
    largest_gap_s: float = 0.0
    sequence_gaps: int = 0  # sequence numbers missing between the first and the last
    first_ns: int | None = None
    last_ns: int | None = None

    @property
    def span_s(self) -> float:
        if self.first_ns is None or self.last_ns is None:
            return 0.0
        return (self.last_ns - self.first_ns) / 1e9


@dataclass
class _Running:
    count: int = 0
    first: int | None = None
    last: int | None = None
    largest_gap: int = 0
    min_seq: int | None = None
    max_seq: int | None = None


def inspect_log(log: SessionLog) -> dict[str, Any]:
    running = {topic: _Running() for topic in log.topics}
    stalls = []
    for m in log.messages(decode=False):
        if m.topic == EVENT:
            event = EventRecord.from_payload(json.loads(m.data))
            if event.kind == "stall":
                stalls.append(
                    {
                        "device": event.fields.get("device"),
                        "duration_s": event.fields.get("duration_s"),
                    }
                )
        r = running[m.topic]
        if r.last is not None:
            r.largest_gap = max(r.largest_gap, m.publish_time_ns - r.last)
        r.first = m.publish_time_ns if r.first is None else min(r.first, m.publish_time_ns)
        r.last = m.publish_time_ns if r.last is None else max(r.last, m.publish_time_ns)
        r.min_seq = m.sequence if r.min_seq is None else min(r.min_seq, m.sequence)
        r.max_seq = m.sequence if r.max_seq is None else max(r.max_seq, m.sequence)
        r.count += 1
    channels = []
    for topic, r in running.items():
        report = ChannelReport(topic, r.count, first_ns=r.first, last_ns=r.last)
        report.largest_gap_s = r.largest_gap / 1e9
        report.mean_rate_hz = mean_rate_hz(r.count, r.first, r.last)
        if r.min_seq is not None and r.max_seq is not None:
            report.sequence_gaps = (r.max_seq - r.min_seq + 1) - r.count
        channels.append(report)
    metadata = log.metadata
    return {
        "file": str(log.path),
        "channels": [asdict(c) | {"span_s": c.span_s} for c in channels],
        "stalls": stalls,
        "metadata": asdict(metadata) if metadata else None,
    }
