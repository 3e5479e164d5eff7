"""`collect`: record OMMDB sessions on the robot (DESIGN.md 9).

Expected failures print one line on stderr and exit 1 (the work failed) or 2 (bad usage).
"""

from __future__ import annotations

import json
import math
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from ommdb_collect.check import check_rig
from ommdb_collect.clock_sync import DEFAULT_MAX_OFFSET_S
from ommdb_collect.console import DebugOpt, err, fail, new_app, out, run_app, say, set_debug
from ommdb_collect.errors import UsageError
from ommdb_collect.estimator_process import EstimatorProcess
from ommdb_collect.inspect import inspect_log
from ommdb_collect.log.layout import SessionId
from ommdb_collect.log.reader import SessionLog
from ommdb_collect.log.recover import recover as recover_log
from ommdb_collect.log.session import read_session
from ommdb_collect.log_files import check_host, check_participant
from ommdb_collect.plan import next_session, parse_conditions, plan_for, plan_status
from ommdb_collect.plots import plot_session
from ommdb_collect.progress import live_view
from ommdb_collect.rig import Rig
from ommdb_collect.rig_choice import choose_clock, choose_rig, clock_for_check, parse_speed
from ommdb_collect.run import (
    RunResult,
    SessionInputs,
    prepare_rig,
    record_session,
    run_session,
)
from ommdb_collect.status import study_status
from ommdb_collect.stop_signals import stop_on_signals
from protocols.cadence import DEFAULT_BRIEF_HOLD_S, parse_cadence
from protocols.conditions import Condition, parse_condition
from protocols.runner import ProtocolSettings, placement_instruction

app = new_app("Record OMMDB deep-breathing sessions on the Ommie robot.")


@app.callback()
def root(debug: DebugOpt = False) -> None:
    set_debug(debug)


MAX_DURATION_S = 3600.0


def _in_range(option: str, value: float, low: float, high: float, unit: str) -> None:
    """Reject nan, inf, and values outside (low, high]."""
    if not (math.isfinite(value) and low < value <= high):
        raise UsageError(
            f"{option} must be more than {low:g} and at most {high:g} {unit}, got {value}"
        )


# The options `run` and `record` share, and those only `run` takes.
ParticipantOpt = Annotated[str, typer.Option(help="participant id, e.g. 101")]
ConditionOpt = Annotated[
    str | None,
    typer.Option(help="not-breathing-table | not-breathing-lap | breathing-table | breathing-lap"),
]
CadenceOpt = Annotated[str | None, typer.Option(help="323 | 4444 | 535")]
NextOpt = Annotated[
    bool, typer.Option("--next", help="the participant's next planned session (collect plan)")
]
ConditionsOpt = Annotated[
    str | None, typer.Option(help="with --next: the plan's conditions, comma-separated")
]
RigOpt = Annotated[str, typer.Option(help="'fake' (the simulated robot) or a rig profile")]
DataOpt = Annotated[Path, typer.Option(help="data folder; logs go to DATA/raw/<participant>/")]
DurationOpt = Annotated[float, typer.Option(help="seconds of breathing")]
SpeedOpt = Annotated[
    str,
    typer.Option(
        help="fake rig only: run its clock this many times faster, or 'sim' for simulated "
        "time (as fast as the host computes, the same every run)"
    ),
]
BriefHoldOpt = Annotated[
    float, typer.Option(help="seconds of the brief bottom hold of 323 and 535")
]
YesOpt = Annotated[bool, typer.Option("--yes", help="skip the placement prompt")]
UnsyncedOpt = Annotated[
    bool, typer.Option("--allow-unsynced", help="record even if chrony is not synchronised")
]
MaxOffsetOpt = Annotated[float, typer.Option(help="largest clock offset accepted")]
EstimatorOpt = Annotated[
    Path | None,
    typer.Option(
        help="an exported model (python -m ommdb_model export): the live phase estimate, "
        "logged on /estimate/phase; companion-* conditions need it"
    ),
]
MAX_OFFSET_MS = DEFAULT_MAX_OFFSET_S * 1e3


