"""The release build's per-session cache: a lab rebuilds a release many times (a label fixed, a
late consent, a new version note), and only the sessions whose inputs changed need building.

A session's part of a release (its files, and what the shared files need of it) is kept under
the SHA-256 of everything it is made from: its raw logs, its labels, its participant's row,
the pseudonym key, the build's settings and the toolkit's version. A rebuild whose key is
unchanged copies the kept files back. The cache is private (0700, 0600 files) and holds
pseudonymous files only, as the release does, with the recording hosts' names.

A log is hashed once: its digest is kept beside the entries by the log's path, size, time and
inode, since a finished log is never rewritten (`collect` writes it 0600 and recover writes a
copy beside it).
"""

from __future__ import annotations

import hashlib
import json
import shutil
import tempfile
from dataclasses import asdict, dataclass
from importlib.metadata import version as package_version
from pathlib import Path

import numpy as np

from ommdb_collect.log.alignment import Lag
from ommdb_collect.log.layout import SessionId, session_files
from ommdb_collect.log.private_files import private_folder, private_tree, replace_private
from ommdb_collect.log.regular_files import open_regular
from ommdb_label.label_store import AnnotatorLabels

FORMAT = 1  # of an entry; a change of the entry's layout changes every key
ARRAYS = ("phase3", "phase4", "cue_phase", "motor_mm")
DIGESTS = "log-digests.json"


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


def load(cache: Path, key: str, staging: Path) -> tuple[dict, dict[str, np.ndarray]] | None:
    """The kept record and arrays of `key`, its files copied under `staging`; None if none."""
    entry = _entry(cache, key)
    try:
        record = json.loads((entry / "built.json").read_text())
        with np.load(entry / "arrays.npz", allow_pickle=False) as kept:
            arrays = {name: kept[name] for name in ARRAYS}
        for rel in record["hashes"]:
            target = staging / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(entry / "files" / rel, target)
    except (OSError, ValueError, KeyError):
        return None  # no entry, or a damaged one: the session is built again
    record["lags"] = [Lag(**g) for g in record["lags"]]
    return record, arrays


def store(
    cache: Path, key: str, record: dict, arrays: dict[str, np.ndarray], staging: Path
) -> None:
    """Keep a built session: written whole in a temporary folder, then renamed into place."""
    entry = _entry(cache, key)
    if entry.exists():
        return
    private_folder(entry.parent)
    tmp = Path(tempfile.mkdtemp(prefix=f".{key[:12]}-", dir=entry.parent))
    try:
        for rel in record["hashes"]:
            target = tmp / "files" / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(staging / rel, target)
        kept = {**record, "lags": [asdict(g) for g in record["lags"]]}
        (tmp / "built.json").write_text(json.dumps(kept, sort_keys=True))
        np.savez(tmp / "arrays.npz", **arrays)
        private_tree(tmp)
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
