"""Peak memory: `collect run` on the fake rig for a 90 s and a 10-minute session (in
simulated time; the recorder's queues and the live view's history are bounded, so it must stay
flat), with light frames and with frames as heavy as the Pi camera's, side by side; and `label
build` of 16 sessions, its main process and each worker.

.venv/bin/python bench/bench_memory.py [--minutes 1.5,10] [--sessions 16] [--rigs R,R] [--base DIR]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
from pathlib import Path
from threading import Event

from bench_build import BASE_HELP, KEY, base_folder, prepare, record_base  # beside this script

RUN = [sys.executable, "-m", "ommdb_collect", "run", "--yes"]
RIGS = "fake,rigs/fake-real-weight.toml"


def projected_mb(rig: str, seconds: float) -> float:
    """What `collect run`'s disk check expects the session's log to take."""
    from devices.clock import ManualClock
    from ommdb_collect.disk_space import needed_bytes
    from ommdb_collect.rig_choice import choose_rig
    from protocols.conditions import parse_condition

    condition = parse_condition("breathing-lap")
    built = choose_rig(rig, ManualClock(), condition, "1", "1_breathing-lap_4444", Event())
    return needed_bytes(built.sensors, seconds) / 1e6


def peak_rss_mb(command: list[str]) -> float:
    """The peak resident set of one child process, from the kernel's own accounting."""
    child = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(child.pid, 0)
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"{command[3:6]} failed: {child.stderr.read().decode()[-300:]}")
    return usage.ru_maxrss / 1024  # kB on Linux


def build_in_child(data: Path, out: Path, jobs: int) -> tuple[float, float]:
    """(main process MB, largest worker MB) of one `label build`, measured inside a child
    so that its workers are the only children counted."""
    code = (
        "import resource; from pathlib import Path; "
        "from ommdb_label.release.build import build_release; "
        f"build_release(Path({str(data)!r}), Path({str(out)!r}), '1.0.0', {KEY!r}, jobs={jobs}); "
        "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, "
        "resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(done.stderr[-500:])
    main, workers = (int(v) / 1024 for v in done.stdout.split())
    return main, workers


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--minutes", default="1.5,10", help="session lengths to record")
    parser.add_argument("--sessions", type=int, default=16, help="sessions to build")
    parser.add_argument("--rigs", default=RIGS, help="the rigs to record on, side by side")
    parser.add_argument("--speed", default="sim", help="collect run's --speed")
    parser.add_argument("--base", type=Path, help=BASE_HELP)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        for rig in args.rigs.split(","):
            for minutes in (float(m) for m in args.minutes.split(",")):
                data = root / f"run{minutes}-{Path(rig).stem}"
                session = ["--condition", "breathing-lap", "--cadence", "4444"]
                session += ["--participant", "1", "--rig", rig, "--speed", args.speed]
                duration = ["--duration", str(minutes * 60), "--data", str(data)]
                mb = peak_rss_mb([*RUN, *session, *duration])
                size = sum(p.stat().st_size for p in data.rglob("*.mcap")) / 1e6
                print(
                    f"memory: collect run --rig {rig}, {minutes:4g} min session: "
                    f"peak RSS {mb:6.1f} MB (log {size:.0f} MB; the disk check expected "
                    f"{projected_mb(rig, minutes * 60):.0f} MB for its {minutes:g} min)"
                )
        base = base_folder(args.base, root, "fake")
        record_base(base)
        prepare(base, root / "d", args.sessions)
        for jobs in (1, 2):
            main_mb, worker_mb = build_in_child(root / "d", root / f"out{jobs}", jobs)
            workers = f", largest worker {worker_mb:6.1f} MB" if jobs > 1 else ""
            print(
                f"memory: label build, {args.sessions} sessions, --jobs {jobs}: "
                f"main {main_mb:6.1f} MB{workers}"
            )
    own_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"memory: this bench itself: {own_mb:.0f} MB")


if __name__ == "__main__":
    main()
