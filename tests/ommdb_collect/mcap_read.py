"""Reads logs back with the plain `mcap` reader and nothing of ours, as an independent check."""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

from mcap.reader import make_reader


def read_raw(path: Path):
    """({topic: [(sequence, log_time, publish_time, data bytes)]}, [metadata dicts], summary)."""
    by_topic = defaultdict(list)
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        for _schema, channel, message in reader.iter_messages(log_time_order=False):
            by_topic[channel.topic].append(
                (message.sequence, message.log_time, message.publish_time, message.data)
            )
        metadata = [dict(m.metadata) for m in reader.iter_metadata() if m.name == "session"]
    return by_topic, metadata, summary


def json_payloads(rows):
    return [json.loads(r[3]) for r in rows]


def ns(t: dict) -> int:
    """A time in a JSON payload, Foxglove's {sec, nsec}, as ns."""
    return t["sec"] * 1_000_000_000 + t["nsec"]


def cue_ns(cue: dict) -> tuple[int, int]:
    """(planned, actual) start of a cue payload, in ns."""
    return ns(cue["planned_start"]), ns(cue["actual_start"])


def events(rows) -> list[dict]:
    """/session/event payloads (foxglove.Log) as {kind, message, fields: {key: value}}."""
    out = []
    for log in json_payloads(rows):
        fields = {kv["key"]: json.loads(kv["value"]) for kv in log["fields"]}
        out.append({"kind": log["name"], "message": log["message"], "fields": fields})
    return out
