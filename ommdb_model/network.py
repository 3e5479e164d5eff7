"""The network of paper 4.3, with departures (docs/reference-model.md, "What it is"): a CNN on
the flow (16 then 32 channels of 3 x 3, a pool after each, fully connected to 150 then 50
features), an IMU part whose first layer is shared by acceleration and angular velocity
(then one layer to 10 features), and the motor's position and, beyond the paper, its
velocity, into a one-layer LSTM with 50 hidden units that labels every frame."""

from __future__ import annotations

import torch
from torch import nn

from ommdb_estimate.features import MOTOR_COLUMNS

CLASS_NAMES = ("inhale", "hold", "exhale")  # the output's order
CLASSES = len(CLASS_NAMES)
FLOW_FEATURES = 50
IMU_EXPANSION = 10
IMU_FEATURES = 10
HIDDEN = 50
MOTOR_INPUTS = len(MOTOR_COLUMNS.split(","))  # position and velocity; the paper's: position

State = tuple[torch.Tensor, torch.Tensor]


class FlowCNN(nn.Module):
    def __init__(self, flow_shape: tuple[int, int]) -> None:
        super().__init__()
        h, w = flow_shape
        flat = 32 * ((h // 2) // 2) * ((w // 2) // 2)
        self.layers = nn.Sequential(
            nn.Conv2d(2, 16, 3, padding=1),
            nn.ReLU(),
            nn.MaxPool2d(2),
            nn.Conv2d(16, 32, 3, padding=1),
            nn.ReLU(),
            nn.MaxPool2d(2),
            nn.Flatten(),
            nn.Linear(flat, 3 * FLOW_FEATURES),
            nn.ReLU(),
            nn.Linear(3 * FLOW_FEATURES, FLOW_FEATURES),
            nn.ReLU(),
        )

    def forward(self, flow: torch.Tensor) -> torch.Tensor:
        return self.layers(flow)


class ImuNet(nn.Module):
    """One layer expands both acceleration and angular velocity; the paper has one each."""

    def __init__(self) -> None:
        super().__init__()
        self.expand = nn.Linear(3, IMU_EXPANSION)
        self.compress = nn.Linear(2 * IMU_EXPANSION, IMU_FEATURES)

    def forward(self, imu: torch.Tensor) -> torch.Tensor:
        acc, gyro = torch.relu(self.expand(imu[..., :3])), torch.relu(self.expand(imu[..., 3:]))
        return torch.relu(self.compress(torch.cat([acc, gyro], dim=-1)))


class BreathingPhaseNet(nn.Module):
    def __init__(self, flow_shape: tuple[int, int]) -> None:
        super().__init__()
        self.flow_shape = flow_shape
        self.cnn = FlowCNN(flow_shape)
        self.imu = ImuNet()
        self.lstm = nn.LSTM(FLOW_FEATURES + IMU_FEATURES + MOTOR_INPUTS, HIDDEN, batch_first=True)
        self.head = nn.Linear(HIDDEN, CLASSES)

    def forward(
        self,
        flow: torch.Tensor,  # (batch, time, 2, H, W)
        imu: torch.Tensor,  # (batch, time, 6)
        motor: torch.Tensor,  # (batch, time, 2)
        state: State | None = None,
    ) -> tuple[torch.Tensor, State]:
        batch, time = flow.shape[:2]
        seen = self.cnn(flow.flatten(0, 1)).view(batch, time, -1)
        joined = torch.cat([seen, self.imu(imu), motor], dim=-1)
        out, state = self.lstm(joined, state)
        return self.head(out), state
