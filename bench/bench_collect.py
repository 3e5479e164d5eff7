"""Benchmarks of the recording path; prints figures and ratios against baselines run here.

.venv/bin/python bench/bench_collect.py [--hogs 2]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
from mcap.writer import CompressionType, Writer

from devices.simulation.egomotion import LapMotion
from devices.simulation.scene import SyntheticScene
from devices.simulation.world import FOCAL_PX
from ommdb_collect.log.records import encode_json
from ommdb_collect.log.topics import BELT
from ommdb_collect.log.writer import SessionLogWriter, durable


def lap_offsets(n: int) -> list[tuple[float, float, float]]:
    lap = LapMotion(seed=1)
    out = []
    for i in range(n):
        t = i / 30
        tilt = lap.tilt(t)
        chest = -7 * (0.5 + 0.5 * np.sin(2 * np.pi * t / 16))
        out.append((chest, FOCAL_PX * tilt[1], FOCAL_PX * tilt[0]))
    return out


def bench_scene(n: int = 900) -> None:
    """A lap's 30 s of poses (its shake below a pixel, as the world gives it) rendered
    three ways, and a still table's prewarm."""
    offsets = lap_offsets(n)
    scene = SyntheticScene(seed=2, max_view_px=3)
    start = time.perf_counter()
    for o in offsets:
        scene._encode(scene._frame(scene._key(*o)))  # baseline: encode every frame
    encode_fps = n / (time.perf_counter() - start)
    rates = []
    for _ in range(2):  # first each pose is encoded when first shown, then all are memoised
        start = time.perf_counter()
        for o in offsets:
            scene.render(*o)
        rates.append(n / (time.perf_counter() - start))
    still = SyntheticScene(seed=2)
    warm = time.perf_counter()
    still.prewarm()
    prewarm_s = time.perf_counter() - warm
    print(f"scene: encode every frame {encode_fps:8.0f} fps (baseline)")
    print(f"scene: memoised, first    {rates[0]:8.0f} fps  ratio {rates[0] / encode_fps:6.1f}x")
    print(f"scene: memoised, again    {rates[1]:8.0f} fps  ratio {rates[1] / encode_fps:6.0f}x")
    print(f"scene: {scene.distinct_frames} distinct lap pictures in {n} frames")
    print(f"scene: a still table's prewarm, {still.distinct_frames} pictures: {prewarm_s:.2f} s")
    print(f"scene: 10x speed needs    {30 * 10:8.0f} fps; 50x {30 * 50:.0f}")


def bench_writer(n: int = 20 * 3600) -> None:
    """An hour of belt samples: our writer (a flush per second) against a bare mcap Writer."""
    payloads = [encode_json({"force_n": 5 + np.sin(i / 20)}) for i in range(n)]

    def bare() -> float:
        buf = io.BytesIO()
        w = Writer(buf, compression=CompressionType.ZSTD)
        w.start()
        sid = w.register_schema("b", "jsonschema", b"{}")
        cid = w.register_channel(BELT, "json", sid)
        start = time.perf_counter()
        for i, p in enumerate(payloads):
            w.add_message(cid, log_time=i, data=p, publish_time=i, sequence=i)
        w.finish()
        return time.perf_counter() - start

    def ours(sync) -> float:
        with tempfile.TemporaryFile() as f:
            w = SessionLogWriter(f, sync=sync)
            start = time.perf_counter()
            for i, p in enumerate(payloads):
                w.write(BELT, i, i, i, p)
                if i % 20 == 19:
                    w.flush()
            w.finish()
            return time.perf_counter() - start

    base, buffered, durable_s = bare(), ours(lambda f: f.flush()), ours(durable)
    flushes = n // 20
    print(f"writer: bare mcap Writer    {n / base:9.0f} msg/s (baseline)")
    print(
        f"writer: SessionLogWriter    {n / buffered:9.0f} msg/s  takes {buffered / base:.2f}x the"
        " baseline's time, flushing every 20 messages (1 s of belt), no fsync"
    )
    per_sync_ms = (durable_s - buffered) / flushes * 1e3
    print(
        f"writer: with fsync          {n / durable_s:9.0f} msg/s  takes {durable_s / base:.2f}x;"
        f" fsync costs {per_sync_ms:.3f} ms a flush: {per_sync_ms / 10:.4f}% of a"
        " session's second"
    )


def record_session(speed: str, folder: str) -> tuple[float, Path]:
    """One 90 s breathing-lap session from the command line: (wall seconds, its log)."""
    start = time.perf_counter()
    subprocess.run(
        [
            *(sys.executable, "-m", "ommdb_collect", "run", "--rig", "fake", "--speed", speed),
            *("--yes", "--condition", "breathing-lap", "--cadence", "4444"),
            *("--participant", "101", "--data", folder),
        ],
        check=True,
        capture_output=True,
    )
    return time.perf_counter() - start, Path(folder) / "raw" / "101" / "101_breathing-lap_4444.mcap"


