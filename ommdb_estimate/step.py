"""The exported model (`python -m ommdb_model export`) run one frame at a time with
onnxruntime, its LSTM state carried from frame to frame: what the robot runs live, and what
replays a recorded session to check the live estimate against the offline evaluation."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ommdb_estimate.features import MOTOR_COLUMNS, SETTINGS_TAG, FlowStream, MotorStream, Scaling

METADATA_PREFIX = "ommdb."


class ModelFileError(ValueError):
    """A file that is not an exported model, or one made with other flow settings."""


@dataclass(frozen=True)
class Estimate:
    phase: str
    probabilities: tuple[float, ...]  # in the order of `classes`
    classes: tuple[str, ...]


def softmax(logits: np.ndarray) -> np.ndarray:
    shifted = np.exp(logits - logits.max(axis=-1, keepdims=True))
    return shifted / shifted.sum(axis=-1, keepdims=True)


class PhaseEstimator:
    """Feed it each frame with the IMU and motor readings of that frame's instant."""

    def __init__(self, path: Path, threads: int = 1) -> None:
        import onnxruntime  # the `estimate` extra

        options = onnxruntime.SessionOptions()
        options.intra_op_num_threads = options.inter_op_num_threads = threads
        try:
            self._session = onnxruntime.InferenceSession(
                str(path), options, providers=["CPUExecutionProvider"]
            )
        except Exception as e:  # onnxruntime raises its own unexported error types
            raise ModelFileError(
                f"{path}: not an ONNX model ({str(e).splitlines()[0][:120]}); "
                "give the file `python -m ommdb_model export` wrote"
            ) from None
        meta = self._session.get_modelmeta().custom_metadata_map
        self.metadata = {
            k.removeprefix(METADATA_PREFIX): v
            for k, v in meta.items()
            if k.startswith(METADATA_PREFIX)
        }
        if "scaling" not in self.metadata:
            raise ModelFileError(
                f"{path}: has no scaling in its metadata; export it with `python -m ommdb_model "
                "export`"
            )
        if self.metadata.get("motor_inputs") != MOTOR_COLUMNS:
            raise ModelFileError(
                f"{path}: takes the motor as {self.metadata.get('motor_inputs', 'position')}, this "
                f"estimator gives {MOTOR_COLUMNS}; train it again with `python -m ommdb_model "
                "train`, then export it"
            )
        if self.metadata.get("flow_settings_tag") != SETTINGS_TAG:
            raise ModelFileError(
                f"{path}: trained on flow settings {self.metadata.get('flow_settings_tag')}, this "
                f"estimator computes {SETTINGS_TAG} (OpenCV or flow settings differ); install the "
                "OpenCV the model was trained with"
            )
        self.scaling = Scaling.from_dict(json.loads(self.metadata["scaling"]))
        self.classes = tuple(json.loads(self.metadata["classes"]))
        hidden = next(i for i in self._session.get_inputs() if i.name == "h").shape[-1]
        self._zero = np.zeros((1, 1, hidden), np.float32)
        self.reset()

    def reset(self) -> None:
        """A new session: still first frame, zero state."""
        self.restart_motion()
        self._h, self._c = self._zero, self._zero

    def restart_motion(self) -> None:
        """After a gap in the frames: the next frame's flow is still and its motor velocity
        zero, as a first frame's, and not motion over the gap; the state carries on."""
        self._flow, self._motor = FlowStream(), MotorStream()

    def logits(self, jpeg: bytes, imu: np.ndarray, motor_mm: float) -> np.ndarray:
        scaled = self.scaling.scale(
            self._flow.next(jpeg), np.asarray(imu), self._motor.next(motor_mm)
        )
        return self.step(*scaled)

    def step(self, flow: np.ndarray, imu: np.ndarray, motor: np.ndarray) -> np.ndarray:
        """The network alone on one frame's scaled inputs, the state carried on."""
        out, self._h, self._c = self._session.run(
            None,
            {
                "flow": flow[None, None],
                "imu": imu.reshape(1, 1, 6),
                "motor": motor.reshape(1, 1, 2),
                "h": self._h,
                "c": self._c,
            },
        )
        return out[0, 0]

    def estimate(self, jpeg: bytes, imu: np.ndarray, motor_mm: float) -> Estimate:
        p = softmax(self.logits(jpeg, imu, motor_mm))
        return Estimate(self.classes[int(p.argmax())], tuple(float(x) for x in p), self.classes)
