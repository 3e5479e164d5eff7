"""Files only their owner may read, whatever the umask: logs, labels, plans, task files, the
build report, the release cache (docs/reliability.md, private files). The one way the
toolkit makes them, so no writer of a private file forgets a mode."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import IO

FILE_MODE = 0o600
READ_ONLY_MODE = 0o400  # a private file that is never written again (the release's video)
FOLDER_MODE = 0o700


def private_folder(folder: Path) -> Path:
    """`folder` and the folders above it that this makes, 0700."""
    missing = [p for p in (folder, *folder.parents) if not p.exists()]
    for p in reversed(missing):
        p.mkdir(mode=FOLDER_MODE, exist_ok=True)
        os.chmod(p, FOLDER_MODE)
    return folder


def create_private(path: Path, mode: str = "w") -> IO:
    """A new file, 0600; FileExistsError if it exists (nothing is overwritten)."""
    return os.fdopen(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, FILE_MODE), mode)


def staged_beside(path: Path, content: str | bytes) -> Path:
    """`content` whole in a new 0600 file beside `path`, to be renamed over it."""
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb" if isinstance(content, bytes) else "w") as f:
            f.write(content)
    except BaseException:
        Path(name).unlink(missing_ok=True)
        raise
    return Path(name)


def replace_private(path: Path, content: str | bytes) -> None:
    """`path` written whole, 0600: a reader sees the old file or the new one, never half."""
    staged_beside(path, content).replace(path)


def private_tree(root: Path, file_mode: int = FILE_MODE) -> None:
    """`root`'s folders 0700 and its files `file_mode` (0600), as they are now."""
    for folder, _dirs, names in os.walk(root):
        os.chmod(folder, FOLDER_MODE)
        for name in names:
            os.chmod(Path(folder, name), file_mode)