def messages(path: Path) -> list[tuple]:
    """Every message as the mcap package reads it: topic, sequence, times, payload."""
    from mcap.reader import make_reader

    with path.open("rb") as f:
        return [
            (c.topic, m.sequence, m.log_time, m.publish_time, m.data)
            for _s, c, m in make_reader(f).iter_messages(log_time_order=False)
        ]


@contextlib.contextmanager
def cpu_hog(processes: int):
    """A busy loop on each core, as a loaded CI machine or a second job would be."""
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(processes)]
    try:
        yield
    finally:
        for h in hogs:
            h.kill()
            h.wait()


def bench_session(hogs: int) -> None:
    """A 90 s session (95 s recorded) at 10x, the baseline, against simulated time, idle and
    under `hogs` busy loops; simulated time must give the same messages both times."""
    with tempfile.TemporaryDirectory() as tmp:
        scaled_s, scaled = record_session("10", f"{tmp}/10x")
        sim_s, sim = record_session("sim", f"{tmp}/sim")
        if hogs:
            with cpu_hog(hogs):
                loaded_s, loaded = record_session("sim", f"{tmp}/loaded")
            same = messages(sim) == messages(loaded)
        from ommdb_collect.log.reader import SessionLog
        from ommdb_collect.log.records import CueRecord

        with SessionLog(scaled) as log:
            cues = [CueRecord.from_payload(m.data) for m in log.messages(["/protocol/cue"])]
        late = [(c.actual_start_ns - c.planned_start_ns) / 10 / 1e6 for c in cues]
    print(f"session: 95 s at 10x           wall {scaled_s:5.2f} s (baseline, ideal 9.5 s)")
    print(f"session: 95 s simulated        wall {sim_s:5.2f} s  ratio {scaled_s / sim_s:5.2f}x")
    if hogs:
        print(
            f"session: 95 s simulated, hogged wall {loaded_s:5.2f} s  ratio "
            f"{scaled_s / loaded_s:5.2f}x; same messages as idle: {same} ({hogs} busy loops)"
        )
    median, worst = np.median(late), np.max(late)
    print(f"session: 10x cue lateness in host ms: median {median:.2f}, max {worst:.2f}")


def bench_hand_over(n: int = 20_000) -> None:
    """What simulated time costs: two actors taking turns on a SimulatedClock, against two
    plain threads taking turns through a pair of Events (the baseline), and how many turns a
    90 s session takes."""
    from devices.simulated_time import SimulatedClock

    ping, pong = threading.Event(), threading.Event()

    def other() -> None:
        for _ in range(n):
            ping.wait()
            ping.clear()
            pong.set()

    helper = threading.Thread(target=other)
    start = time.perf_counter()
    helper.start()
    for _ in range(n):
        ping.set()
        pong.wait()
        pong.clear()
    helper.join()
    events_us = (time.perf_counter() - start) / (2 * n) * 1e6

    clock = SimulatedClock()

    def turns() -> None:
        for _ in range(n):
            clock.sleep_until(clock.monotonic_ns() + 1000)

    start = time.perf_counter()
    actor = clock.spawn(turns, "other")
    turns()
    clock.join(actor)
    clock_us = (time.perf_counter() - start) / clock.handovers * 1e6
    print(f"simulated time: a thread switch through two Events {events_us:5.1f} us (baseline)")
    ratio = clock_us / events_us
    print(f"simulated time: a hand-over of the turn  {clock_us:5.1f} us  ratio {ratio:.2f}x")
    print(f"simulated time: a 95 s session takes {session_hand_overs()} hand-overs")


def session_hand_overs() -> int:
    """The turns of one simulated breathing-lap 4444 session, recorded in this process."""
    from devices.simulated_time import SimulatedClock
    from ommdb_collect.fake_rig import fake_rig
    from ommdb_collect.rig_choice import session_seed
    from ommdb_collect.run import SessionInputs, run_session
    from protocols.cadence import parse_cadence
    from protocols.conditions import parse_condition
    from protocols.runner import ProtocolSettings

    seed = session_seed("101_breathing-lap_4444")
    clock, stop, condition = (
        SimulatedClock(seed),
        threading.Event(),
        parse_condition("breathing-lap"),
    )
    rig = fake_rig(clock, condition, "101", seed, stop)
    settings = ProtocolSettings(condition, parse_cadence("4444"), 90.0)
    with tempfile.TemporaryDirectory() as tmp:
        inputs = SessionInputs(clock, rig, Path(tmp), stop, lambda: "stopped", True, "sim")
        run_session(inputs, settings, "101")
    return clock.handovers


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument(
        "--hogs", type=int, default=os.cpu_count() or 2,
        help="busy loops beside the hogged session (one a core); 0: no hogged session",
    )  # fmt: skip
    args = parser.parse_args()
    bench_scene()
    bench_writer()
    bench_hand_over()
    bench_session(args.hogs)
