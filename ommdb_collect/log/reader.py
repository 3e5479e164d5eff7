"""Reads session logs with the plain `mcap` seeking reader: messages, decoded payloads and the
final `session` metadata record."""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

from mcap.reader import SeekingReader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoderFactory

from ommdb_collect.log.errors import CORRUPT_LOG, LogError
from ommdb_collect.log.metadata import RECORD_NAME, SessionMetadata
from ommdb_collect.log.regular_files import open_regular


@dataclass(frozen=True)
class LogMessage:
    topic: str
    sequence: int
    log_time_ns: int
    publish_time_ns: int
    data: Any  # a dict for JSON channels, a protobuf message for the camera


GROWING_RECORD_LIMIT = 256 << 20  # a chunk holds about a second of a session


def size_limit(f: BinaryIO) -> int:
    """No record is longer than its file: a damaged length field fails as corruption, where
    the readers' default limit (4 GiB) would have them allocate it first."""
    return max(1, os.fstat(f.fileno()).st_size)


class SessionLog:
    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        try:
            self._file = open_regular(self.path)
        except OSError as e:
            raise LogError(f"{self.path}: cannot open ({e.strerror}); check the path") from e
        self._decoders: dict[int, Any] = {}
        try:
            self._reader = SeekingReader(
                self._file, validate_crcs=True, record_size_limit=size_limit(self._file)
            )
            self.summary = self._reader.get_summary()
        except (*CORRUPT_LOG, OSError) as e:  # OSError: shorter than a footer
            self.close()
            raise LogError(
                f"{self.path}: not a complete MCAP log ({e}); run `collect recover {self.path}`"
            ) from e
        if self.summary is None:
            self.close()
            raise LogError(f"{self.path}: log has no summary; run `collect recover {self.path}`")

    def __enter__(self) -> SessionLog:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._file.close()

    @property
    def topics(self) -> list[str]:
        return sorted(ch.topic for ch in self.summary.channels.values())

    def message_counts(self) -> dict[str, int]:
        stats = self.summary.statistics
        counts = stats.channel_message_counts if stats else {}
        return {ch.topic: counts.get(cid, 0) for cid, ch in self.summary.channels.items()}

    @property
    def metadata(self) -> SessionMetadata | None:
        """The last `session` record: the final one, or the opening one if the log was cut."""
        record = self.metadata_record(RECORD_NAME)
        if record is None:
            return None
        try:
            return SessionMetadata.from_record(record)
        except (TypeError, ValueError) as e:
            raise LogError(f"{self.path}: malformed session metadata ({e})") from e

    def metadata_record(self, name: str) -> dict[str, str] | None:
        """The last metadata record called `name`, if any."""
        try:
            records = [m for m in self._reader.iter_metadata() if m.name == name]
        except CORRUPT_LOG as e:
            raise LogError(
                f"{self.path}: corrupt metadata ({type(e).__name__}); "
                f"run `collect recover {self.path}`"
            ) from e
        return dict(records[-1].metadata) if records else None

    def messages(
        self, topics: Iterable[str] | None = None, decode: bool = True, ordered: bool = True
    ) -> Iterator[LogMessage]:
        """Messages in log-time order (in file order when not `ordered`: much faster, for
        readers that sort per stream), decoded to dicts (JSON) or protobuf messages unless
        `decode` is false, when `data` holds the raw bytes."""
        wanted = list(topics) if topics is not None else None
        try:
            for schema, channel, message in self._reader.iter_messages(
                topics=wanted, log_time_order=ordered
            ):
                data = message.data
                if decode:
                    data = self._decode(schema, channel.message_encoding, data)
                yield LogMessage(
                    channel.topic, message.sequence, message.log_time, message.publish_time, data
                )
        except CORRUPT_LOG as e:
            raise LogError(
                f"{self.path}: corrupt data in the log ({type(e).__name__}: {e}); "
                f"run `collect recover {self.path}`"
            ) from e

    def _decode(self, schema: Schema | None, encoding: str, data: bytes) -> Any:
        if encoding == "json":
            return json.loads(data)
        key = schema.id if schema else 0
        if key not in self._decoders:
            decoder = ProtobufDecoderFactory().decoder_for(encoding, schema)
            if decoder is None:
                raise LogError(f"{self.path}: no decoder for {encoding!r} messages")
            self._decoders[key] = decoder
        return self._decoders[key](data)


def stream_messages(path: Path) -> Iterator[LogMessage]:
    """The messages of a log read front to back, up to where it ends or is damaged: for a
    log still being written, or one cut off, where the seeking reader needs the summary."""
    channels: dict[int, Channel] = {}
    with Path(path).open("rb") as f:
        try:
            limit = max(size_limit(f), GROWING_RECORD_LIMIT)  # the file may grow as it is read
            for record in StreamReader(f, validate_crcs=True, record_size_limit=limit).records:
                if isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message) and record.channel_id in channels:
                    yield LogMessage(
                        channels[record.channel_id].topic,
                        record.sequence,
                        record.log_time,
                        record.publish_time,
                        record.data,
                    )
        except CORRUPT_LOG:
            return  # the end of what was written


def damage(path: Path) -> str | None:
    """What stops a log reading to its end with every chunk's CRC checked, or None when it is
    whole. The metadata sits in the summary, so a log can name itself completed and still
    hold a damaged chunk; this reads the chunks too (without decoding a message)."""
    try:
        with SessionLog(path) as log:
            for _ in log.messages(decode=False, ordered=False):
                pass
    except LogError as e:
        return str(e)
    return None
