"""The model's inputs from the robot's streams (paper 4.2): dense Farneback optical flow
between consecutive 10 Hz frames, decoded at a quarter size (160 x 90) and averaged over
10 x 10 blocks (16 x 9 cells); the motor's position and, beyond the paper, its velocity since
the frame before; and the scaling fitted on a fold's training sessions (flow and IMU
z-scored, the motor min-max scaled). 5 x 5 blocks trained 4x slower per epoch, and the
velocity scored higher on validation sessions than the position alone
(docs/reference-model.md)."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import cv2
import numpy as np

FRAME_HZ = 10  # the model's frames a second: the release's rows, the live estimate's frames
BLOCK = 10  # pixels of the quarter-size frame per flow cell
FARNEBACK = dict(
    pyr_scale=0.5, levels=3, winsize=9, iterations=3, poly_n=5, poly_sigma=1.1, flags=0
)
DECODE_NAME = "IMREAD_REDUCED_GRAYSCALE_4"  # OpenCV's imread flag, by its name
DECODE = getattr(cv2, DECODE_NAME)
# flow is comparable (cached, or fed to a model) only with the same settings and OpenCV
SETTINGS_TAG = hashlib.sha256(
    repr((BLOCK, DECODE, sorted(FARNEBACK.items()), cv2.__version__)).encode()
).hexdigest()[:8]


class FrameError(ValueError):
    """A camera frame that OpenCV cannot decode."""


def gray_quarter(jpeg: bytes) -> np.ndarray:
    image = cv2.imdecode(np.frombuffer(jpeg, np.uint8), DECODE)
    if image is None:
        raise FrameError("a frame is not a JPEG OpenCV can decode")
    return image


def pooled(flow: np.ndarray) -> np.ndarray:
    """(h, w, 2) -> (2, h // BLOCK, w // BLOCK), the mean of each block."""
    h, w = (flow.shape[0] // BLOCK) * BLOCK, (flow.shape[1] // BLOCK) * BLOCK
    blocks = flow[:h, :w].reshape(h // BLOCK, BLOCK, w // BLOCK, BLOCK, 2)
    return blocks.mean(axis=(1, 3)).transpose(2, 0, 1)


class FlowStream:
    """Flow one frame at a time, as the robot gets them: each frame's motion since the one
    before; the first frame's is still (zeros)."""

    def __init__(self) -> None:
        self._previous: np.ndarray | None = None

    def next(self, jpeg: bytes) -> np.ndarray:
        gray = gray_quarter(jpeg)
        if self._previous is None:
            flow = np.zeros((*gray.shape, 2), np.float32)
        else:
            flow = cv2.calcOpticalFlowFarneback(self._previous, gray, None, **FARNEBACK)
        self._previous = gray
        return pooled(flow).astype(np.float32)


def session_flow(frames: list[bytes]) -> np.ndarray:
    """(n, 2, H, W) float32: row i is the motion from frame i-1 to frame i; row 0 is still."""
    stream = FlowStream()
    return np.stack([stream.next(f) for f in frames])


MOTOR_COLUMNS = "position,velocity"  # the motor's inputs, as exported models declare them


class MotorStream:
    """The motor's position (mm) and its velocity since the frame before (mm/s), one frame at
    a time; the first frame's velocity is zero, as its flow is still."""

    def __init__(self) -> None:
        self._previous: float | None = None

    def next(self, position_mm: float) -> np.ndarray:
        position = float(position_mm)
        previous = position if self._previous is None else self._previous
        self._previous = position
        return np.array([position, (position - previous) * FRAME_HZ], np.float32)


def session_motor(position_mm: np.ndarray) -> np.ndarray:
    """(n, 2) float32: each row's position and velocity, as `MotorStream` gives them live."""
    stream = MotorStream()
    return np.array([stream.next(float(p)) for p in position_mm], np.float32).reshape(-1, 2)


@dataclass(frozen=True)
class Scaling:
    flow_mean: float
    flow_std: float
    imu_mean: np.ndarray
    imu_std: np.ndarray
    motor_min: float
    motor_max: float

    @classmethod
    def fit(
        cls, flows: list[np.ndarray], imus: list[np.ndarray], motors: list[np.ndarray]
    ) -> Scaling:
        """`motors` as `session_motor` gives them; the span is the position's."""
        flow = np.concatenate([f.ravel() for f in flows])
        imu, motor = np.concatenate(imus), np.concatenate([m[:, 0] for m in motors])
        return cls(
            flow_mean=float(flow.mean()),
            flow_std=float(flow.std()) or 1.0,
            imu_mean=imu.mean(axis=0),
            imu_std=np.where(imu.std(axis=0) > 0, imu.std(axis=0), 1.0),
            motor_min=float(motor.min()),
            motor_max=float(motor.max()),
        )

    def scale(
        self, flow: np.ndarray, imu: np.ndarray, motor: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Any number of frames: flow (..., 2, H, W), imu (..., 6), motor (..., 2): the
        position min-max scaled, and the velocity in spans a second."""
        if np.shape(motor)[-1:] != (2,):
            raise ValueError(
                f"motor of shape {np.shape(motor)}: give (..., 2), as MotorStream does"
            )
        span = self.motor_max - self.motor_min or 1.0
        return (
            ((flow - self.flow_mean) / self.flow_std).astype(np.float32),
            ((imu - self.imu_mean) / self.imu_std).astype(np.float32),
            ((motor - [self.motor_min, 0.0]) / span).astype(np.float32),
        )

    def to_dict(self) -> dict:
        return {k: np.asarray(v).tolist() for k, v in self.__dict__.items()}

    @classmethod
    def from_dict(cls, d: dict) -> Scaling:
        return cls(
            float(d["flow_mean"]),
            float(d["flow_std"]),
            np.asarray(d["imu_mean"], np.float32),
            np.asarray(d["imu_std"], np.float32),
            float(d["motor_min"]),
            float(d["motor_max"]),
        )
