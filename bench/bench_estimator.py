"""The live phase estimate's cost, measured two ways.

Alone, on one core: JPEG decode, optical flow and the exported network
(`ommdb_estimate.step.PhaseEstimator`) per frame, on the fake rig's synthetic camera scene (a
lap session's motion) at the model's 10 Hz, with a network of random weights exported as
`python -m ommdb_model export` does. The baseline, from the same run, is the network alone.

Beside the recorder: the same session recorded twice at real speed on the fake rig with
real-weight frames (rigs/fake-real-weight.toml), without and then with `--estimator`. The
recorder's figures without it are the baseline: each stream's drops, and its stamp delay
p99 (a sample's log time less its publish time: how long the reader took to stamp it,
which a starved reader shows first). With it, the estimates' own figures from the log:
compute per frame, latency from the frame's stamp, and the estimator's queue drops.

.venv/bin/python bench/bench_estimator.py [--seconds 90] [--beside 90] [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import torch
from bench_collect import lap_offsets  # beside this script
from mcap.reader import make_reader

from devices.simulation.scene import SyntheticScene
from ommdb_estimate import features
from ommdb_estimate.features import Scaling
from ommdb_estimate.step import PhaseEstimator
from ommdb_model.export import export_onnx
from ommdb_model.model_file import SavedModel
from ommdb_model.network import BreathingPhaseNet

GOAL_MS = 15.0  # issue 24: per frame, on one core of this machine
FRAME_PERIOD_MS = 100.0  # the model's 10 Hz
RIG = Path(__file__).resolve().parents[1] / "rigs" / "fake-real-weight.toml"
STREAMS = {"/camera/image": "camera", "/imu": "imu", "/motor/body": "motor", "/belt/force": "belt"}


def exported_model(folder: Path, flow_shape: tuple[int, int]) -> Path:
    torch.manual_seed(0)
    scaling = Scaling(0.0, 1.0, np.zeros(6), np.ones(6), 0.0, 10.0)
    saved = SavedModel(BreathingPhaseNet(flow_shape).eval(), scaling, "bench", "random", [])
    export_onnx(saved, folder / "model.onnx")
    return folder / "model.onnx"


def percentiles(seconds: list[float]) -> str:
    ms = np.array(seconds) * 1e3
    return (
        f"p50 {np.median(ms):5.2f} ms  p99 {np.percentile(ms, 99):5.2f} ms  max {ms.max():5.2f} ms"
    )


def record(folder: Path, seconds: float, model: Path | None) -> tuple[dict, dict]:
    """One session at real speed: ({topic: [(log ns, publish ns, payload)]}, its metadata)."""
    estimator = ("--estimator", str(model)) if model else ()
    subprocess.run(
        [
            *(sys.executable, "-m", "ommdb_collect", "run", "--rig", str(RIG), "--yes"),
            *("--condition", "breathing-lap", "--cadence", "4444", "--participant", "101"),
            *("--duration", str(seconds), "--data", str(folder), *estimator),
        ],
        check=True,
        capture_output=True,
    )
    topics: dict[str, list] = {}
    with (folder / "raw" / "101" / "101_breathing-lap_4444.mcap").open("rb") as f:
        reader = make_reader(f)
        for _schema, channel, m in reader.iter_messages(log_time_order=False):
            topics.setdefault(channel.topic, []).append((m.log_time, m.publish_time, m.data))
        metadata = [dict(r.metadata) for r in reader.iter_metadata() if r.name == "session"][-1]
    return topics, metadata


def stamp_delays_p99(topics: dict) -> dict[str, float]:
    return {
        name: float(np.percentile([(t - pub) / 1e6 for t, pub, _ in topics[topic]], 99))
        for topic, name in STREAMS.items()
    }


def beside_recorder(seconds: float, model: Path, folder: Path, repeat: int) -> None:
    """Off and on in turn, `repeat` times, so that the machine's drift between runs falls on
    both; each stream's figure is the median over the runs of its stamp delay p99."""
    delays: dict[bool, list[dict[str, float]]] = {False: [], True: []}
    drops: dict[bool, list[dict[str, int]]] = {False: [], True: []}
    estimates, metas = [], []
    for k in range(repeat):
        for on in (False, True):
            topics, meta = record(folder / f"{k}-{on}", seconds, model if on else None)
            delays[on].append(stamp_delays_p99(topics))
            drops[on].append(json.loads(meta["drops"]))
            if on:
                estimates += [json.loads(d) for _, _, d in topics["/estimate/phase"]]
                metas.append(json.loads(meta["estimator"]))
    print(
        f"beside the recorder: a {seconds:g} s breathing-lap session at real speed, without "
        f"and with the estimator in turn, {repeat} times each"
    )
    for name in STREAMS.values():
        off = np.median([d[name] for d in delays[False]])
        on = np.median([d[name] for d in delays[True]])
        runs = ", ".join(
            f"{a[name]:.2f}/{b[name]:.2f}" for a, b in zip(delays[False], delays[True], strict=True)
        )
        lost = [sum(d[name] for d in drops[x]) for x in (False, True)]
        print(
            f"  {name:6s} stamp delay p99 {off:6.2f} ms without (baseline), {on:6.2f} ms with, "
            f"ratio {on / off:4.2f}x (runs {runs}); drops {lost[0]} / {lost[1]}"
        )
    compute = np.array([e["compute_ms"] for e in estimates])
    latency = np.array([e["latency_ms"] for e in estimates])
    print(
        f"  estimator: {len(estimates)} estimates; compute p50 {np.median(compute):.2f} ms "
        f"p99 {np.percentile(compute, 99):.2f} ms; from the frame's stamp p50 "
        f"{np.median(latency):.1f} ms p99 {np.percentile(latency, 99):.1f} ms"
    )
    print(
        f"  estimator: queue drops {sum(m['dropped'] for m in metas)} of "
        f"{sum(m['offered'] for m in metas)} offered; outages "
        f"{[m['outage'] for m in metas if m['outage']] or 'none'}"
    )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seconds", type=float, default=90.0)
    parser.add_argument("--beside", type=float, default=90.0, help="session seconds; 0: skip")
    parser.add_argument("--repeat", type=int, default=3, help="sessions without and with")
    args = parser.parse_args()
    if args.beside:
        with tempfile.TemporaryDirectory() as tmp:
            model = exported_model(Path(tmp), (9, 16))  # the fake rig's 640 x 360 frames
            beside_recorder(args.beside, model, Path(tmp), args.repeat)
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # one core
    cv2.setNumThreads(1)
    torch.set_num_threads(1)
    n = round(args.seconds * 10)
    scene = SyntheticScene(seed=2, max_view_px=3)
    frames = [scene.render(*o) for o in lap_offsets(3 * n)[::3]]  # 30 fps motion, every third
    flow_shape = features.session_flow(frames[:1]).shape[2:]
    with tempfile.TemporaryDirectory() as tmp:
        estimator = PhaseEstimator(exported_model(Path(tmp), flow_shape), threads=1)
        imu, motor = np.zeros(6), 5.0
        decode, whole = [], []
        for jpeg in frames:
            start = time.perf_counter()
            features.gray_quarter(jpeg)
            decode.append(time.perf_counter() - start)
            start = time.perf_counter()
            estimator.estimate(jpeg, imu, motor)
            whole.append(time.perf_counter() - start)
        flow = features.session_flow(frames[:2])[1]
        scaled = estimator.scaling.scale(flow, imu, features.MotorStream().next(motor))
        network = []
        for _ in frames:
            start = time.perf_counter()
            estimator.step(*scaled)
            network.append(time.perf_counter() - start)
    print(f"estimator: {n} frames of the synthetic lap scene at 10 Hz, one core, flow {flow_shape}")
    print(f"estimator: network alone          {percentiles(network)} (baseline)")
    print(f"estimator: JPEG decode alone       {percentiles(decode)}")
    print(
        f"estimator: decode + flow + network {percentiles(whole)}  "
        f"ratio {np.median(whole) / np.median(network):.0f}x the network"
    )
    p99 = np.percentile(whole, 99) * 1e3
    print(
        f"estimator: p99 {p99:.2f} ms is {p99 / FRAME_PERIOD_MS:.0%} of a frame's 100 ms; "
        f"goal {GOAL_MS:g} ms: {'met' if p99 < GOAL_MS else 'NOT met'}"
    )


if __name__ == "__main__":
    main()
