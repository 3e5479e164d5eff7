"""`label export`: one Label Studio task per completed session, to the server or to files."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ommdb_collect.log.errors import LogError
from ommdb_collect.log.layout import list_sessions
from ommdb_collect.log.private_files import create_private, private_folder
from ommdb_collect.log.session import Session, load_session
from ommdb_collect.log.vocabulary import EXTENSION_CONDITIONS
from ommdb_label.errors import LabelError
from ommdb_label.studio import Project, call, connect, ensure_project, project_tasks
from ommdb_label.studio_config import annotation_rules, labeling_config
from ommdb_label.tasks import build_task


def completed_sessions(data_dir: Path) -> tuple[list[Session], list[str]]:
    """Every completed session, and a line for each one that is skipped and why."""
    sessions, skipped = [], []
    for sid in list_sessions(data_dir):
        if sid.condition in EXTENSION_CONDITIONS:
            skipped.append(f"{sid}: an extension condition, never in a release; not exported")
            continue
        try:
            session = load_session(data_dir, sid)
            session.stream("belt")
        except LogError as e:
            skipped.append(f"{sid}: {e}")
            continue
        if session.id != sid:  # a file renamed by hand would give a second task of a session
            skipped.append(
                f"{sid}: its metadata names session {session.id}, its file name {sid}; give "
                "the file back its name"
            )
            continue
        if not session.metadata.completed:
            skipped.append(f"{sid}: incomplete ({session.metadata.end_reason})")
            continue
        sessions.append(session)
    return sessions, skipped


def tasks_for(sessions: list[Session], doubled: list[str]) -> list[dict[str, Any]]:
    return [build_task(s, str(s.id) in doubled) for s in sessions]


def write_task_files(folder: Path, tasks: list[dict[str, Any]]) -> Path:
    """tasks.json and labeling-config.xml in `folder`; neither may exist yet. The tasks carry
    participant ids and belt curves, so they are 0600 (in a 0700 folder, if this makes it)."""
    targets = {
        folder / "tasks.json": json.dumps(tasks),
        folder / "labeling-config.xml": labeling_config(),
    }
    existing = [p for p in targets if p.exists()]
    if existing:
        raise LabelError(f"{existing[0]} exists; nothing is overwritten, choose an empty --to-dir")
    written = []
    try:
        private_folder(folder)
        for path, text in targets.items():
            with create_private(path) as f:
                written.append(path)
                f.write(text)
    except OSError as e:
        for path in written:
            path.unlink(missing_ok=True)
        raise LabelError(f"--to-dir {folder}: cannot write the tasks ({e.strerror})") from e
    return folder / "tasks.json"


@dataclass(frozen=True)
class Posted:
    project: Project
    new: int
    already: int


def post_tasks(url: str | None, title: str, tasks: list[dict[str, Any]]) -> Posted:
    """Create or update the project and add the tasks of sessions it does not have yet."""
    client, base = connect(url)
    project = ensure_project(client, base, title, labeling_config(), annotation_rules())
    present = {t.data.get("session") for t in project_tasks(client, base, project)}
    new = [t for t in tasks if t["data"]["session"] not in present]
    if new:
        call(base, lambda: client.projects.import_tasks(id=project.id, request=new))
    return Posted(project, len(new), len(tasks) - len(new))
