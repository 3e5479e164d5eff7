"""Cleaned labels on disk: DATA/labels/<session>/<annotator>.json, and the overlap set.

A label file that an import would change is kept as `<annotator>.json.<n>` first, so no
annotation is ever lost."""

from __future__ import annotations

import json
import os
import re
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from ommdb_label.cleaning import Cleaned, Issue
from ommdb_label.errors import LabelFileError
from ommdb_label.phases import Region


@dataclass
class AnnotatorLabels:
    session: str
    annotator: str
    task: int | None
    regions: list[Region]
    deviance: list[Region]
    issues: list[Issue]


def labels_dir(data_dir: Path) -> Path:
    return data_dir / "labels"


def slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]", "_", name)


def _private_folder(folder: Path) -> Path:
    """`folder` and the folders above it that this makes, 0700 whatever the umask."""
    missing = [p for p in (folder, *folder.parents) if not p.exists()]
    for p in reversed(missing):
        p.mkdir(mode=0o700)
        os.chmod(p, 0o700)
    return folder


def _write_private(path: Path, text: str) -> None:
    """Write `path` whole (through a 0600 temporary file, then a rename)."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.unlink(missing_ok=True)
    with os.fdopen(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600), "w") as f:
        f.write(text)
    tmp.replace(path)


def write_labels(
    data_dir: Path, session: str, annotator: str, task: int | None, cleaned: Cleaned
) -> Path:
    folder = _private_folder(labels_dir(data_dir) / session)
    path = folder / f"{slug(annotator)}.json"
    record = {
        "session": session,
        "annotator": annotator,
        "task": task,
        "regions": [asdict(r) for r in cleaned.regions],
        "deviance": [asdict(r) for r in cleaned.deviance],
        "issues": [asdict(i) for i in cleaned.issues],
    }
    text = json.dumps(record, indent=1, sort_keys=True) + "\n"
    if path.exists():
        if path.read_text() == text:
            return path
        n = 1
        while path.with_name(f"{path.name}.{n}").exists():
            n += 1
        path.rename(path.with_name(f"{path.name}.{n}"))
    _write_private(path, text)
    return path


def read_labels(path: Path) -> AnnotatorLabels:
    try:
        raw: dict[str, Any] = json.loads(path.read_text())
        labels = AnnotatorLabels(
            raw["session"],
            raw["annotator"],
            raw.get("task"),
            [Region(**r) for r in raw["regions"]],
            [Region(**r) for r in raw["deviance"]],
            [Issue(**i) for i in raw["issues"]],
        )
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise LabelFileError(
            f"{path}: not a label file of `label import` ({type(e).__name__}: {e}); "
            "move it out of labels/ or import again"
        ) from e
    if labels.session != path.parent.name:
        raise LabelFileError(f"{path}: holds labels of {labels.session!r}, not of its folder")
    return labels


def session_labels(data_dir: Path) -> dict[str, list[AnnotatorLabels]]:
    """Every session's current labels per annotator, annotators in name order."""
    out: dict[str, list[AnnotatorLabels]] = {}
    for path in sorted(labels_dir(data_dir).glob("*/*.json")):
        labels = read_labels(path)
        out.setdefault(labels.session, []).append(labels)
    return out


def write_overlap(data_dir: Path, sessions: list[str], share: float, seed: int) -> Path:
    path = _private_folder(labels_dir(data_dir)) / "overlap.json"
    _write_private(path, json.dumps({"share": share, "seed": seed, "sessions": sessions}) + "\n")
    return path
