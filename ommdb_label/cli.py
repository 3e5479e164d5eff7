"""`label`: export belt curves to Label Studio, import annotations, measure agreement
(DESIGN.md 7, 9). The API key comes from LABEL_STUDIO_API_KEY only."""

from __future__ import annotations

import json
import os
import re
import sys
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from ommdb_collect import __version__
from ommdb_collect.console import err, fail, new_app, out, run_app, say
from ommdb_collect.log.reader import LogError
from ommdb_collect.session import SessionId
from ommdb_label.agreement import pair_agreement
from ommdb_label.belt_series import BeltSeries, list_sessions, load_belt_series
from ommdb_label.cleaning import clean
from ommdb_label.label_store import LabelFileError, session_labels, write_labels, write_overlap
from ommdb_label.overlap import pick_overlap
from ommdb_label.phases import PHASES4
from ommdb_label.studio import (
    StudioError,
    call,
    connect,
    ensure_project,
    project_tasks,
    user_names,
)
from ommdb_label.studio_config import annotation_rules, labeling_config
from ommdb_label.tasks import build_task

app = new_app("Label OMMDB sessions and build the dataset release.")
DEFAULT_PROJECT = "OMMDB breathing phases"

DataOpt = Annotated[Path, typer.Option("--data", help="data folder")]
UrlOpt = Annotated[
    str | None, typer.Option("--url", help="Label Studio URL [env LABEL_STUDIO_URL]")
]
ProjectOpt = Annotated[
    str | None, typer.Option("--project", help="project title [env OMMDB_LS_PROJECT]")
]


def _project(title: str | None) -> str:
    return title or os.environ.get("OMMDB_LS_PROJECT") or DEFAULT_PROJECT


def _completed_series(data: Path) -> tuple[list[BeltSeries], list[str]]:
    series, skipped = [], []
    for session in list_sessions(data):
        try:
            s = load_belt_series(data, session)
        except LogError as e:
            skipped.append(f"{session}: {e}")
            continue
        if not s.metadata.completed:
            skipped.append(f"{session}: incomplete ({s.metadata.end_reason})")
            continue
        series.append(s)
    return series, skipped


@app.callback(invoke_without_command=True)
def root(
    version: Annotated[bool, typer.Option("--version", help="print the version")] = False,
) -> None:
    if version:
        print(__version__)


@app.command()
def export(
    data: DataOpt = Path("data"),
    url: UrlOpt = None,
    project: ProjectOpt = None,
    overlap: Annotated[
        float, typer.Option(help="share of sessions labeled by two annotators")
    ] = 0.1,
    seed: Annotated[int, typer.Option(help="seed of the overlap draw")] = 0,
    to_dir: Annotated[
        Path | None,
        typer.Option("--to-dir", help="write tasks.json and labeling-config.xml here instead"),
    ] = None,
) -> None:
    """One Label Studio task per recorded session, with pre-annotations."""
    if not 0 <= overlap <= 1:
        fail(f"--overlap must be between 0 and 1, got {overlap}", 2)
    series, skipped = _completed_series(data)
    for line in skipped:
        say(f"skipped {line}", err)
    if not series:
        fail(f"{data}: no completed session to export; record one with `collect run`")
    doubled = pick_overlap([SessionId.parse(s.session) for s in series], overlap, seed)
    tasks = [build_task(s, s.session in doubled) for s in series]
    if to_dir is not None:
        _write_files(to_dir, tasks)
        overlap_file = write_overlap(data, doubled, overlap, seed)
        say(
            f"wrote {len(tasks)} tasks to {to_dir / 'tasks.json'}; "
            f"overlap {len(doubled)} in {overlap_file}"
        )
        return
    try:
        client, base = connect(url)
        proj = ensure_project(
            client, base, _project(project), labeling_config(), annotation_rules()
        )
        present = {t.data.get("session") for t in project_tasks(client, base, proj)}
        new = [t for t in tasks if t["data"]["session"] not in present]
        if new:
            call(base, lambda: client.projects.import_tasks(id=proj.id, request=new))
    except StudioError as e:
        fail(str(e))
    write_overlap(data, doubled, overlap, seed)
    say(
        f"project {proj.title!r} (id {proj.id}): {len(new)} new tasks, "
        f"{len(tasks) - len(new)} already there; overlap {len(doubled)} sessions"
    )


