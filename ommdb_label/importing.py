"""`label import`: annotations from the server or a JSON export, validated as a whole before
anything is written, each attributed to its annotator, cleaned and stored."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ommdb_collect.log.errors import SessionIdError
from ommdb_collect.log.layout import SessionId
from ommdb_label.cleaning import Issue, clean
from ommdb_label.errors import LabelFileError
from ommdb_label.label_store import write_labels


def _field(obj: Any, key: str, default: Any = None) -> Any:
    """A field of a task or annotation, whether it came as JSON (dict) or from the SDK."""
    return obj.get(key, default) if isinstance(obj, dict) else getattr(obj, key, default)


def annotator_name(who: Any, users: dict[int, str]) -> str:
    """The one rule naming an annotator: the server's name for the user id (its email, else
    its user name), else the email an export carries, else `user-<id>`."""
    uid = who.get("id") if isinstance(who, dict) else who
    if uid in users:
        return users[uid]
    if isinstance(who, dict) and who.get("email"):
        return str(who["email"])
    return f"user-{uid}"


def malformed(tasks: list[Any]) -> str | None:
    """What makes a list of tasks unusable, or None; checked before anything is written."""
    for i, task in enumerate(tasks):
        data = _field(task, "data", None)
        session = _field(data, "session") if isinstance(data, dict) else None
        try:
            SessionId.parse(str(session))
        except SessionIdError:
            return f"task {_field(task, 'id', i)} has no valid session id ({session!r})"
        annotations = _field(task, "annotations", []) or []
        if not isinstance(annotations, list):
            return f"task {_field(task, 'id', i)}: annotations are not a list"
        for ann in annotations:
            result = _field(ann, "result", [])
            if not isinstance(result, list | type(None)) or not all(
                isinstance(r, dict) for r in result or []
            ):
                return (
                    f"task {_field(task, 'id', i)}: an annotation's result is not a list of regions"
                )
    return None


def read_export(path: Path) -> list[dict[str, Any]]:
    """The tasks of a Label Studio JSON export."""
    try:
        tasks = json.loads(path.read_text())
        if not isinstance(tasks, list) or not all(
            isinstance(t, dict) and "data" in t for t in tasks
        ):
            raise ValueError("want a list of tasks with 'data'")
    except (OSError, ValueError) as e:
        raise LabelFileError(
            f"{path}: not a Label Studio JSON export ({e}); export the project as JSON"
        ) from e
    return tasks


@dataclass(frozen=True)
class ImportedIssue:
    task: Any
    annotator: str
    issue: Issue


@dataclass
class ImportReport:
    written: int = 0
    issues: list[ImportedIssue] = field(default_factory=list)

    @property
    def need_a_look(self) -> int:
        return sum(not i.issue.fixed for i in self.issues)


def import_tasks(
    data_dir: Path, tasks: list[Any], users: dict[int, str], where: str
) -> ImportReport:
    """Clean and store every annotation that was not cancelled; `where` names the source."""
    problem = malformed(tasks)
    if problem:
        raise LabelFileError(f"{where}: {problem}; nothing was imported")
    report = ImportReport()
    for task in tasks:
        session = _field(_field(task, "data", {}), "session")
        for ann in _field(task, "annotations", []) or []:
            if _field(ann, "was_cancelled", False):
                continue
            annotator = annotator_name(_field(ann, "completed_by"), users)
            cleaned = clean(_field(ann, "result", []) or [])
            write_labels(data_dir, session, annotator, _field(task, "id"), cleaned)
            report.written += 1
            report.issues += [
                ImportedIssue(_field(task, "id"), annotator, i) for i in cleaned.issues
            ]
    return report
