"""Copies of a recorded session log with one thing changed, read with the plain mcap reader
and written with the toolkit's writer, to plant the faults a release build must catch."""

from __future__ import annotations

import io
from collections.abc import Callable
from pathlib import Path

from mcap.reader import SeekingReader, make_reader

from ommdb_collect.log.writer import SessionLogWriter

# (topic, log_time, publish_time, data) -> None to drop the message, or the three to keep
MessageChange = Callable[[str, int, int, bytes], tuple[int, int, bytes] | None]


def copy_log(
    source: Path,
    target: Path,
    change: MessageChange = lambda _topic, t, p, data: (t, p, data),
    metadata: Callable[[dict[str, str]], dict[str, str]] = lambda record: record,
) -> None:
    """`source` copied to `target` (a new file) with each message passed through `change` and
    each `session` metadata record through `metadata`; other records kept as they are."""
    target.parent.mkdir(parents=True, exist_ok=True)
    with source.open("rb") as f, target.open("xb") as out:
        reader = make_reader(f)
        writer = SessionLogWriter(out, sync=lambda _s: None)
        for _schema, channel, m in reader.iter_messages(log_time_order=False):
            kept = change(channel.topic, m.log_time, m.publish_time, m.data)
            if kept is not None:
                writer.write(channel.topic, m.sequence, *kept)
        for record in reader.iter_metadata():
            fields = dict(record.metadata)
            writer.write_record(
                record.name, metadata(fields) if record.name == "session" else fields
            )
        writer.finish()


def renamed(session_id: str, participant: str, **fields: str):
    """A metadata change: the record under a new session id, with `fields` replaced."""

    def apply(record: dict[str, str]) -> dict[str, str]:
        return {**record, "session_id": session_id, "participant": participant, **fields}

    return apply


def zeroed_middle_chunk(log: bytes) -> bytes:
    """256 bytes zeroed inside the middle chunk, which its CRC catches. The middle of the
    file could land in a message index, which no reader of messages looks at: a host-timed
    session's layout once put it there, and the copy was released."""
    summary = SeekingReader(io.BytesIO(log)).get_summary()
    chunk = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    middle = chunk[len(chunk) // 2]
    at = middle.chunk_start_offset + middle.chunk_length // 2
    raw = bytearray(log)
    raw[at : at + 256] = bytes(256)
    return bytes(raw)
