"""Labeling at study scale against a real Label Studio on 127.0.0.1: `label export` of 280
sessions (the paper's count) with pre-annotations, the simulated annotators' posts, and
`label import` of every annotation back, each timed from the command line.

The sessions are copies, under new participant ids, of four recorded fake sessions (one per
condition, 4444, `--duration` seconds), each log rewritten with its new id.

.venv/bin/python bench/bench_studio.py [--sessions 280] [--duration 90]
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

from fake_sessions import record  # beside this script

from ommdb_collect.log.vocabulary import CONDITIONS

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the log surgery of tests/
from tests.log_surgery import copy_log, renamed  # noqa: E402


def copies(base: Path, data: Path, sessions: int) -> None:
    for i in range(sessions):
        participant, condition = str(400 + i // 4), CONDITIONS[i % 4]
        session = f"{participant}_{condition}_4444"
        source = base / "raw" / "300" / f"300_{condition}_4444.mcap"
        copy_log(
            source,
            data / "raw" / participant / f"{session}.mcap",
            metadata=renamed(session, participant),
        )


def label(*args: str, env: dict) -> float:
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "ommdb_label", *args], env=env, capture_output=True, text=True
    )
    if done.returncode != 0:
        raise SystemExit(f"label {args[0]} failed: {done.stderr.strip()[-400:]}")
    return time.perf_counter() - start


def start_server(home: Path, env: dict) -> subprocess.Popen:
    server = subprocess.Popen(
        [str(ROOT / "scripts" / "label-studio"), str(home), env["PORT"]], env=env
    )
    url = env["LABEL_STUDIO_URL"]
    for _ in range(300):
        try:
            with urllib.request.urlopen(f"{url}/health", timeout=2):
                return server
        except OSError:
            time.sleep(1)
    server.kill()
    raise SystemExit(f"Label Studio did not start; see {home / 'server.log'}")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--sessions", type=int, default=280)
    parser.add_argument("--duration", type=float, default=90)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = str(s.getsockname()[1])
        env = {
            **os.environ,
            "PORT": port,
            "LABEL_STUDIO_URL": f"http://127.0.0.1:{port}",
            "LABEL_STUDIO_API_KEY": secrets.token_hex(20),
            "OMMDB_LS_PROJECT": "bench",
        }
        server = start_server(root / "ls", env)
        try:
            base = root / "base"
            record(
                base,
                [("300", c, "4444") for c in CONDITIONS],
                extra=("--duration", str(args.duration)),
            )
            data = root / "data"
            copies(base, data, args.sessions)
            d = ["--data", str(data)]
            export_s = label("export", *d, "--overlap", "0.1", "--seed", "1", env=env)
            label("export", *d, "--to-dir", str(root / "files"), env=env)
            tasks = json.loads((root / "files" / "tasks.json").read_text())
            sizes = sorted(len(json.dumps(t)) for t in tasks)
            annotate_s = label("simulate-annotators", *d, env=env)
            import_s = label("import", *d, env=env)
            labeled = len(list((data / "labels").glob("*/*.json")))
        finally:
            server.terminate()
            server.wait(30)
    print(f"studio: {args.sessions} sessions of {args.duration:g} s, Label Studio on 127.0.0.1")
    print(f"studio: one task {sizes[len(sizes) // 2] / 1e3:.0f} kB (median, JSON)")
    print(f"studio: label export (pre-annotations included)    {export_s:6.1f} s  goal < 60 s")
    print(f"studio: simulated annotators post their annotations {annotate_s:6.1f} s")
    print(
        f"studio: label import of {labeled} annotations            {import_s:6.1f} s  goal < 60 s"
    )


if __name__ == "__main__":
    main()