@app.command()
def run(
    participant: ParticipantOpt,
    condition: ConditionOpt = None,
    cadence: CadenceOpt = None,
    next_: NextOpt = False,
    conditions: ConditionsOpt = None,
    rig: RigOpt = "fake",
    data: DataOpt = Path("data"),
    duration: DurationOpt = 90.0,
    speed: SpeedOpt = "1",
    brief_hold: BriefHoldOpt = DEFAULT_BRIEF_HOLD_S,
    yes: YesOpt = False,
    allow_unsynced: UnsyncedOpt = False,
    max_offset_ms: MaxOffsetOpt = MAX_OFFSET_MS,
    estimator: EstimatorOpt = None,
) -> None:
    """Run the protocol for one session and record every stream to an MCAP log."""
    check_participant(participant)
    if next_:
        condition, cadence = _next_planned(data, participant, conditions)
    settings = _protocol_settings(condition, cadence, brief_hold, duration)
    seed_id = f"{participant}_{condition}_{cadence}"
    inputs = _inputs(rig, speed, seed_id, settings.condition, participant, data)
    synced = _prepare(inputs.rig, allow_unsynced, max_offset_ms)
    if settings.condition.follows_person and estimator is None:
        raise UsageError(f"--condition {settings.condition.name} needs --estimator MODEL.onnx")
    with _estimator(estimator) as live_model:
        if not yes:
            typer.prompt(
                placement_instruction(settings.condition), "", show_default=False, prompt_suffix=" "
            )
        with stop_on_signals(inputs.stop) as stop_reason, live_view(inputs.clock, out) as on_start:
            say(f"opening the {inputs.rig.name} rig's devices", err)  # a Ctrl+C now is handled
            ready = replace(inputs, stop_reason=stop_reason, synchronised=synced)
            result = run_session(ready, settings, participant, on_start, live_model)
    _summary(result)
    if result.verdict is not None:
        say(f"verdict: {result.verdict.line}")
    if not result.completed:
        fail(
            f"session {result.session} incomplete ({result.end_reason}); log kept at {result.path}"
        )


@contextmanager
def _estimator(model: Path | None) -> Iterator[EstimatorProcess | None]:
    """The estimator's process, started (the model checked) before the placement prompt."""
    if model is None:
        yield None
        return
    process = EstimatorProcess(model)
    try:
        process.start()
        say(f"live estimator ready: {model} ({process.metadata['fold']})", err)
        yield process
    finally:
        process.close()


def _protocol_settings(
    condition: str | None, cadence: str | None, brief_hold: float, duration: float
) -> ProtocolSettings:
    for option, value in (("--condition", condition), ("--cadence", cadence)):
        if value is None:
            raise UsageError(f"Missing option '{option}' (or --next, the plan's next session)")
    cond, cad = parse_condition(condition), parse_cadence(cadence, brief_hold)
    _in_range("--duration", duration, 0, MAX_DURATION_S, "seconds")
    return ProtocolSettings(cond, cad, duration)


def _next_planned(data: Path, participant: str, conditions: str | None) -> tuple[str, str]:
    """The plan's next unfinished session; exit 0 with a line when there is none."""
    plan = plan_for(data, participant, parse_conditions(conditions))
    planned = next_session(plan_status(data, plan))
    if planned is None:
        say(f"participant {participant} is finished: all {len(plan.sessions)} sessions done")
        raise typer.Exit(0)
    s, takes = planned.session, len(planned.takes)
    why = f" (take {takes + 1}: the last one was {planned.state})" if takes else ""
    say(f"next for {participant}: {s.condition} {s.cadence}{why}", err)
    return s.condition, s.cadence


@app.command()
def plan(
    participant: Annotated[str, typer.Option(help="participant id, e.g. 101")],
    conditions: Annotated[
        str | None, typer.Option(help="a subset, comma-separated (e.g. the not-breathing phase)")
    ] = None,
    data: Annotated[Path, typer.Option(help="data folder")] = Path("data"),
    as_json: Annotated[bool, typer.Option("--json", help="print one JSON document")] = False,
) -> None:
    """The participant's sessions in counterbalanced order, and what is done of them."""
    check_participant(participant)
    the_plan = plan_for(data, participant, parse_conditions(conditions))
    status = plan_status(data, the_plan)
    if as_json:
        rows = [
            {"order": i + 1, "session": str(p.session), "state": p.state, "takes": len(p.takes)}
            for i, p in enumerate(status)
        ]
        print(json.dumps({"participant": participant, "row": the_plan.row, "sessions": rows}))
        return
    table = Table(title=f"plan for participant {participant} (Latin square row {the_plan.row})")
    for col in ("#", "condition", "cadence", "state", "takes"):
        table.add_column(col, justify="right" if col in ("#", "takes") else "left")
    for i, p in enumerate(status):
        style = None if p.finished else ("yellow" if p.takes else None)
        table.add_row(
            str(i + 1),
            p.session.condition,
            p.session.cadence,
            p.state,
            str(len(p.takes)),
            style=style,
        )
    out.print(table)
    left = sum(not p.finished for p in status)
    say(f"{len(status) - left} done, {left} to go" + ("" if left else ": finished"))


