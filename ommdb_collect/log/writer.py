"""Writes a session log: zstd-compressed chunks, flushed by the caller at least every second,
and each flush made durable with fsync, so a power cut loses at most about one second."""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import BinaryIO

from mcap.writer import CompressionType, Writer

from ommdb_collect.log.channels import ChannelSpec, channel_specs
from ommdb_collect.log.metadata import RECORD_NAME, SessionMetadata

PROFILE = "ommdb"
# Large enough that chunks close on the flush interval, not on size, in a normal session.
CHUNK_SIZE = 8 * 1024 * 1024


def durable(stream: BinaryIO) -> None:
    """Push Python's buffer to the OS, and the OS's to the disk."""
    stream.flush()
    os.fsync(stream.fileno())


class SessionLogWriter:
    def __init__(self, stream: BinaryIO, sync: Callable[[BinaryIO], None] = durable) -> None:
        self._stream = stream
        self._sync_stream = sync
        self._mcap = Writer(stream, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
        self._mcap.start(profile=PROFILE, library="ommdb-toolkit")
        self._channels: dict[str, int] = {}
        self._specs = {spec.topic: spec for spec in channel_specs()}
        for spec in self._specs.values():
            if not spec.on_demand:
                self._register(spec)
        self.message_count = 0

    def _register(self, spec: ChannelSpec) -> int:
        schema_id = self._mcap.register_schema(
            spec.schema_name, spec.schema_encoding, spec.schema_data
        )
        self._channels[spec.topic] = self._mcap.register_channel(
            spec.topic, spec.message_encoding, schema_id
        )
        return self._channels[spec.topic]

    def write(self, topic: str, sequence: int, log_ns: int, publish_ns: int, data: bytes) -> None:
        channel = self._channels.get(topic)
        if channel is None:
            channel = self._register(self._specs[topic])
        self._mcap.add_message(
            channel,
            log_time=log_ns,
            data=data,
            publish_time=publish_ns,
            sequence=sequence,
        )
        self.message_count += 1

    def write_metadata(self, metadata: SessionMetadata) -> None:
        self.write_record(RECORD_NAME, metadata.to_record())

    def write_record(self, name: str, record: dict[str, str]) -> None:
        """An MCAP metadata record, flushed at once."""
        self._mcap.add_metadata(name, record)
        self.flush()

    def flush(self) -> None:
        """Close the open chunk, hand it to the OS and make it durable (fsync): a crash or a
        power cut loses only what follows."""
        self._mcap.flush()
        self._sync()

    def finish(self) -> None:
        self._mcap.finish()
        self._sync()

    def _sync(self) -> None:
        self._sync_stream(self._stream)
