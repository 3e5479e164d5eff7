"""Cleaned labels on disk: DATA/labels/<session>/<annotator>.json, and the overlap set.

An import writes all its label files or none (`write_all`). A label file that an import
would change is kept as `<annotator>.json.<n>` first, so no annotation is ever lost."""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from ommdb_collect.log.private_files import private_folder, replace_private, staged_beside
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


SLUG_MAX = 80  # characters of a label file's name, before `.json`


def slug(name: str) -> str:
    """A file name for an annotator: anything but letters, digits, `.`, `_` and `-` replaced;
    a long name cut, with a hash of the whole so two long names stay apart."""
    safe = re.sub(r"[^A-Za-z0-9._-]", "_", name).lstrip(".") or "_"
    if len(safe) <= SLUG_MAX:
        return safe
    return f"{safe[: SLUG_MAX - 9]}-{hashlib.sha256(name.encode()).hexdigest()[:8]}"


@dataclass(frozen=True)
class LabelWrite:
    """One annotator's cleaned labels of one session, to be written."""

    session: str
    annotator: str
    task: int | None
    cleaned: Cleaned

    def text(self) -> str:
        record = {
            "session": self.session,
            "annotator": self.annotator,
            "task": self.task,
            "regions": [asdict(r) for r in self.cleaned.regions],
            "deviance": [asdict(r) for r in self.cleaned.deviance],
            "issues": [asdict(i) for i in self.cleaned.issues],
        }
        return json.dumps(record, indent=1, sort_keys=True) + "\n"


def write_all(data_dir: Path, writes: list[LabelWrite]) -> list[Path]:
    """Every label file of an import, or none. Each is first written whole to a temporary
    file beside its place; only when all are on disk are they renamed into place (a rename
    does not fail for want of space). A file that would change is kept as
    `<annotator>.json.<n>` first, so no annotation is ever lost."""
    folders = {labels_dir(data_dir) / w.session for w in writes}
    made = [p for p in (*folders, labels_dir(data_dir), data_dir) if not p.exists()]
    staged: list[tuple[Path, Path]] = []
    try:
        for w in writes:
            folder = private_folder(labels_dir(data_dir) / w.session)
            path = folder / f"{slug(w.annotator)}.json"
            staged.append((path, staged_beside(path, w.text())))
    except OSError as e:
        for _, tmp in staged:
            tmp.unlink(missing_ok=True)
        for folder in sorted(made, key=lambda p: len(p.parts), reverse=True):
            if folder.is_dir() and not any(folder.iterdir()):
                folder.rmdir()  # what the failed import made, and left empty
        raise LabelFileError(
            f"{labels_dir(data_dir)}: cannot write the labels ({e.strerror or e}); nothing "
            "was imported"
        ) from e
    for i, (path, tmp) in enumerate(staged):
        try:
            _commit(path, tmp)
        except OSError as e:
            for _, left in staged[i:]:
                left.unlink(missing_ok=True)
            raise LabelFileError(
                f"{path}: cannot put the label file in place ({e.strerror or e}); "
                f"{i} of {len(staged)} were written, run the import again"
            ) from e
    return [path for path, _ in staged]


def _commit(path: Path, tmp: Path) -> None:
    if path.exists():
        if path.read_bytes() == tmp.read_bytes():
            tmp.unlink()
            return
        n = 1
        while path.with_name(f"{path.name}.{n}").exists():
            n += 1
        path.rename(path.with_name(f"{path.name}.{n}"))
    tmp.replace(path)


def write_labels(
    data_dir: Path, session: str, annotator: str, task: int | None, cleaned: Cleaned
) -> Path:
    return write_all(data_dir, [LabelWrite(session, annotator, task, cleaned)])[0]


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
    path = private_folder(labels_dir(data_dir)) / "overlap.json"
    replace_private(path, json.dumps({"share": share, "seed": seed, "sessions": sessions}) + "\n")
    return path
