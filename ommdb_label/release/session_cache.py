"""The release build's per-session cache: a lab rebuilds a release many times (a label fixed, a
late consent, a new version note), and only the sessions whose inputs changed need building.

A session's part of a release (its files, and what the shared files need of it) is kept under
the SHA-256 of everything it is made from: its raw logs, its labels, its participant's row,
the pseudonym key, the build's settings and the toolkit's version. A rebuild whose key is
unchanged takes the kept files back. The small ones are copied, hashing the bytes copied, so
an entry damaged since it was kept is found there, removed and built again. The video files
(about 38 MB a session at the Pi camera's frame weight, 8 GB for a 280-session study) are
hard-linked instead, where the cache and the release share a filesystem: copying them would
cost more than the whole 10 s budget of a rebuild on a 550 MB/s disk. A linked file is
read-only (0400) under both names, and its size and modification time must still be the ones
kept, or the entry counts as damaged; a flipped bit that leaves both is found by `label
verify`, which hashes every file (docs/decisions.md, round 23). The cache is private (0700
folders, 0600 and 0400 files) and holds pseudonymous files only, as the release does, with
the recording hosts' names.

A log is hashed once: its digest is kept beside the entries by the log's path, size, time and
inode, since a finished log is never rewritten (`collect` writes it 0600 and recover writes a
copy beside it).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import tempfile
from dataclasses import asdict, dataclass
from importlib.metadata import version as package_version
from pathlib import Path

import numpy as np

from ommdb_collect.log.alignment import Lag
from ommdb_collect.log.layout import SessionId, session_files
from ommdb_collect.log.private_files import (
    READ_ONLY_MODE,
    create_private,
    private_folder,
    private_tree,
    replace_private,
)
from ommdb_collect.log.regular_files import open_regular
from ommdb_label.label_store import AnnotatorLabels
from ommdb_label.release.checksums import WRITE_BITS

FORMAT = 3  # of an entry; a change of the entry's layout changes every key
ARRAYS = ("phase3", "phase4", "cue_phase", "motor_mm")
DIGESTS = "log-digests.json"
COPY_BLOCK = 4 << 20
LINKED = "video/"  # the files taken back by a hard link, not a copy
VERIFIED = "verified"  # in an entry: a build's verify has passed with it


def default_cache(data_dir: Path) -> Path:
    return data_dir / "cache" / "release-sessions"


@dataclass(frozen=True)
class SessionInputs:
    """What a session's part of the release is made from (besides the toolkit's code)."""

    data_dir: Path
    session: SessionId
    labels: list[AnnotatorLabels]
    key: bytes
    participant: object  # its row of participants.tsv, or None
    settings: dict


def session_key(cache: Path, inputs: SessionInputs) -> str:
    digest = hashlib.sha256()
    digest.update(f"ommdb-release-session {FORMAT} {package_version('ommdb-toolkit')}\n".encode())
    digest.update(hashlib.sha256(inputs.key).digest())
    digest.update(str(inputs.session).encode())
    for path in session_files(inputs.data_dir, inputs.session):
        digest.update(f"{path.name} {log_digest(cache, path)}\n".encode())
    labels = [asdict(a) for a in inputs.labels]
    digest.update(json.dumps(labels, sort_keys=True, default=str).encode())
    digest.update(repr(inputs.participant).encode())
    digest.update(json.dumps(inputs.settings, sort_keys=True).encode())
    return digest.hexdigest()


def log_digest(cache: Path, path: Path) -> str:
    """The log's SHA-256, read from its bytes once and then by its path, size, time and inode."""
    info = path.stat()
    stamp = f"{path.resolve()} {info.st_size} {info.st_mtime_ns} {info.st_ino}"
    known = _read_json(cache / DIGESTS)
    if stamp in known:
        return known[stamp]
    digest = hashlib.sha256()
    with open_regular(path) as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    known = _read_json(cache / DIGESTS)  # another worker may have added some meanwhile
    known[stamp] = digest.hexdigest()
    replace_private(private_folder(cache) / DIGESTS, json.dumps(known, sort_keys=True))
    return known[stamp]


@dataclass(frozen=True)
class Hit:
    record: dict
    arrays: dict[str, np.ndarray]
    verified: bool  # a build with this entry passed its verify, which read its frames


