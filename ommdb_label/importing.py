"""`label import`: annotations from the server or a JSON export, validated and cleaned as a
whole before anything is written, each attributed to its annotator, and stored all together
or not at all. An export is a stranger's file: ids must be scalars, times finite and inside
the session, sessions recorded here, and names are capped."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ommdb_collect.log.errors import LogError, SessionIdError
from ommdb_collect.log.layout import SessionId, session_files
from ommdb_collect.log.reader import SessionLog
from ommdb_collect.log.regular_files import read_regular
from ommdb_label.cleaning import Issue, clean
from ommdb_label.errors import LabelFileError
from ommdb_label.label_store import LabelWrite, write_all

NAME_MAX = 254  # characters of an annotator's name: the longest e-mail address (RFC 5321)
EXPORT_MAX_BYTES = 1 << 30
TIME_SLACK_S = 0.001  # task times are rounded to the millisecond


def _field(obj: Any, key: str, default: Any = None) -> Any:
    """A field of a task or annotation, whether it came as JSON (dict) or from the SDK."""
    return obj.get(key, default) if isinstance(obj, dict) else getattr(obj, key, default)


def annotator_name(who: Any, users: dict[int, str]) -> str:
    """The one rule naming an annotator: the server's name for the user id (its email, else
    its user name), else the email an export carries, else `user-<id>`."""
    uid = who.get("id") if isinstance(who, dict) else who
    if uid in users:
        return users[uid][:NAME_MAX]
    if isinstance(who, dict) and who.get("email"):
        return str(who["email"])[:NAME_MAX]
    return f"user-{uid}"


def _scalar(value: Any) -> bool:
    return value is None or (isinstance(value, int | str) and not isinstance(value, bool))


def _who_problem(who: Any) -> str | None:
    """`completed_by`: a user id, or a user (a dict) with a scalar id and a text e-mail."""
    if isinstance(who, dict):
        if not _scalar(who.get("id")) or not isinstance(who.get("email", ""), str | None):
            return "completed_by has an id or e-mail that is not a plain value"
        return None
    return None if _scalar(who) else "completed_by is not a user id or a user"


def malformed(tasks: list[Any]) -> str | None:
    """What makes a list of tasks unusable, or None; checked before anything is written."""
    for i, task in enumerate(tasks):
        data = _field(task, "data", None)
        session = _field(data, "session") if isinstance(data, dict) else None
        try:
            SessionId.parse(str(session))
        except SessionIdError:
            return f"task {_field(task, 'id', i)} has no valid session id ({session!r})"
        if not _scalar(_field(task, "id")):
            return f"task number {i + 1}: its id is not a number"
        annotations = _field(task, "annotations", []) or []
        if not isinstance(annotations, list):
            return f"task {_field(task, 'id', i)}: annotations are not a list"
        for ann in annotations:
            who = _who_problem(_field(ann, "completed_by"))
            if who:
                return f"task {_field(task, 'id', i)}: {who}"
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
        tasks = json.loads(read_regular(path, EXPORT_MAX_BYTES))
        if not isinstance(tasks, list) or not all(
            isinstance(t, dict) and "data" in t for t in tasks
        ):
            raise ValueError("want a list of tasks with 'data'")
    except RecursionError as e:
        raise LabelFileError(
            f"{path}: nested too deep to be a Label Studio export; export the project as JSON"
        ) from e
    except OSError as e:
        raise LabelFileError(f"{path}: cannot read ({e.strerror}); check the path") from e
    except ValueError as e:
        raise LabelFileError(
            f"{path}: not a Label Studio JSON export ({str(e)[:200]}); export the project as JSON"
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
    """Clean every annotation that was not cancelled, then store them all; `where` names the
    source. Any that cannot be used stops the import before a file is written."""
    problem = malformed(tasks)
    if problem:
        raise LabelFileError(f"{where}: {problem}; nothing was imported")
    report, writes = ImportReport(), []
    durations: dict[str, float] = {}
    for task in tasks:
        session = str(SessionId.parse(str(_field(_field(task, "data", {}), "session"))))
        if session not in durations:
            durations[session] = _duration(data_dir, session, where)
        for ann in _field(task, "annotations", []) or []:
            if _field(ann, "was_cancelled", False):
                continue
            annotator = annotator_name(_field(ann, "completed_by"), users)
            result = _field(ann, "result", []) or []
            bad = _time_problem(result, durations[session])
            if bad:
                raise LabelFileError(
                    f"{where}: task {_field(task, 'id')} ({session}), {annotator[:60]}: {bad}; "
                    "nothing was imported"
                )
            cleaned = clean(result)
            writes.append(LabelWrite(session, annotator, _field(task, "id"), cleaned))
            report.issues += [
                ImportedIssue(_field(task, "id"), annotator, i) for i in cleaned.issues
            ]
    write_all(data_dir, writes)
    report.written = len(writes)
    return report


def _duration(data_dir: Path, session: str, where: str) -> float:
    """Seconds from the start of recording to its end, from the session's log on this host."""
    paths = session_files(data_dir, SessionId.parse(session))
    try:
        if not paths:
            raise LogError("no log")
        with SessionLog(paths[0]) as log:
            meta, stats = log.metadata, log.summary.statistics
    except LogError as e:
        raise LabelFileError(
            f"{where}: session {session} has no readable log in {data_dir} ({e}); import into "
            "the data folder it was recorded in; nothing was imported"
        ) from e
    if meta is None:
        raise LabelFileError(
            f"{where}: session {session}'s log has no metadata; nothing was imported"
        )
    end = max(meta.ended_ns, stats.message_end_time if stats else 0)  # the post-roll too
    return (end - meta.started_ns) / 1e9


def _time_problem(result: list[dict], duration_s: float) -> str | None:
    """The first region whose start or end is not a finite time inside the session."""
    for r in result:
        value = r.get("value")
        if not isinstance(value, dict):
            continue
        for key in ("start", "end"):
            t = value.get(key)
            if not isinstance(t, int | float) or isinstance(t, bool):
                continue  # missing or malformed: the cleaner reports it
            if isinstance(t, float) and not math.isfinite(t):
                return f"region {str(r.get('id'))[:40]} has {key} {t}; times must be finite"
            if not -TIME_SLACK_S <= t <= duration_s + TIME_SLACK_S:
                shown = f"{t:.3f}" if abs(t) < 1e12 else f"{str(t)[:12]}..."
                return (
                    f"region {str(r.get('id'))[:40]} has {key} {shown} s, outside the session "
                    f"(0 to {duration_s:.1f} s)"
                )
    return None
