"""How much of the chest's move the model's flow still carries when the lap shakes the view:
the baseline is the view held still (a robot at rest on the table), the variant the lap's shake
below a pixel (devices/simulation/world.py). A linear reader of the 16 x 9 cells' flow
(ridge least squares, of the model's own `session_flow`) is fitted to the chest's move per frame on
some scenes and tested on others, each scene its own room, person and lap; its output,
split into inhale, hold and exhale by a threshold fitted with it, is scored against the
breath's true phases. The breath is a 4444 cycle followed exactly (inhale, hold, exhale,
hold, 4 s each, eased), so what is lost is the camera's alone.

It says what the shake costs a plain reader of this flow, before any network: the network
of ommdb_model reads the same cells, with the IMU and motor beside them
(docs/reference-model.md, "What the lap's shake costs the flow").

.venv/bin/python bench/bench_flow_readout.py [--frames 600] [--train 3] [--test 2]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from devices.simulation.egomotion import LapMotion
from devices.simulation.scene import SyntheticScene
from devices.simulation.world import SimulatedWorld
from ommdb_estimate.features import FRAME_HZ, session_flow
from ommdb_label.baselines import macro_f1
from ommdb_model.features import CUE_TO_THREE

PHASE_S = 4.0  # 4444: inhale, top hold, exhale, bottom hold
THRESHOLDS_PX = np.linspace(0.005, 0.15, 30)  # the reader's hold band, a move per frame


def _eased(u: float) -> float:
    return 0.5 - 0.5 * math.cos(math.pi * min(max(u, 0.0), 1.0))


def chest(t: float) -> float:
    """0 empty to 1 full."""
    u = (t % (4 * PHASE_S)) / PHASE_S
    if u < 1:
        return _eased(u)
    if u < 2:
        return 1.0
    return 1.0 - _eased(u - 2) if u < 3 else 0.0


def phases(t: np.ndarray) -> np.ndarray:
    """0 inhale, 1 hold, 2 exhale: the model's classes."""
    return CUE_TO_THREE[((t % (4 * PHASE_S)) // PHASE_S).astype(int)]


class ScriptedBreath:
    """The participant the world asks for the chest: the 4444 breath, followed exactly."""

    def chest(self, realtime_ns: int) -> float:
        return chest(realtime_ns / 1e9)


def scene_flow(seed: int, frames: int, shaken: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(flow cells per frame, the chest's move per frame in px, true phase) of one scene; the
    world maps the breath and the lap's tilt to the picture, as in a recorded session."""
    world = SimulatedWorld(ScriptedBreath(), LapMotion(seed=seed) if shaken else None)
    scene = SyntheticScene(seed=seed, max_view_px=world.most_shake_px())
    t = np.arange(frames) / FRAME_HZ + 1.3 * seed  # each scene starts at its own point
    poses = [world.camera_offsets_px(round(ti * 1e9)) for ti in t]
    flow = session_flow([scene.render(*p) for p in poses]).reshape(frames, -1)
    person = np.array([p[0] for p in poses])
    return flow[1:], np.diff(person), phases(t[1:])


def fit(cells: np.ndarray, move: np.ndarray) -> np.ndarray:
    x = np.hstack([cells, np.ones((len(cells), 1))])
    return np.linalg.solve(x.T @ x + 1e-2 * np.eye(x.shape[1]), x.T @ move)


def read(weights: np.ndarray, cells: np.ndarray) -> np.ndarray:
    return np.hstack([cells, np.ones((len(cells), 1))]) @ weights


def classes(move: np.ndarray, band: float) -> np.ndarray:
    return np.where(move < -band, 0, np.where(move > band, 2, 1))  # up the picture: inhale


def readout(train: list, test: list) -> tuple[float, float]:
    """(R^2 of the chest's move, macro F1 of the phases) on the test scenes."""
    weights = fit(np.vstack([s[0] for s in train]), np.concatenate([s[1] for s in train]))
    fitted = read(weights, np.vstack([s[0] for s in train]))
    truth_train = np.concatenate([s[2] for s in train])
    band = max(THRESHOLDS_PX, key=lambda b: macro_f1(truth_train, classes(fitted, b)))
    guess = read(weights, np.vstack([s[0] for s in test]))
    move, truth = np.concatenate([s[1] for s in test]), np.concatenate([s[2] for s in test])
    r2 = 1 - np.sum((move - guess) ** 2) / np.sum((move - move.mean()) ** 2)
    return float(r2), macro_f1(truth, classes(guess, band))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=600, help="frames a scene (10 Hz)")
    parser.add_argument("--train", type=int, default=3, help="scenes the reader is fitted on")
    parser.add_argument("--test", type=int, default=2, help="scenes it is scored on")
    args = parser.parse_args()
    seeds = range(1, args.train + args.test + 1)
    start = time.perf_counter()
    figures = {}
    for shaken in (False, True):
        scenes = [scene_flow(s, args.frames, shaken) for s in seeds]
        figures[shaken] = readout(scenes[: args.train], scenes[args.train :])
    (r2_still, f1_still), (r2_lap, f1_lap) = figures[False], figures[True]
    sizes = f"{args.train} scenes fitted, {args.test} tested, {args.frames} frames each"
    print(f"flow readout: {sizes}")
    print(f"flow readout: view still (baseline)  R^2 {r2_still:.3f}  macro F1 {f1_still:.3f}")
    print(f"flow readout: lap's shake            R^2 {r2_lap:.3f}  macro F1 {f1_lap:.3f}")
    print(f"flow readout: ratio of F1 {f1_lap / f1_still:.3f}; {time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()
