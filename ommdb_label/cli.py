"""`label`: export belt curves to Label Studio, import annotations, measure agreement and
build the release (DESIGN.md 9)."""

from __future__ import annotations

import typer

from ommdb_collect import __version__

app = typer.Typer(
    add_completion=False,
    pretty_exceptions_enable=False,
    help="Label OMMDB sessions and build the dataset release.",
)


@app.callback(invoke_without_command=True)
def root(version: bool = typer.Option(False, "--version", help="print the version")) -> None:
    if version:
        print(__version__)


def main() -> None:
    app()