@app.command()
def status(
    data: Annotated[Path, typer.Option(help="data folder")] = Path("data"),
    as_json: Annotated[bool, typer.Option("--json", help="print one JSON document")] = False,
) -> None:
    """The whole study at a glance: per participant, per condition and cadence, and what
    would keep sessions out of the next release."""
    report = study_status(data)
    if as_json:
        print(json.dumps(report.as_dict()))
        return
    table = Table(title=f"study in {data}")
    columns = ("participant", "recorded", "usable", "incomplete", "retaken", "labeled", "x2")
    for col in (*columns, "on cue"):
        table.add_column(col, justify="left" if col == "participant" else "right")
    for r in report.participants:
        table.add_row(
            r.participant,
            str(r.recorded),
            str(r.usable),
            str(r.incomplete),
            str(r.retaken),
            str(r.labeled),
            str(r.double_labeled),
            "-" if r.on_cue_share is None else f"{r.on_cue_share:.0%}",
        )
    out.print(table)
    totals = Table(title="per condition and cadence")
    for col in ("condition cadence", "recorded", "planned"):
        totals.add_column(col, justify="left" if col.startswith("condition") else "right")
    for key, counts in report.per_condition_cadence.items():
        totals.add_row(key, str(counts["recorded"]), str(counts["planned"]))
    out.print(totals)
    say(f"missing from the next release: {len(report.missing_from_release) or 'none'}")
    for line in report.missing_from_release:
        say(f"  {line}")
    if report.extension_sessions:
        say(
            f"extension sessions, outside the study and its release: "
            f"{', '.join(report.extension_sessions)}"
        )


def _inputs(
    rig: str, speed: str, session_id: str, condition: Condition, participant: str, data: Path
) -> SessionInputs:
    """The clock and rig a session records on, and its stop request (set by signals)."""
    pace = parse_speed(speed)
    clock = choose_clock(rig, pace, session_id)
    stop = threading.Event()
    the_rig = choose_rig(rig, clock, condition, participant, session_id, stop)
    return SessionInputs(clock, the_rig, data, stop, lambda: "stopped", False, pace)


def _prepare(rig: Rig, allow_unsynced: bool, max_offset_ms: float) -> bool:
    """The clock check both `run` and `record` make, and the rig's warnings shown."""
    _in_range("--max-offset-ms", max_offset_ms, 0, 1000, "ms")
    synced = prepare_rig(rig, allow_unsynced, max_offset_ms / 1e3)
    for w in rig.warnings:
        say(f"warning: {w}", err)
    return synced


def _summary(result: RunResult) -> None:
    stats = result.recorder.stats.values()
    parts = ", ".join(
        f"{s.name} {s.received}" + (f" (-{s.dropped})" if s.dropped else "") for s in stats
    )
    if result.live is not None:
        e = result.live.stats
        parts += f", estimate {e.estimates}" + (f" (-{e.dropped})" if e.dropped else "")
    state = "completed" if result.completed else "incomplete"
    say(f"{result.session}: {state}, wrote {result.path} [{parts}]")


@app.command()
def inspect(
    file: Annotated[Path, typer.Argument(help="a session log (.mcap)")],
    as_json: Annotated[bool, typer.Option("--json", help="print one JSON document")] = False,
    plot: Annotated[
        Path | None, typer.Option("--plot", help="also draw the session to this PNG")
    ] = None,
) -> None:
    """Per-channel counts, rates, gaps and the session metadata of a log."""
    with SessionLog(file) as log:
        report = inspect_log(log)
    if plot is not None:
        if plot.exists():
            raise UsageError(f"{plot} exists; nothing is overwritten, choose another --plot")
        plot_session(read_session([file]), plot)
    if as_json:
        print(json.dumps(report, indent=2))
        return
    say(_channel_table(str(file), report["channels"]))
    stalls = report["stalls"]
    say(
        "stalls: " + (", ".join(f"{s['device']} {s['duration_s']:.2f} s" for s in stalls) or "none")
    )
    meta = report["metadata"]
    if meta is None:
        say("no session metadata")
        return
    md = Table(box=None, show_header=False)
    for key, value in meta.items():
        md.add_row(key, json.dumps(value) if isinstance(value, dict) else str(value))
    out.print(md)


