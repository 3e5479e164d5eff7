"""`collect`: record OMMDB sessions on the robot (DESIGN.md 9).

Expected failures print one line on stderr and exit 1 (the work failed) or 2 (bad usage).
"""

from __future__ import annotations

import json
import math
import signal
import sys
import threading
import zlib
from pathlib import Path
from typing import Annotated, NoReturn

import typer
from rich.console import Console
from rich.live import Live
from rich.table import Table

from devices.base import DeviceError
from devices.clock import Clock, ScaledClock, SystemClock
from ommdb_collect.clock_sync import DEFAULT_MAX_OFFSET_S
from ommdb_collect.inspect import inspect_log
from ommdb_collect.log.reader import LogError, SessionLog
from ommdb_collect.progress import progress_view
from ommdb_collect.rig import fake_rig
from ommdb_collect.run import RunResult, SessionError, check_clock, run_session
from ommdb_collect.session import check_participant
from protocols.cadence import DEFAULT_BRIEF_HOLD_S, parse_cadence
from protocols.conditions import parse_condition
from protocols.runner import ProtocolRunner, ProtocolSettings, placement_instruction

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="Record OMMDB deep-breathing sessions on the Ommie robot.",
)
out = Console()
err = Console(stderr=True)


def say_error(console: Console, message: str) -> None:
    console.print(f"error: {message}", markup=False, highlight=False, soft_wrap=True)


def fail(message: str, code: int = 1) -> NoReturn:
    say_error(err, message)
    raise typer.Exit(code)


def usage(message: str) -> NoReturn:
    fail(message, code=2)


MAX_DURATION_S = 3600.0
MAX_SPEED = 1000.0


def _in_range(option: str, value: float, low: float, high: float, unit: str) -> None:
    """Reject nan, inf, and values outside (low, high]."""
    if not (math.isfinite(value) and low < value <= high):
        usage(f"{option} must be more than {low:g} and at most {high:g} {unit}, got {value}")


@app.command()
def run(
    condition: Annotated[
        str,
        typer.Option(
            help="not-breathing-table | not-breathing-lap | breathing-table | breathing-lap"
        ),
    ],
    cadence: Annotated[str, typer.Option(help="323 | 4444 | 535")],
    participant: Annotated[str, typer.Option(help="participant id, e.g. 101")],
    rig: Annotated[str, typer.Option(help="'fake' (the built-in simulated robot)")] = "fake",
    data: Annotated[
        Path, typer.Option(help="data folder; logs go to DATA/raw/<participant>/")
    ] = Path("data"),
    duration: Annotated[float, typer.Option(help="seconds of breathing")] = 90.0,
    speed: Annotated[
        float, typer.Option(help="fake rig only: run its clock this many times faster")
    ] = 1.0,
    brief_hold: Annotated[
        float, typer.Option(help="seconds of the brief bottom hold of 323 and 535")
    ] = DEFAULT_BRIEF_HOLD_S,
    yes: Annotated[bool, typer.Option("--yes", help="skip the placement prompt")] = False,
    allow_unsynced: Annotated[
        bool, typer.Option("--allow-unsynced", help="record even if chrony is not synchronised")
    ] = False,
    max_offset_ms: Annotated[
        float, typer.Option(help="largest clock offset accepted")
    ] = DEFAULT_MAX_OFFSET_S * 1e3,
) -> None:
    """Run the protocol for one session and record every stream to an MCAP log."""
    try:
        cond = parse_condition(condition)
        cad = parse_cadence(cadence, brief_hold)
        check_participant(participant)
    except ValueError as e:
        usage(str(e))
    _in_range("--duration", duration, 0, MAX_DURATION_S, "seconds")
    _in_range("--speed", speed, 0, MAX_SPEED, "times real time")
    _in_range("--max-offset-ms", max_offset_ms, 0, 1000, "ms")
    if rig != "fake":
        usage(f"unknown rig {rig!r}; valid: fake")
    if speed != 1 and rig != "fake":
        usage("--speed works only with --rig fake")

    clock: Clock = ScaledClock(speed) if speed != 1 else SystemClock()
    seed = zlib.crc32(f"{participant}_{condition}_{cadence}".encode())
    stop = threading.Event()
    the_rig = fake_rig(clock, cond, participant, seed, interrupt=stop)
    settings = ProtocolSettings(cond, cad, duration)
    try:
        synced, clock_warnings = check_clock(the_rig, allow_unsynced, max_offset_ms / 1e3)
    except SessionError as e:
        fail(str(e))
    the_rig.warnings.extend(clock_warnings)
    for w in the_rig.warnings:
        err.print(f"warning: {w}", markup=False, highlight=False)
    if not yes:
        typer.prompt(placement_instruction(cond), default="", show_default=False, prompt_suffix=" ")

    reason = {"text": "stopped"}

    def on_signal(signum: int, _frame: object) -> None:
        reason["text"] = f"interrupted by {signal.Signals(signum).name}"
        stop.set()

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    err.print(f"opening the {the_rig.name} rig's devices", markup=False, highlight=False)
    live: Live | None = None

    def on_start(result: RunResult, runner: ProtocolRunner) -> None:
        nonlocal live
        if out.is_terminal:
            live = Live(
                get_renderable=lambda: progress_view(clock, runner, result.recorder),
                console=out,
                refresh_per_second=4,
            )
            live.start()

    try:
        result = run_session(
            clock,
            the_rig,
            settings,
            participant,
            data,
            stop,
            lambda: reason["text"],
            synced,
            speed,
            on_start,
        )
    except (DeviceError, SessionError) as e:
        fail(str(e))
    finally:
        if live is not None:
            live.stop()
        for s, handler in previous.items():
            signal.signal(s, handler)
    _summary(result)
    if not result.completed:
        fail(
            f"session {result.session} incomplete ({result.end_reason}); log kept at {result.path}"
        )


