"""The release's SHA256SUMS, checked as a stranger's file: verify trusts nothing in a release
folder until this says its bytes are the ones listed (docs/reliability.md, hostile input).

A name in SHA256SUMS must be relative, normalised and inside the release; every entry of the
folder must be a regular file or folder (no symlink, FIFO or device), and each file must be
listed exactly once. A file with more than one link must be read-only: the build shares its
video files with its cache that way, and a writable link could change with its other name."""

from __future__ import annotations

import hashlib
import os
import posixpath
import re
import stat
from dataclasses import dataclass, field
from pathlib import Path

SUMS = "SHA256SUMS"
SUMS_MAX_BYTES = 8 << 20  # 80 bytes a line: room for 100,000 files
LINE = re.compile(r"([0-9a-f]{64})  (.+)")
WRITE_BITS = 0o222


@dataclass
class Checked:
    """What verify may read: `trusted` files hashed to their listed digest; `problems` one
    line each. `sound` is False when the folder itself cannot be trusted (a name outside it, a
    link, an unreadable SHA256SUMS): then no content check runs at all."""

    trusted: set[str] = field(default_factory=set)
    present: set[str] = field(default_factory=set)  # every regular file, trusted or not
    problems: list[str] = field(default_factory=list)
    sound: bool = True

    @property
    def whole(self) -> bool:
        """Every file listed and right: the checks that read the folder as a whole may run."""
        return self.sound and not self.problems


def safe_name(rel: str) -> bool:
    """A relative, normalised POSIX name with no `..`, `.`, empty or backslash part."""
    return (
        bool(rel)
        and not rel.startswith("/")
        and "\\" not in rel
        and "\0" not in rel
        and posixpath.normpath(rel) == rel
        and not any(part in ("", ".", "..") for part in rel.split("/"))
    )


def check_release(root: Path, vouched: dict[str, str] | None = None) -> Checked:
    """`vouched`: the digests its caller, the build, vouches for: of the bytes it wrote, hashed
    as it wrote them (a read right after the write comes from the page cache, so it would
    prove nothing the first hash did not), and of the video files it linked from its cache
    unchanged in size and time. Those files are not read again; every other check runs."""
    vouched = vouched or {}
    checked = Checked()
    listed = _listed(root, checked)
    entries = _entries(root, checked)
    checked.present = entries
    if not checked.sound or listed is None:
        checked.sound = False
        return checked
    for rel in sorted(set(entries) - set(listed)):
        checked.problems.append(f"{rel}: not in {SUMS}")
    for rel, digest in sorted(listed.items()):
        if rel not in entries:
            checked.problems.append(f"{rel}: listed in {SUMS} but missing")
            continue
        try:
            right = vouched.get(rel) == digest or _digest(root / rel) == digest
        except OSError as e:
            checked.problems.append(f"{rel}: cannot read ({e.strerror}); check its permissions")
            continue
        if right:
            checked.trusted.add(rel)
        else:
            checked.problems.append(f"{rel}: checksum differs")
    return checked


def _listed(root: Path, checked: Checked) -> dict[str, str] | None:
    path = root / SUMS
    try:
        info = path.lstat()
    except OSError:
        checked.problems.append(f"{SUMS}: missing")
        return None
    if not stat.S_ISREG(info.st_mode) or info.st_size > SUMS_MAX_BYTES:
        checked.problems.append(
            f"{SUMS}: not a regular file of under {SUMS_MAX_BYTES >> 20} MB; rebuild the release"
        )
        return None
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as e:
        checked.problems.append(f"{SUMS}: cannot read ({e.strerror}); check its permissions")
        return None
    except UnicodeDecodeError:
        checked.problems.append(f"{SUMS}: not UTF-8 text; rebuild the release")
        return None
    listed: dict[str, str] = {}
    for number, line in enumerate(text.splitlines(), start=1):
        problem = _line_problem(line, listed)
        if problem:
            checked.problems.append(f"{SUMS}:{number}: {problem}")
            checked.sound = False
            continue
        digest, rel = LINE.fullmatch(line).groups()
        listed[rel] = digest
    return listed


def _line_problem(line: str, listed: dict[str, str]) -> str | None:
    match = LINE.fullmatch(line)
    if match is None:
        return "not '<sha256>  <name>'"
    rel = match.group(2)
    if not safe_name(rel) or rel == SUMS:
        return f"{rel[:100]!r} is not a plain relative name inside the release"
    if rel in listed:
        return f"{rel!r} is listed twice"
    return None


def _entries(root: Path, checked: Checked) -> set[str]:
    """Every regular file under `root` but SHA256SUMS, walked without following links; any
    other kind of entry makes the folder unsound."""
    files = set()

    def unreadable(e: OSError) -> None:
        name = Path(e.filename or root)
        rel = name.relative_to(root).as_posix() if name.is_relative_to(root) else str(name)
        checked.problems.append(f"{rel}: cannot read the folder ({e.strerror})")
        checked.sound = False

    for folder, dirs, names in os.walk(root, onerror=unreadable, followlinks=False):
        for name in sorted(dirs + names):
            path = Path(folder, name)
            rel = path.relative_to(root).as_posix()
            info = path.lstat()
            if stat.S_ISDIR(info.st_mode):
                continue
            if not stat.S_ISREG(info.st_mode):
                checked.problems.append(f"{rel}: a symlink or special file; releases hold files")
                checked.sound = False
            elif info.st_nlink > 1 and info.st_mode & WRITE_BITS:
                checked.problems.append(
                    f"{rel}: hard-linked ({info.st_nlink} links) and writable; copy it"
                )
                checked.sound = False
            elif rel != SUMS:
                files.add(rel)
    return files


def _digest(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()