def _channel_table(title: str, channels: list[dict]) -> Table:
    table = Table(title=title)
    for col in ("channel", "count", "rate Hz", "largest gap s", "seq gaps", "span s"):
        table.add_column(col, justify="left" if col == "channel" else "right")
    for c in channels:
        table.add_row(
            c["topic"],
            str(c["count"]),
            f"{c['mean_rate_hz']:.2f}",
            f"{c['largest_gap_s']:.3f}",
            str(c["sequence_gaps"]),
            f"{c['span_s']:.2f}",
        )
    return table


@app.command()
def check(
    rig: Annotated[str, typer.Option(help="'fake' or a rig profile (.toml)")] = "fake",
    seconds: Annotated[float, typer.Option(help="how long to read each device")] = 3.0,
    max_offset_ms: MaxOffsetOpt = MAX_OFFSET_MS,
) -> None:
    """Open each device, read for a few seconds, compare rates, check the clock."""
    _in_range("--seconds", seconds, 0, 60, "s")
    _in_range("--max-offset-ms", max_offset_ms, 0, 1000, "ms")
    clock = clock_for_check(rig)
    the_rig = choose_rig(
        rig, clock, parse_condition("breathing-table"), "check", "check", threading.Event()
    )
    rows = check_rig(clock, the_rig, seconds, max_offset_ms / 1e3)
    table = Table(title=f"collect check: rig {the_rig.name}")
    for col in ("device", "status", "model", "serial", "rate Hz", "expected", "detail"):
        table.add_column(col, justify="right" if "Hz" in col or col == "expected" else "left")
    for r in rows:
        table.add_row(
            r.device,
            "ok" if r.ok else "FAILED",
            r.model,
            r.serial,
            "" if r.measured_hz is None else f"{r.measured_hz:.1f}",
            "" if r.expected_hz is None else f"{r.expected_hz:g}",
            r.detail,
            style=None if r.ok else "red",
        )
    # the detail column carries whole sentences: give a pipe or file room for them
    (out if out.is_terminal else Console(width=200)).print(table)
    failed = [r.device for r in rows if not r.ok]
    if failed:
        fail(f"check failed for {', '.join(failed)}")


@app.command()
def record(
    rig: Annotated[str, typer.Option(help="'fake' or a rig profile (.toml)")],
    session_id: Annotated[
        str, typer.Option(help="the session this host records, e.g. 101_breathing-lap_4444")
    ],
    duration: Annotated[float, typer.Option(help="seconds to record")],
    data: Annotated[Path, typer.Option(help="data folder")] = Path("data"),
    host: Annotated[str | None, typer.Option(help="host name in the file name")] = None,
    speed: SpeedOpt = "1",
    allow_unsynced: UnsyncedOpt = False,
    max_offset_ms: MaxOffsetOpt = MAX_OFFSET_MS,
) -> None:
    """Record a rig with no protocol for an existing session: a second host, e.g. the belt."""
    session = SessionId.parse(session_id)
    if host is not None:
        check_host(host)
    _in_range("--duration", duration, 0, MAX_DURATION_S, "seconds")
    condition = parse_condition(session.condition)
    inputs = _inputs(rig, speed, session_id, condition, session.participant, data)
    synced = _prepare(inputs.rig, allow_unsynced, max_offset_ms)
    with stop_on_signals(inputs.stop) as stop_reason:
        ready = replace(inputs, stop_reason=stop_reason, synchronised=synced)
        result = record_session(ready, session, duration, host)
    _summary(result)
    if not result.completed:
        fail(f"recording {result.path} incomplete ({result.end_reason})")


@app.command()
def recover(file: Annotated[Path, typer.Argument(help="a cut-off session log (.mcap)")]) -> None:
    """Write FILE.recovered.mcap: a valid, indexed copy of what a cut-off log still holds."""
    done = recover_log(file)
    state = f"damaged at {done.damaged_at}" if done.damaged_at else "the file ended cleanly"
    say(f"{done.output}: {done.messages} messages recovered ({state})")


def main() -> None:
    """Run the app with usage errors as one line on stderr (exit 2), not click's panel."""
    sys.exit(run_app(app, err))
