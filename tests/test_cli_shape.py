"""The command lines parse, call and print (issue 25): no function of a `cli.py` is longer
than 40 lines. A command's options are declared in its signature, one or three lines each,
so the count starts below the signature and the docstring; blank lines and comments
count."""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MOST_LINES = 40


def body_lines(function: ast.FunctionDef) -> int:
    body = function.body
    if isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
        body = body[1:] or body  # below the docstring
    return function.end_lineno - body[0].lineno + 1


def test_no_command_line_function_is_over_40_lines():
    long = {
        f"{path.relative_to(REPO)}:{node.lineno} {node.name}": body_lines(node)
        for path in sorted(REPO.glob("*/cli.py"))
        for node in ast.walk(ast.parse(path.read_text()))
        if isinstance(node, ast.FunctionDef) and body_lines(node) > MOST_LINES
    }
    assert len(list(REPO.glob("*/cli.py"))) == 3  # collect, label and the model
    assert long == {}
