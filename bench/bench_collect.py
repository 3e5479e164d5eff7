"""Benchmarks of the recording path; prints figures and ratios against baselines run here.

.venv/bin/python bench/bench_collect.py
"""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from mcap.writer import CompressionType, Writer

from devices.simulation.egomotion import LapMotion
from devices.simulation.scene import SyntheticScene
from ommdb_collect.log.records import encode_json
from ommdb_collect.log.topics import BELT
from ommdb_collect.log.writer import SessionLogWriter, durable


def lap_offsets(n: int) -> list[tuple[float, float, float]]:
    lap = LapMotion(seed=1)
    out = []
    for i in range(n):
        t = i / 30
        tilt = lap.tilt(t)
        out.append((-7 * (0.5 + 0.5 * np.sin(2 * np.pi * t / 16)), 530 * tilt[1], 530 * tilt[0]))
    return out


def bench_scene(n: int = 900) -> None:
    offsets = lap_offsets(n)
    scene = SyntheticScene(seed=2, max_shake_px=3)
    start = time.perf_counter()
    for o in offsets:
        scene._encode(*scene._key(*o))  # baseline: encode every frame
    encode_fps = n / (time.perf_counter() - start)
    warm = time.perf_counter()
    scene.prewarm()
    prewarm_s = time.perf_counter() - warm
    start = time.perf_counter()
    for o in offsets:
        scene.render(*o)
    cached_fps = n / (time.perf_counter() - start)
    print(f"scene: encode every frame {encode_fps:8.0f} fps (baseline)")
    print(f"scene: memoised render    {cached_fps:8.0f} fps  ratio {cached_fps / encode_fps:6.0f}x")
    print(f"scene: prewarm of {scene.distinct_frames} pictures {prewarm_s:.2f} s")
    print(f"scene: 50x speed needs    {30 * 50:8.0f} fps")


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


def bench_session() -> None:
    """A 90 s session (95 s recorded) at 10x, the baseline, against simulated time, idle and
    under a CPU hog on both cores; simulated time must give the same messages both times."""
    with tempfile.TemporaryDirectory() as tmp:
        scaled_s, scaled = record_session("10", f"{tmp}/10x")
        sim_s, sim = record_session("sim", f"{tmp}/sim")
        with cpu_hog(os.cpu_count() or 2):
            loaded_s, loaded = record_session("sim", f"{tmp}/loaded")
        same = messages(sim) == messages(loaded)
        from ommdb_collect.log.reader import SessionLog
        from ommdb_collect.log.records import CueRecord

        with SessionLog(scaled) as log:
            cues = [CueRecord.from_payload(m.data) for m in log.messages(["/protocol/cue"])]
        late = [(c.actual_start_ns - c.planned_start_ns) / 10 / 1e6 for c in cues]
    print(f"session: 95 s at 10x           wall {scaled_s:5.2f} s (baseline, ideal 9.5 s)")
    print(f"session: 95 s simulated        wall {sim_s:5.2f} s  ratio {scaled_s / sim_s:5.2f}x")
    print(
        f"session: 95 s simulated, hogged wall {loaded_s:5.2f} s  ratio "
        f"{scaled_s / loaded_s:5.2f}x; same messages as idle: {same}"
    )
    median, worst = np.median(late), np.max(late)
    print(f"session: 10x cue lateness in host ms: median {median:.2f}, max {worst:.2f}")


if __name__ == "__main__":
    bench_scene()
    bench_writer()
    bench_session()
