"""`label`: export belt curves to Label Studio, import annotations, measure agreement
(DESIGN.md 7, 9). The API key comes from LABEL_STUDIO_API_KEY only."""

from __future__ import annotations

import importlib.util
import json
import os
import re
import sys
from contextlib import contextmanager
from importlib.metadata import version as package_version
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from ommdb_collect.console import DebugOpt, err, fail, new_app, out, run_app, say, set_debug
from ommdb_collect.log.layout import SessionId
from ommdb_label.errors import LabelError, LabelUsageError

app = new_app("Label OMMDB sessions and build the dataset release.")
DEFAULT_PROJECT = "OMMDB breathing phases"
# what the `label` extra brings (pyproject.toml); the robot's light install has none of it
LABEL_EXTRA = ("label_studio_sdk", "pyarrow", "mlcroissant", "datasets", "threadpoolctl")

DataOpt = Annotated[Path, typer.Option("--data", help="data folder")]
UrlOpt = Annotated[
    str | None, typer.Option("--url", help="Label Studio URL [env LABEL_STUDIO_URL]")
]
ProjectOpt = Annotated[
    str | None, typer.Option("--project", help="project title [env OMMDB_LS_PROJECT]")
]


def _project(title: str | None) -> str:
    return title or os.environ.get("OMMDB_LS_PROJECT") or DEFAULT_PROJECT


def _require_label_extra() -> None:
    missing = [m for m in LABEL_EXTRA if importlib.util.find_spec(m) is None]
    if missing:
        fail(
            f"label needs the 'label' extra ({', '.join(missing)} missing): "
            "pip install 'ommdb-toolkit[label]'"
        )


@app.callback(invoke_without_command=True)
def root(
    ctx: typer.Context,
    version: Annotated[bool, typer.Option("--version", help="print the version")] = False,
    debug: DebugOpt = False,
) -> None:
    set_debug(debug)
    if version:
        print(package_version("ommdb-toolkit"))
    if ctx.invoked_subcommand is not None:
        _require_label_extra()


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
    from ommdb_label.export import completed_sessions, post_tasks, tasks_for, write_task_files
    from ommdb_label.label_store import write_overlap
    from ommdb_label.overlap import pick_overlap

    if not 0 <= overlap <= 1:
        raise LabelUsageError(f"--overlap must be between 0 and 1, got {overlap}")
    sessions, skipped = completed_sessions(data)
    for line in skipped:
        say(f"skipped {line}", err)
    if not sessions:
        fail(f"{data}: no completed session to export; record one with `collect run`")
    doubled = pick_overlap([s.id for s in sessions], overlap, seed)
    tasks = tasks_for(sessions, doubled)
    if to_dir is not None:
        written = write_task_files(to_dir, tasks)
        overlap_file = write_overlap(data, doubled, overlap, seed)
        say(f"wrote {len(tasks)} tasks to {written}; overlap {len(doubled)} in {overlap_file}")
        return
    posted = post_tasks(url, _project(project), tasks)
    write_overlap(data, doubled, overlap, seed)
    say(
        f"project {posted.project.title!r} (id {posted.project.id}): {posted.new} new tasks, "
        f"{posted.already} already there; overlap {len(doubled)} sessions"
    )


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
    from ommdb_label.importing import import_tasks, read_export

    if from_file is not None:
        tasks, users, where = read_export(from_file), {}, str(from_file)
    else:
        tasks, users = _server_tasks(url, project)
        where = "the server's tasks"
    report = import_tasks(data, tasks, users, where)
    for i in report.issues:
        mark = "fixed" if i.issue.fixed else "CHECK"
        say(f"{mark}  task {i.task}  {i.annotator}  {i.issue.time_s:7.2f} s  {i.issue.message}")
    say(
        f"imported {report.written} annotations into {data / 'labels'}; "
        f"{report.need_a_look} need a person's look"
    )


def _server_tasks(url: str | None, project: str | None):
    from ommdb_label.studio import connect, ensure_project, project_tasks, user_names
    from ommdb_label.studio_config import annotation_rules, labeling_config

    client, base = connect(url)
    proj = ensure_project(client, base, _project(project), labeling_config(), annotation_rules())
    return project_tasks(client, base, proj), user_names(client, base)


