"""The label package's one exception root, with the exit code the command line gives it."""

from __future__ import annotations


class LabelError(Exception):
    """An expected failure of labeling or of the release: one line naming the input and fix."""

    exit_code = 1


class LabelUsageError(LabelError, ValueError):
    """A bad option value or argument (exit 2), as `ommdb_collect.errors.UsageError`."""

    exit_code = 2


class StudioError(LabelError):
    """The server could not be used; one line naming the URL and the fix."""


class LabelFileError(LabelError, ValueError):
    """A file under labels/ that `label import` did not write, or an export that is not one."""


class InputError(LabelError, ValueError):
    """A release input that cannot be used; one line naming the file and the fix."""


class JpegError(LabelError, ValueError):
    """A camera frame that is not a well-formed JPEG."""
