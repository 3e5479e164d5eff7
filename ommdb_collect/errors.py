"""The collect package's one exception root. Each error carries its one-line message and the
exit code the command line gives it (DESIGN.md 9, 10)."""

from __future__ import annotations


class CollectError(Exception):
    """An expected failure of recording: the message names the input and the fix."""

    exit_code = 1


class UsageError(CollectError, ValueError):
    """A bad option value or argument."""

    exit_code = 2


class SessionError(CollectError):
    """The session cannot run or could not finish."""


class ProfileError(UsageError):
    """A rig profile that cannot be used; the message names the file and the key."""


class ClockError(CollectError):
    """The clock cannot be trusted for a session; the message says why and what to do."""
