"""The log format's one exception root, and what a damaged MCAP file raises."""

from __future__ import annotations

import struct

from mcap.exceptions import McapError
from zstandard import ZstdError

# What the mcap readers raise on a cut or damaged file, from its records, chunks and index.
CORRUPT_LOG: tuple[type[Exception], ...] = (
    McapError,
    ZstdError,
    EOFError,
    ValueError,
    struct.error,
)


class LogError(Exception):
    """A log or session that cannot be read; the message names the file and the fix."""

    exit_code = 1


class SessionIdError(LogError, ValueError):
    """A malformed session id: a usage error where it was typed on a command line."""

    exit_code = 2


class UnsynchronisedClockError(LogError):
    """Logs of several hosts, one recorded with an unsynchronised clock: they cannot merge."""


class MissingStreamError(LogError):
    """A stream a reader needs is missing from the session or empty."""


class UnreadableFrameError(LogError):
    """A camera frame in a log that its JPEG decoder refuses."""
