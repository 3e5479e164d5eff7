"""Training windows, never across sessions, cut from the training sessions packed end to end:
the paper's are 1 s of 10 frames every 5 frames (4.4); the default trains on 10 s, which
scored better on the validation sessions (docs/reference-model.md, "Longer training
windows")."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ommdb_model.features import Inputs

WINDOW = 10  # the paper's: 1 s
STRIDE = 5
TRAINING_WINDOW = 100  # the default: 10 s, a new one every 5 s


@dataclass(frozen=True)
class Packed:
    flow: torch.Tensor
    imu: torch.Tensor
    motor: torch.Tensor
    labels: torch.Tensor
    starts: np.ndarray  # the first row of every window
    window: int = WINDOW

    @classmethod
    def of(cls, sessions: list[Inputs], window: int = WINDOW, stride: int = STRIDE) -> Packed:
        offsets = np.cumsum([0] + [len(s.labels) for s in sessions])
        starts = np.concatenate(
            [
                o + np.arange(0, len(s.labels) - window + 1, stride)
                for o, s in zip(offsets[:-1], sessions, strict=True)
            ]
        )
        return cls(
            torch.from_numpy(np.concatenate([s.flow for s in sessions])),
            torch.from_numpy(np.concatenate([s.imu for s in sessions])),
            torch.from_numpy(np.concatenate([s.motor for s in sessions])),
            torch.from_numpy(np.concatenate([s.labels for s in sessions])),
            starts.astype(np.int64),
            window,
        )

    def batch(self, starts: np.ndarray) -> tuple[torch.Tensor, ...]:
        rows = torch.from_numpy(starts[:, None] + np.arange(self.window)[None, :])
        return self.flow[rows], self.imu[rows], self.motor[rows], self.labels[rows]