def _no_nan(value):
    """NaN (nothing to compare, or a single class) becomes null: strict JSON has no NaN."""
    if isinstance(value, float) and value != value:
        return None
    if isinstance(value, dict):
        return {k: _no_nan(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_no_nan(v) for v in value]
    return value


@app.command()
def agreement(
    data: DataOpt = Path("data"),
    as_json: Annotated[bool, typer.Option("--json", help="print one JSON document")] = False,
) -> None:
    """Percent matching and Cohen's kappa of the double-labeled sessions, on the belt grid."""
    from ommdb_label.agreement import study_agreement
    from ommdb_label.phases import PHASES4

    study = study_agreement(data)
    pairs, mean = study.pairs, study.mean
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
    say("confusion (rows first annotator, columns second): " + ", ".join(PHASES4))
    for name, row in zip(PHASES4, study.confusion4, strict=True):
        say(f"  {name:<12} " + " ".join(f"{v:6d}" for v in row))


@app.command()
def build(
    out_dir: Annotated[Path, typer.Option("--out", help="folder to write ommdb-<version>/ in")],
    version: Annotated[str, typer.Option(help="release version, X.Y.Z")],
    data: DataOpt = Path("data"),
    jobs: Annotated[
        int | None, typer.Option(help="sessions built in parallel (default: one per core)")
    ] = None,
    cache: Annotated[
        Path | None,
        typer.Option(
            help="where built sessions are kept for the next build (default: DATA/cache/"
            "release-sessions)"
        ),
    ] = None,
    no_cache: Annotated[
        bool, typer.Option("--no-cache", help="build every session afresh, keeping none")
    ] = False,
    scheduler: Annotated[
        str | None,
        typer.Option(
            help="a Dask scheduler, tcp://HOST:PORT, to build sessions on its workers (they "
            "must see --data and --out at the same paths; the 'cluster' extra)"
        ),
    ] = None,
) -> None:
    """Build the public release from the logs, labels, participants.tsv and release.toml."""
    from ommdb_label.release.build import build_release
    from ommdb_label.release.inputs import pseudonym_key
    from ommdb_label.release.session_cache import default_cache

    if not re.fullmatch(r"\d+\.\d+\.\d+", version):
        raise LabelUsageError(f"--version {version!r}: use X.Y.Z, e.g. 1.0.0")
    if jobs is not None and jobs < 1:
        raise LabelUsageError(f"--jobs must be at least 1, got {jobs}")
    jobs = jobs or os.cpu_count() or 1
    kept = None if no_cache else (cache or default_cache(data))
    with _cluster(scheduler) as executor:
        report = build_release(
            data, out_dir, version, pseudonym_key(), jobs, _fresh(), executor, kept
        )
    _say_built(report, cached=kept is not None)


def _say_built(report, cached: bool) -> None:
    """What the build left out, kept with a warning and found wrong; exit 1 on a problem."""
    from ommdb_label.release.build import camera_placed_line

    for session, why in report.excluded:
        say(f"left out {session}: {why}")
    for misaligned in report.misaligned:
        say(f"kept, misaligned: {misaligned}")
    for stall in report.stalls:
        say(f"kept, with a stall: {stall}")
    say(camera_placed_line(report))
    problems = report.problems
    for p in problems:
        say(f"problem: {p}", err)
    if problems:
        fail(
            f"{report.root}: built but failed its own verification ({len(problems)} "
            f"problem{'s' * (len(problems) != 1)})"
        )
    reused = f", {report.reused} of them from the cache" if cached else ""
    say(f"{report.root}: {len(report.included)} sessions{reused}, verified")


@contextmanager
def _cluster(address: str | None):
    """The Dask cluster's executor at `address`, or None to build on this machine."""
    if address is None:
        yield None
        return
    if not re.fullmatch(r"(tcp|tls)://[^\s/]+:\d+", address):
        raise LabelUsageError(f"--scheduler {address!r}: use tcp://HOST:PORT")
    if importlib.util.find_spec("distributed") is None:
        fail("--scheduler needs the 'cluster' extra: pip install 'ommdb-toolkit[cluster]'")
    from distributed import Client

    try:
        client = Client(address, timeout=10)
    except (OSError, TimeoutError) as e:
        fail(f"--scheduler {address}: cannot reach the Dask scheduler ({type(e).__name__})")
    with client:
        workers = len(client.scheduler_info().get("workers", {}))
        say(f"building sessions on the Dask cluster at {address} ({workers} workers)")
        yield client.get_executor()


def _fresh() -> bool:
    """A process that has not imported mlcroissant yet: verify's Croissant check then runs in
    a process of its own beside the rest (`verify._beside`)."""
    return "mlcroissant" not in sys.modules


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
        raise LabelUsageError(
            f"{release}: not a release folder (no SHA256SUMS); pass ommdb-<version>/"
        )
    problems = verify_release(release, data, fresh_process=_fresh())
    for p in problems:
        say(f"problem: {p}")
    if problems:
        fail(f"{release}: {len(problems)} problem{'s' * (len(problems) != 1)}")
    say(f"{release}: verified")


@app.command()
def preview(
    session: Annotated[str, typer.Argument(help="a session id, e.g. 101_breathing-lap_4444")],
    plot: Annotated[Path, typer.Option("--plot", help="the PNG to write")],
    data: DataOpt = Path("data"),
) -> None:
    """Draw a session's belt with each annotator's phases and the pre-annotation."""
    from ommdb_collect.log.session import load_session
    from ommdb_label.label_store import session_labels
    from ommdb_label.preview import plot_preview

    sid = SessionId.parse(session)
    if plot.exists():
        raise LabelUsageError(f"{plot} exists; nothing is overwritten, choose another --plot")
    labels = session_labels(data).get(str(sid), [])
    rows = plot_preview(load_session(data, sid), labels, plot)
    say(f"wrote {plot}: {', '.join(rows)}")


@app.command("simulate-annotators")
def simulate_annotators(
    data: DataOpt = Path("data"), url: UrlOpt = None, project: ProjectOpt = None
) -> None:
    """Demo and tests on fake sessions: two simulated annotators label the project's tasks."""
    from ommdb_collect.log.session import load_session
    from ommdb_label.simulated_annotators import annotate, ensure_users
    from ommdb_label.studio import connect, ensure_project, project_tasks
    from ommdb_label.studio_config import annotation_rules, labeling_config

    client, base = connect(url)
    proj = ensure_project(client, base, _project(project), labeling_config(), annotation_rules())
    users = ensure_users(client, base)
    tasks = project_tasks(client, base, proj)
    made = annotate(client, base, tasks, lambda s: load_session(data, SessionId.parse(s)), users)
    say(f"simulated annotators made {made} annotations in {proj.title!r}")


def main() -> None:
    sys.exit(run_app(app, err, (LabelError,)))
