"""The toolkit's command lines as processes, without paying for Python's start each time.

The tests run `python -m ommdb_collect ...` and `ommdb_label` about 430 times, and half of a
short run was the interpreter importing the same modules (0.5 s of CPU for `collect`). Here a
multiprocessing fork server imports the two command lines once; each run is a fresh process
forked from it that runs the package as `python -m` would (`runpy`, as `__main__`), with its
own stdin (/dev/null), stdout, stderr, environment and working folder. So module state never
carries from one run to the next, and exit codes and output are the process's own. The server
has run nothing, so no thread is copied mid-use. `ommdb_model` is forked too, and imports its
modules itself.

What only a spawned interpreter shows stays spawned: the entry points, signals and kills
(`conftest.collect_popen`), and a changed PYTHONPATH (`spawned`)."""

from __future__ import annotations

import multiprocessing
import os
import runpy
import subprocess
import sys
import tempfile
from pathlib import Path

TOOLS = ("collect", "label", "model")
_server = multiprocessing.get_context("forkserver")
# Not ommdb_model's: with torch imported in the server, a forked `label build` took 7.5 s where a
# spawned one took 5.5 s (2026-12-24), and a `label` process never imports torch.
_server.set_forkserver_preload(["ommdb_collect.cli", "ommdb_label.cli"])


def _run_as_main(tool: str, args: list[str], env: dict, out: str, err: str) -> None:
    """In the forked process: its stdio and environment, then the package as `__main__`.
    (multiprocessing has already moved it to the caller's working folder.)"""
    for fd, path, flags in (
        (0, os.devnull, os.O_RDONLY),
        (1, out, os.O_WRONLY),
        (2, err, os.O_WRONLY),
    ):
        opened = os.open(path, flags)
        os.dup2(opened, fd)
        os.close(opened)
    os.environ.clear()
    os.environ.update(env)
    sys.argv = [f"ommdb_{tool}", *args]
    runpy.run_module(f"ommdb_{tool}", run_name="__main__", alter_sys=True)


def run(
    tool: str, *args: str, timeout: float = 120, env: dict | None = None
) -> subprocess.CompletedProcess:
    """`python -m ommdb_<tool> ARGS` in a forked process, as `subprocess.run` would return it
    with text output captured. From one thread at a time: multiprocessing's `start` in one
    thread polls the children another waits for (docs/decisions.md, round 32)."""
    if tool not in TOOLS:
        raise ValueError(f"unknown tool {tool!r}: one of {', '.join(TOOLS)}")
    with tempfile.TemporaryDirectory(prefix="cli-") as folder:
        out, err = Path(folder, "stdout"), Path(folder, "stderr")
        out.touch()
        err.touch()
        environment = dict(os.environ if env is None else env)
        process = _server.Process(
            target=_run_as_main,
            args=(tool, list(args), environment, str(out), str(err)),
        )
        process.start()
        process.join(timeout)
        if process.exitcode is None:
            process.kill()
            process.join()
            raise subprocess.TimeoutExpired(
                [tool, *args], timeout, out.read_text(), err.read_text()
            )
        return subprocess.CompletedProcess(
            [tool, *args], process.exitcode, out.read_text(), err.read_text()
        )


def spawned(
    tool: str, *args: str, timeout: float = 120, env: dict | None = None
) -> subprocess.CompletedProcess:
    """`python -m ommdb_<tool> ARGS` in a new interpreter: for what the fork server cannot
    show, such as a changed PYTHONPATH."""
    return subprocess.run(
        [sys.executable, "-m", f"ommdb_{tool}", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        stdin=subprocess.DEVNULL,
        env=env,
    )
