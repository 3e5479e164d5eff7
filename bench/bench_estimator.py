"""The live phase estimate's cost per frame on one core: JPEG decode, optical flow and the
exported network (`ommdb_estimate.step.PhaseEstimator`), on the fake rig's synthetic camera
scene (a lap session's motion) at the model's 10 Hz, with a network of random weights
exported as `python -m ommdb_model export` does. The baseline, from the same run, is the
network call alone. Not yet measured beside the recorder (issue 24).

.venv/bin/python bench/bench_estimator.py [--seconds 90]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import torch
from bench_collect import lap_offsets  # beside this script

from devices.simulation.scene import SyntheticScene
from ommdb_estimate import features
from ommdb_estimate.features import Scaling
from ommdb_estimate.step import PhaseEstimator
from ommdb_model.export import export_onnx
from ommdb_model.model_file import SavedModel
from ommdb_model.network import BreathingPhaseNet

GOAL_MS = 15.0  # issue 24: per frame, on one core of this machine
FRAME_PERIOD_MS = 100.0  # the model's 10 Hz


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


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seconds", type=float, default=90.0)
    args = parser.parse_args()
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # one core
    cv2.setNumThreads(1)
    torch.set_num_threads(1)
    n = round(args.seconds * 10)
    scene = SyntheticScene(seed=2, max_shake_px=3)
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
        scaled = estimator.scaling.scale(flow, imu, np.asarray(motor))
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
