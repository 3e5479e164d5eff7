"""`collect recover`: a valid, indexed copy of a log cut off by a crash or a full disk.

The writer closes a chunk every second, so a cut-off log holds every whole chunk written
before the cut. The stream reader walks the records in order until the damage; schemas,
channels, messages and metadata read up to there go into a new file beside the old one,
which is never changed.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from ommdb_collect.log.errors import CORRUPT_LOG, LogError
from ommdb_collect.log.layout import recovered_path
from ommdb_collect.log.metadata import RECORD_NAME
from ommdb_collect.log.writer import PROFILE


@dataclass
class Recovery:
    source: Path
    output: Path
    messages: int
    damaged_at: str | None  # what stopped the reading, None if the file ended cleanly


def recover(path: Path) -> Recovery:
    output = recovered_path(path)
    if output.exists():
        raise LogError(f"{output} exists; nothing is overwritten, move it away first")
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[Message] = []
    metadata: list[Metadata] = []
    damage = None
    try:
        with path.open("rb") as f:
            for record in StreamReader(f, validate_crcs=True).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    messages.append(record)
                elif isinstance(record, Metadata):
                    metadata.append(record)
    except OSError as e:
        raise LogError(f"{path}: cannot read ({e.strerror}); check the path") from e
    except CORRUPT_LOG as e:
        damage = f"{type(e).__name__}: {e}" if str(e) else type(e).__name__
    if not channels:
        raise LogError(f"{path}: nothing recoverable (no channel before the damage)")
    try:
        _write(output, schemas, channels, messages, metadata, damage)
    except OSError as e:  # a full disk, most likely: leave no half copy behind
        output.unlink(missing_ok=True)
        raise LogError(
            f"{output}: cannot write the recovered copy ({e.strerror or e}); free disk space "
            "and run `collect recover` again (the original is untouched)"
        ) from e
    return Recovery(path, output, len(messages), damage)


def _write(output, schemas, channels, messages, metadata, damage) -> None:
    with os.fdopen(os.open(output, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600), "wb") as f:
        writer = Writer(f, compression=CompressionType.ZSTD)
        writer.start(profile=PROFILE, library="ommdb-toolkit recover")
        schema_ids = {
            sid: writer.register_schema(s.name, s.encoding, s.data) for sid, s in schemas.items()
        }
        channel_ids = {
            cid: writer.register_channel(
                c.topic, c.message_encoding, schema_ids.get(c.schema_id, 0), c.metadata
            )
            for cid, c in channels.items()
        }
        for m in sorted(messages, key=lambda m: m.log_time):
            if m.channel_id in channel_ids:
                writer.add_message(
                    channel_ids[m.channel_id], m.log_time, m.data, m.publish_time, m.sequence
                )
        for record in metadata:
            writer.add_metadata(record.name, dict(record.metadata))
        sessions = [r for r in metadata if r.name == RECORD_NAME]
        if sessions and damage is not None:
            last = dict(sessions[-1].metadata)
            if last.get("completed") != "true":
                last["end_reason"] = f"{last.get('end_reason', '')}; log cut off, recovered".lstrip(
                    "; "
                )
            writer.add_metadata(RECORD_NAME, last)
        writer.finish()
