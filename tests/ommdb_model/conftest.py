import subprocess

from tests import cli_process


def model(*args: str) -> subprocess.CompletedProcess:
    """`python -m ommdb_model ARGS`, forked from a process that imported it (and torch) once."""
    return cli_process.run("model", *args, timeout=600)
