"""Console plumbing both command lines share: one-line errors, usage errors as one line, and
the one handler that maps each package's exception root to its line and exit code.

`ommdb_label` imports this module and the log format, nothing else of `ommdb_collect`."""

from __future__ import annotations

import traceback
from typing import Annotated, NoReturn

import typer
from rich.console import Console

from devices.base import DeviceError
from ommdb_collect.errors import CollectError
from ommdb_collect.log.errors import LogError
from protocols.errors import ProtocolError

out = Console()
err = Console(stderr=True)

# Each package's one exception root; each carries its message and `exit_code`.
EXPECTED_ERRORS: tuple[type[Exception], ...] = (DeviceError, ProtocolError, LogError, CollectError)
_debug = {"on": False}

DebugOpt = Annotated[
    bool, typer.Option("--debug", help="on an error, also show its cause (a traceback)")
]


def new_app(help_text: str) -> typer.Typer:
    return typer.Typer(
        add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False, help=help_text
    )


def set_debug(on: bool) -> None:
    _debug["on"] = on


def say(message: str, console: Console = out) -> None:
    """One plain line: no rich markup, no highlighting, no wrapping of long paths."""
    console.print(message, markup=False, highlight=False, soft_wrap=True)


def say_error(console: Console, message: str) -> None:
    say(f"error: {message}", console)


def fail(message: str) -> NoReturn:
    """One line on stderr and exit 1: the work failed (DESIGN.md 9). Bad usage raises its
    package's usage error instead (`UsageError`, `LabelUsageError`), which exits 2."""
    say_error(err, message)
    raise typer.Exit(1)


def run_app(
    application: typer.Typer,
    console: Console,
    expected: tuple[type[Exception], ...] = (),
    args: list[str] | None = None,
) -> int:
    """Run a Typer app. An expected error (an instance of a package root, `EXPECTED_ERRORS`
    plus `expected`) prints its one line and exits with its code; with --debug its cause
    follows. Usage errors print one line (exit 2), not click's panel. Anything else is a bug
    and stays a traceback.

    Typer vendors click, so usage errors are told by shape: a `format_message` and an
    `exit_code`, as click's ClickException has. `args` default to the command line's."""
    try:
        code = typer.main.get_command(application).main(args=args, standalone_mode=False)
    except typer.Abort:
        say_error(console, "aborted")
        return 1
    except (*EXPECTED_ERRORS, *expected) as e:
        say_error(console, str(e))
        if _debug["on"]:
            console.print(
                "".join(traceback.format_exception(e)),
                markup=False,
                highlight=False,
                soft_wrap=True,
            )
        return int(getattr(e, "exit_code", 1))
    except Exception as e:
        if not (hasattr(e, "format_message") and hasattr(e, "exit_code")):
            raise
        ctx = getattr(e, "ctx", None)
        hint = f" (see `{ctx.command_path} --help`)" if ctx is not None else ""
        say_error(console, f"{e.format_message()}{hint}")
        return e.exit_code
    return code if isinstance(code, int) else 0
