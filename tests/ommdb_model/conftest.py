import subprocess

from tests import cli_process


def model(*args: str) -> subprocess.CompletedProcess:
    """`python -m ommdb_model ARGS`, forked from the tests' fork server; it imports torch itself
    (tests/cli_process.py says why the server does not)."""
    return cli_process.run("model", *args, timeout=600)
