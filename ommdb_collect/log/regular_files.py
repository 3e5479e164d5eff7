"""Opening an input that a person names: only a regular file is read, and a small input has a
size cap. A FIFO would block the command for ever and `/dev/zero` would fill the memory, so
both are refused before a byte is read (docs/reliability.md, hostile input)."""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path
from typing import BinaryIO


class Capped:
    """A file whose `read(n)` never asks for more than the file has left. The mcap readers
    take lengths from the file (a chunk's, a summary's) and read that many bytes, and a
    damaged length would have Python allocate petabytes first (a MemoryError)."""

    LARGE = 1 << 20  # reads up to this are left alone: the common case costs nothing

    def __init__(self, f: BinaryIO) -> None:
        self._f = f
        self._size = os.fstat(f.fileno()).st_size

    def read(self, n: int = -1) -> bytes:
        if n is not None and n > self.LARGE:
            n = max(0, min(n, self._size - self._f.tell()))
        return self._f.read(n)

    def __getattr__(self, name: str):
        return getattr(self._f, name)

    def __enter__(self) -> Capped:
        return self

    def __exit__(self, *_exc: object) -> None:
        self._f.close()


def open_regular(path: Path) -> BinaryIO:
    """`path` opened for reading; OSError (with a strerror) when it is not a regular file.
    Opened without blocking, so a FIFO with no writer is seen, not waited on."""
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise OSError(errno.EINVAL, "not a regular file")
        os.set_blocking(fd, True)
        return Capped(os.fdopen(fd, "rb"))
    except BaseException:
        os.close(fd)
        raise


def read_regular(path: Path, max_bytes: int) -> bytes:
    """The bytes of a regular file of at most `max_bytes`; OSError otherwise."""
    with open_regular(path) as f:
        data = f.read(max_bytes + 1)
    if len(data) > max_bytes:
        raise OSError(errno.EFBIG, f"larger than {max_bytes:,} bytes")
    return data