def _summary(result: RunResult) -> None:
    stats = result.recorder.stats.values()
    parts = ", ".join(
        f"{s.name} {s.received}" + (f" (-{s.dropped})" if s.dropped else "") for s in stats
    )
    state = "completed" if result.completed else "incomplete"
    out.print(
        f"{result.session}: {state}, wrote {result.path} [{parts}]", markup=False, highlight=False
    )


@app.command()
def inspect(
    file: Annotated[Path, typer.Argument(help="a session log (.mcap)")],
    as_json: Annotated[bool, typer.Option("--json", help="print one JSON document")] = False,
) -> None:
    """Per-channel counts, rates, gaps and the session metadata of a log."""
    try:
        with SessionLog(file) as log:
            report = inspect_log(log)
    except LogError as e:
        fail(str(e))
    if as_json:
        print(json.dumps(report, indent=2))
        return
    table = Table(title=str(file))
    for col in ("channel", "count", "rate Hz", "largest gap s", "seq gaps", "span s"):
        table.add_column(col, justify="left" if col == "channel" else "right")
    for c in report["channels"]:
        table.add_row(
            c["topic"],
            str(c["count"]),
            f"{c['mean_rate_hz']:.2f}",
            f"{c['largest_gap_s']:.3f}",
            str(c["sequence_gaps"]),
            f"{c['span_s']:.2f}",
        )
    out.print(table)
    meta = report["metadata"]
    if meta is None:
        out.print("no session metadata")
        return
    md = Table(box=None, show_header=False)
    for key, value in meta.items():
        md.add_row(key, json.dumps(value) if isinstance(value, dict) else str(value))
    out.print(md)


def main() -> None:
    """Run the app with usage errors as one line on stderr (exit 2), not click's panel."""
    sys.exit(run_app(app, err))


def run_app(application: typer.Typer, console: Console) -> int:
    """Typer vendors click, so its usage errors are told by shape: a `format_message` and an
    `exit_code`, as click's ClickException has."""
    try:
        code = typer.main.get_command(application).main(standalone_mode=False)
    except typer.Abort:
        say_error(console, "aborted")
        return 1
    except Exception as e:
        if not (hasattr(e, "format_message") and hasattr(e, "exit_code")):
            raise
        ctx = getattr(e, "ctx", None)
        hint = f" (see `{ctx.command_path} --help`)" if ctx is not None else ""
        say_error(console, f"{e.format_message()}{hint}")
        return e.exit_code
    return code if isinstance(code, int) else 0
