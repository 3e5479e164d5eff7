"""`collect recover`: a valid, indexed copy of a log cut off by a crash or a full disk.

The writer closes a chunk every second, so a cut-off log holds every whole chunk written
before the cut. The stream reader walks the records in order until the damage; schemas,
channels, messages and metadata read up to there go into a new file beside the old one,
which is never changed. Where the damage is early but the summary at the end is whole (a
header overwritten), the index reaches past it, so what it reads is kept when it is more.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from mcap.reader import SeekingReader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from ommdb_collect.log.errors import CORRUPT_LOG, LogError
from ommdb_collect.log.layout import recovered_path
from ommdb_collect.log.metadata import RECORD_NAME
from ommdb_collect.log.private_files import create_private
from ommdb_collect.log.reader import size_limit
from ommdb_collect.log.regular_files import open_regular
from ommdb_collect.log.writer import PROFILE


@dataclass
class Recovery:
    source: Path
    output: Path
    messages: int
    damaged_at: str | None  # what stopped the reading, None if the file ended cleanly


@dataclass
class _Read:
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[Message] = field(default_factory=list)
    metadata: list[Metadata] = field(default_factory=list)
    damage: str | None = None


def recover(path: Path) -> Recovery:
    output = recovered_path(path)
    if output.exists():
        raise LogError(f"{output} exists; nothing is overwritten, move it away first")
    try:
        read = _streamed(path)
        if read.damage is not None:
            indexed = _indexed(path)
            if indexed is not None and len(indexed.messages) > len(read.messages):
                indexed.damage = f"{read.damage}; read through the index instead"
                read = indexed
    except OSError as e:
        raise LogError(f"{path}: cannot read ({e.strerror}); check the path") from e
    if not read.channels:
        raise LogError(f"{path}: nothing recoverable (no channel before the damage)")
    try:
        _write(output, read)
    except OSError as e:  # a full disk, most likely: leave no half copy behind
        output.unlink(missing_ok=True)
        raise LogError(
            f"{output}: cannot write the recovered copy ({e.strerror or e}); free disk space "
            "and run `collect recover` again (the original is untouched)"
        ) from e
    return Recovery(path, output, len(read.messages), read.damage)


def _streamed(path: Path) -> _Read:
    """The records from the start up to the damage."""
    read = _Read()
    with open_regular(path) as f:
        try:
            records = StreamReader(f, validate_crcs=True, record_size_limit=size_limit(f)).records
            for record in records:
                if isinstance(record, Schema):
                    read.schemas[record.id] = record
                elif isinstance(record, Channel):
                    read.channels[record.id] = record
                elif isinstance(record, Message):
                    read.messages.append(record)
                elif isinstance(record, Metadata):
                    read.metadata.append(record)
        except CORRUPT_LOG as e:
            read.damage = f"{type(e).__name__}: {e}" if str(e) else type(e).__name__
    return read


def _indexed(path: Path) -> _Read | None:
    """Every message the summary's index reaches, or None when the index cannot be read whole.
    The copy still says where the stream broke: the file is damaged even so."""
    read = _Read()
    with open_regular(path) as f:
        try:
            reader = SeekingReader(f, validate_crcs=True, record_size_limit=size_limit(f))
            for schema, channel, message in reader.iter_messages(log_time_order=False):
                if schema is not None:
                    read.schemas[schema.id] = schema
                read.channels[channel.id] = channel
                read.messages.append(message)
            read.metadata = list(reader.iter_metadata())
        except CORRUPT_LOG:
            return None
    return read


def _write(output: Path, read: _Read) -> None:
    schemas, channels, messages, metadata, damage = (
        read.schemas,
        read.channels,
        read.messages,
        read.metadata,
        read.damage,
    )
    with create_private(output, "wb") as f:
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
