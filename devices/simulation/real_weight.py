"""The synthetic scene at a real camera's weight: sensor noise, a grain that moves, and light
that flickers and drifts, so no two frames are the same bytes and each JPEG is about the size
of the Pi camera's (docs/fake-rig.md: 30-60 KB at 640x360, q85, for a lit room).

The light scene memoises a few hundred pictures and zstd folds the repeats, so the writer,
the disk and the build's decoder see far less work on it than on a study day. This one encodes
every frame afresh. The noise comes from a bank drawn once and cropped at a new offset per
frame (drawing 700,000 normal values a frame would cost more than the encoding), and its
strength is set when the scene is made so the frames come out near `frame_bytes`.
"""

from __future__ import annotations

import math

import numpy as np

from devices.simulation.scene import Key, SyntheticScene

FRAME_BYTES = 40_000  # the default target: the middle of a real room's 30-60 KB
BANK_MARGIN = 64  # pixels of noise bank around the frame: 4,096 crops
FLICKER_FRAMES = 210  # the light's slow drift: 7 s at 30 fps
CALIBRATION_FRAMES = 4


class RealWeightScene(SyntheticScene):
    def __init__(self, *args, frame_bytes: int = FRAME_BYTES, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.frame_bytes = frame_bytes
        rng = np.random.default_rng(kwargs.get("seed", 0) + 101)
        shape = (self.height + BANK_MARGIN, self.width + BANK_MARGIN, 3)
        self._bank = rng.standard_normal(shape, dtype=np.float32)
        self._rng = np.random.default_rng(kwargs.get("seed", 0) + 102)
        self._frames = 0
        self.noise_sd = self._calibrate()

    def render(self, person_dy: float, shake_dx: float, shake_dy: float) -> bytes:
        """A new JPEG every call: the view with this frame's grain and light."""
        return self._encode_noisy(self._key(person_dy, shake_dx, shake_dy), self.noise_sd)

    def prewarm(self, stop=None) -> None:
        """Nothing to encode ahead: every frame is new."""

    @property
    def distinct_frames(self) -> int:
        return self._frames

    def _encode_noisy(self, key: Key, noise_sd: float) -> bytes:
        view = self._frame(key)
        dy, dx = self._rng.integers(0, BANK_MARGIN, 2)
        grain = self._bank[dy : dy + self.height, dx : dx + self.width]
        light = 1.0 + 0.04 * math.sin(2 * math.pi * self._frames / FLICKER_FRAMES)
        light += float(self._rng.normal(0, 0.004))
        frame = np.clip(view * np.float32(light) + grain * np.float32(noise_sd), 0, 255)
        self._frames += 1
        return self._encode(frame.astype(np.uint8))

    def _calibrate(self) -> float:
        """The noise strength whose frames come out nearest `frame_bytes`: a bisection on a
        few frames each, since JPEG size grows with the noise."""
        low, high = 0.0, 64.0
        for _ in range(12):
            sd = (low + high) / 2
            size = np.mean(
                [len(self._encode_noisy((0, 0, 0), sd)) for _ in range(CALIBRATION_FRAMES)]
            )
            if size < self.frame_bytes:
                low = sd
            else:
                high = sd
        self._frames = 0
        return (low + high) / 2


SCENES = ("light", "real-weight")  # `[fake] scene`: the memoised picture, or this one


def scene_named(name: str, frame_bytes: int = FRAME_BYTES, **kwargs) -> SyntheticScene:
    if name == "real-weight":
        return RealWeightScene(frame_bytes=frame_bytes, **kwargs)
    if name == "light":
        return SyntheticScene(**kwargs)
    raise ValueError(f"scene {name!r}: use one of {', '.join(SCENES)}")