def load(cache: Path, key: str, staging: Path) -> Hit | None:
    """The kept record and arrays of `key`, its files placed under `staging`; None if there is
    no entry, or a damaged one (then removed, so that the session built again is kept)."""
    entry = _entry(cache, key)
    if not entry.is_dir():
        return None
    copied: list[Path] = []
    try:
        record = json.loads((entry / "built.json").read_text())
        with np.load(entry / "arrays.npz", allow_pickle=False) as kept:
            arrays = {name: kept[name] for name in ARRAYS}
        kept_as = record.pop("kept_as")
        for rel, digest in record["hashes"].items():
            target = staging / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            taken = _taken(entry / "files" / rel, target, digest, kept_as.get(rel))
            copied.append(target)
            if not taken:
                raise ValueError(f"{rel} changed since it was kept")
        record["lags"] = [Lag(**g) for g in record["lags"]]
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as e:
        for path in copied:
            path.unlink(missing_ok=True)
        if not isinstance(e, OSError) or Path(e.filename or entry).is_relative_to(entry):
            _remove(entry)  # damaged; an error writing to staging says nothing of the entry
        return None
    return Hit(record, arrays, (entry / VERIFIED).exists())


def mark_verified(cache: Path, keys: list[str]) -> None:
    """After a build's verify has passed: the frames of these entries were read by it."""
    for key in keys:
        with contextlib.suppress(OSError):  # not kept (the cache was not writable), or marked
            create_private(_entry(cache, key) / VERIFIED).close()


def _taken(source: Path, target: Path, digest: str, kept_as: list[int] | None) -> bool:
    """`source` placed at `target`, linked if it is a read-only file kept as it was, else
    copied; False if its bytes (or, for a link, its size and time) are not the kept ones."""
    if kept_as is not None:
        info = source.stat()
        if [info.st_size, info.st_mtime_ns] != kept_as or info.st_mode & WRITE_BITS:
            return False
        try:
            os.link(source, target)
            return True
        except OSError:  # another filesystem, or one without hard links: a copy
            pass
    return _copy_hashed(source, target) == digest


def _link_or_copy(source: Path, target: Path) -> None:
    try:
        os.link(source, target)
    except OSError:
        shutil.copyfile(source, target)


def _copy_hashed(source: Path, target: Path) -> str:
    """Copy `source` to a new file `target`; the SHA-256 of the bytes copied."""
    digest = hashlib.sha256()
    with open_regular(source) as src, target.open("xb") as dst:
        try:
            for block in iter(lambda: src.read(COPY_BLOCK), b""):
                digest.update(block)
                dst.write(block)
        except OSError:
            target.unlink(missing_ok=True)  # made here: no half copy stays
            raise
    return digest.hexdigest()


def _remove(entry: Path) -> None:
    """A damaged entry, out of the way first (another worker may be reading the same key)."""
    aside = entry.with_name(f".{entry.name}.damaged-{os.getpid()}")
    try:
        entry.rename(aside)
    except OSError:
        return
    shutil.rmtree(aside, ignore_errors=True)


def store(
    cache: Path, key: str, record: dict, arrays: dict[str, np.ndarray], staging: Path
) -> None:
    """Keep a built session: written whole in a temporary folder, then renamed into place. Its
    video shares the release's bytes by a hard link where it can (read-only under both)."""
    entry = _entry(cache, key)
    if entry.exists():
        return
    private_folder(entry.parent)
    tmp = Path(tempfile.mkdtemp(prefix=f".{key[:12]}-", dir=entry.parent))
    try:
        for rel in record["hashes"]:
            target = tmp / "files" / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            place = _link_or_copy if rel.startswith(LINKED) else shutil.copyfile
            place(staging / rel, target)
        np.savez(tmp / "arrays.npz", **arrays)
        private_tree(tmp)
        kept_as = {}
        for rel in record["hashes"]:
            if rel.startswith(LINKED):  # read-only: a release will share it by a hard link
                os.chmod(tmp / "files" / rel, READ_ONLY_MODE)
                info = (tmp / "files" / rel).stat()
                kept_as[rel] = [info.st_size, info.st_mtime_ns]
        kept = {**record, "lags": [asdict(g) for g in record["lags"]], "kept_as": kept_as}
        with create_private(tmp / "built.json") as f:
            f.write(json.dumps(kept, sort_keys=True))
        tmp.rename(entry)
    except OSError:
        shutil.rmtree(tmp, ignore_errors=True)  # a cache that cannot be written: built anyway


def _entry(cache: Path, key: str) -> Path:
    return cache / key[:2] / key


def _read_json(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
