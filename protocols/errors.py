"""The protocol package's one exception root."""

from __future__ import annotations


class ProtocolError(ValueError):
    """A protocol setting that cannot be used (an unknown cadence, a bad duration): a usage
    error, one line naming the value and what is valid."""

    exit_code = 2
