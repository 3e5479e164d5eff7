"""Console plumbing both command lines share: one-line errors and usage errors as one line.

`ommdb_label` imports this module and the log format, nothing else of `ommdb_collect`."""

from __future__ import annotations

from typing import NoReturn

import typer
from rich.console import Console

out = Console()
err = Console(stderr=True)


def new_app(help_text: str) -> typer.Typer:
    return typer.Typer(
        add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False, help=help_text
    )


def say(message: str, console: Console = out) -> None:
    """One plain line: no rich markup, no highlighting, no wrapping of long paths."""
    console.print(message, markup=False, highlight=False, soft_wrap=True)


def say_error(console: Console, message: str) -> None:
    say(f"error: {message}", console)


def fail(message: str, code: int = 1) -> NoReturn:
    """One line on stderr and exit `code`: 1 the work failed, 2 bad usage (DESIGN.md 9)."""
    say_error(err, message)
    raise typer.Exit(code)


def run_app(application: typer.Typer, console: Console) -> int:
    """Run a Typer app; its usage errors print one line (exit 2), not click's panel.

    Typer vendors click, so usage errors are told by shape: a `format_message` and an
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