def _write_files(folder: Path, tasks: list[dict[str, Any]]) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    targets = {
        folder / "tasks.json": json.dumps(tasks),
        folder / "labeling-config.xml": labeling_config(),
    }
    existing = [p for p in targets if p.exists()]
    if existing:
        fail(f"{existing[0]} exists; nothing is overwritten, choose an empty --to-dir")
    for path, text in targets.items():
        path.write_text(text)


def _no_nan(value: Any) -> Any:
    """NaN (nothing to compare, or a single class) becomes null: strict JSON has no NaN."""
    if isinstance(value, float) and value != value:
        return None
    if isinstance(value, dict):
        return {k: _no_nan(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_no_nan(v) for v in value]
    return value


def _field(obj: Any, key: str, default: Any = None) -> Any:
    return obj.get(key, default) if isinstance(obj, dict) else getattr(obj, key, default)


@app.command("import")
def import_(
    data: DataOpt = Path("data"),
    url: UrlOpt = None,
    project: ProjectOpt = None,
    from_file: Annotated[
        Path | None, typer.Option("--from-file", help="a Label Studio JSON export")
    ] = None,
) -> None:
    """Pull annotations, clean them and write DATA/labels/<session>/<annotator>.json."""
    try:
        tasks, names = _load_tasks(from_file) if from_file else _server_tasks(url, project)
    except StudioError as e:
        fail(str(e))
    where = from_file or "the server's tasks"
    problem = _malformed(tasks)
    if problem:  # checked before anything is written
        fail(f"{where}: {problem}; nothing was imported")
    written = problems = 0
    for task in tasks:
        session = _field(_field(task, "data", {}), "session")
        for ann in _field(task, "annotations", []) or []:
            if _field(ann, "was_cancelled", False):
                continue
            who = _field(ann, "completed_by")
            annotator = names.get(who if not isinstance(who, dict) else who.get("id"), None)
            if annotator is None:
                annotator = who.get("email") if isinstance(who, dict) else f"user-{who}"
            cleaned = clean(_field(ann, "result", []) or [])
            write_labels(data, session, annotator, _field(task, "id"), cleaned)
            written += 1
            for issue in cleaned.issues:
                problems += not issue.fixed
                mark = "fixed" if issue.fixed else "CHECK"
                say(
                    f"{mark}  task {_field(task, 'id')}  {annotator}  "
                    f"{issue.time_s:7.2f} s  {issue.message}"
                )
    say(f"imported {written} annotations into {data / 'labels'}; {problems} need a person's look")


def _malformed(tasks: list[Any]) -> str | None:
    for i, task in enumerate(tasks):
        data = _field(task, "data", None)
        session = _field(data, "session") if isinstance(data, dict) else None
        try:
            SessionId.parse(str(session))
        except ValueError:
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


def _server_tasks(url: str | None, project: str | None):
    client, base = connect(url)
    title = _project(project)
    proj = ensure_project(client, base, title, labeling_config(), annotation_rules())
    return project_tasks(client, base, proj), user_names(client, base)


def _load_tasks(path: Path):
    try:
        tasks = json.loads(path.read_text())
        if not isinstance(tasks, list) or not all(
            isinstance(t, dict) and "data" in t for t in tasks
        ):
            raise ValueError("want a list of tasks with 'data'")
    except (OSError, ValueError) as e:
        fail(f"{path}: not a Label Studio JSON export ({e}); export the project as JSON")
    names = {}
    for t in tasks:
        for a in t.get("annotations", []) or []:
            who = a.get("completed_by")
            if isinstance(who, dict) and "id" in who:
                names[who["id"]] = who.get("email") or f"user-{who['id']}"
    return tasks, names


@app.command()
def agreement(
    data: DataOpt = Path("data"),
    as_json: Annotated[bool, typer.Option("--json", help="print one JSON document")] = False,
) -> None:
    """Percent matching and Cohen's kappa of the double-labeled sessions, on the belt grid."""
    pairs = []
    try:
        by_session = session_labels(data)
    except LabelFileError as e:
        fail(str(e))
    for session, labels in sorted(by_session.items()):
        if len(labels) < 2:
            continue
        first, second = labels[0], labels[1]
        try:
            series = load_belt_series(data, SessionId.parse(session))
        except LogError as e:
            fail(str(e))
        pairs.append(
            pair_agreement(
                session,
                (first.annotator, second.annotator),
                series.t_s,
                first.regions,
                second.regions,
            )
        )
    if not pairs:
        fail(f"{data}: no session has labels from two annotators; run `label import` first")
    mean = {
        k: float(np.nanmean([getattr(p, k) for p in pairs]))
        for k in ("percent4", "kappa4", "percent3", "kappa3")
    }
    if as_json:
        document = {"sessions": [p.__dict__ for p in pairs], "mean": mean, "phases": PHASES4}
        print(json.dumps(_no_nan(document), indent=1, allow_nan=False))
        return
    table = Table(title="agreement on the belt sample grid")
    for col in ("session", "annotators", "samples", "match 4", "kappa 4", "match 3", "kappa 3"):
        table.add_column(col, justify="left" if col in ("session", "annotators") else "right")
    for p in pairs:
        table.add_row(
            p.session,
            " / ".join(p.annotators),
            str(p.samples),
            f"{p.percent4:.1%}",
            f"{p.kappa4:.3f}",
            f"{p.percent3:.1%}",
            f"{p.kappa3:.3f}",
        )
    table.add_row(
        "mean",
        "",
        "",
        f"{mean['percent4']:.1%}",
        f"{mean['kappa4']:.3f}",
        f"{mean['percent3']:.1%}",
        f"{mean['kappa3']:.3f}",
        style="bold",
    )
    (out if out.is_terminal else Console(width=160)).print(table)
    confusion = np.sum([p.confusion4 for p in pairs], axis=0)
    say("confusion (rows first annotator, columns second): " + ", ".join(PHASES4))
    for name, row in zip(PHASES4, confusion, strict=True):
        say(f"  {name:<12} " + " ".join(f"{v:6d}" for v in row))


@app.command()
def build(
    out_dir: Annotated[Path, typer.Option("--out", help="folder to write ommdb-<version>/ in")],
    version: Annotated[str, typer.Option(help="release version, X.Y.Z")],
    data: DataOpt = Path("data"),
    jobs: Annotated[int, typer.Option(help="sessions built in parallel")] = 1,
) -> None:
    """Build the public release from the logs, labels, participants.tsv and release.toml."""
    from ommdb_label.release.build import build_release
    from ommdb_label.release.inputs import InputError, pseudonym_key
    from ommdb_label.release.verify import verify_release

    if not re.fullmatch(r"\d+\.\d+\.\d+", version):
        fail(f"--version {version!r}: use X.Y.Z, e.g. 1.0.0", 2)
    if jobs < 1:
        fail(f"--jobs must be at least 1, got {jobs}", 2)
    try:
        report = build_release(data, out_dir, version, pseudonym_key(), jobs)
    except (InputError, LabelFileError) as e:
        fail(str(e))
    for session, why in report.excluded:
        say(f"left out {session}: {why}")
    problems = verify_release(report.root, data)
    for p in problems:
        say(f"problem: {p}", err)
    if problems:
        fail(f"{report.root}: built but failed its own verification ({len(problems)} problems)")
    say(f"{report.root}: {len(report.included)} sessions, verified")


@app.command()
def verify(
    release: Annotated[Path, typer.Argument(help="a release folder ommdb-<version>/")],
    data: Annotated[
        Path | None,
        typer.Option("--data", help="the data folder it came from, to scan for original ids"),
    ] = None,
) -> None:
    """Re-check a release from its files: checksums, counts, time, labels, folds, privacy."""
    from ommdb_label.release.verify import verify_release

    if not (release / "SHA256SUMS").exists():
        fail(f"{release}: not a release folder (no SHA256SUMS); pass ommdb-<version>/", 2)
    problems = verify_release(release, data)
    for p in problems:
        say(f"problem: {p}")
    if problems:
        fail(f"{release}: {len(problems)} problems")
    say(f"{release}: verified")


@app.command("simulate-annotators")
def simulate_annotators(
    data: DataOpt = Path("data"), url: UrlOpt = None, project: ProjectOpt = None
) -> None:
    """Demo and tests on fake sessions: two simulated annotators label the project's tasks."""
    from ommdb_label.simulated_annotators import annotate, ensure_users

    try:
        client, base = connect(url)
        proj = ensure_project(
            client, base, _project(project), labeling_config(), annotation_rules()
        )
        users = ensure_users(client, base)
        tasks = project_tasks(client, base, proj)
        made = annotate(
            client, base, tasks, lambda s: load_belt_series(data, SessionId.parse(s)), users
        )
    except (StudioError, LogError) as e:
        fail(str(e))
    say(f"simulated annotators made {made} annotations in {proj.title!r}")


def main() -> None:
    sys.exit(run_app(app, err))
