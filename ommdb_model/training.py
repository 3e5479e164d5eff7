"""Fitting one fold (paper 4.4): Adam with weight decay 0.1 on windows, and early stopping on
the validation sessions' loss, keeping the best epoch's weights.

Two measured departures from the paper, both settings (docs/reference-model.md): the weight
decay is decoupled (AdamW), since Adam's coupled decay of 0.1 held the loss at ln 3 for 12
epochs; and the learning rate is 1e-3, since at the paper's 1e-4 the loss was still 0.96
after 8 epochs, where 1e-3 reached 0.60."""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn

from ommdb_estimate.features import Scaling
from ommdb_model.errors import ModelInputError
from ommdb_model.features import IGNORED, Inputs, fit_scaling, scaled
from ommdb_model.network import BreathingPhaseNet
from ommdb_model.windows import TRAINING_WINDOW, Packed


@dataclass(frozen=True)
class TrainingSettings:
    learning_rate: float = 1e-3  # the paper: 1e-4
    weight_decay: float = 0.1
    # rows a step learns from, in whole windows (6 of 100 rows): the paper's 1 s windows 64
    # at a time; 10 s windows in batches of 64 took a tenth of the steps per epoch
    batch_rows: int = 640
    max_epochs: int = 60
    patience: int = 8  # epochs without a better validation loss before stopping
    seed: int = 0
    window: int = TRAINING_WINDOW  # rows a training window holds, a new one every half window


@dataclass
class Trained:
    net: BreathingPhaseNet
    scaling: Scaling
    best_epoch: int
    history: list[tuple[float, float]] = field(default_factory=list)  # train, validation loss
    seconds: float = 0.0


def _epoch_loss(net, data: Packed, order: np.ndarray, size: int, step) -> float:
    loss_fn = nn.CrossEntropyLoss(ignore_index=IGNORED, reduction="sum")
    total, counted = 0.0, 0
    for i in range(0, len(order), size):
        flow, imu, motor, labels = data.batch(order[i : i + size])
        logits, _ = net(flow, imu, motor)
        loss = loss_fn(logits.flatten(0, 1), labels.flatten())
        n = int((labels != IGNORED).sum())
        if step is not None and n:
            step(loss / n)
        total, counted = total + float(loss.detach()), counted + n
    return total / max(counted, 1)


def check_windows(train: list[Inputs], validation: list[Inputs], window: int) -> None:
    """A validation loss over no window would be 0 at every epoch, and the first one kept."""
    for name, sessions in (("training", train), ("validation", validation)):
        if all(len(s.labels) < window for s in sessions):
            raise ModelInputError(
                f"the {name} sessions hold no window of {window} rows: each is shorter; give "
                "--window fewer rows"
            )


def fit(
    train: list[Inputs],
    validation: list[Inputs],
    settings: TrainingSettings = TrainingSettings(),
) -> Trained:
    check_windows(train, validation, settings.window)
    torch.manual_seed(settings.seed)
    rng = np.random.default_rng(settings.seed)
    scaling = fit_scaling(train)
    stride = max(1, settings.window // 2)
    train_data = Packed.of([scaled(scaling, s) for s in train], settings.window, stride)
    validation_data = Packed.of([scaled(scaling, s) for s in validation], settings.window, stride)
    net = BreathingPhaseNet(tuple(train[0].flow.shape[2:]))
    optimiser = torch.optim.AdamW(
        net.parameters(), lr=settings.learning_rate, weight_decay=settings.weight_decay
    )

    def step(loss: torch.Tensor) -> None:
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()

    start = time.perf_counter()
    trained = Trained(net, scaling, best_epoch=0)
    best, best_weights, waited = float("inf"), copy.deepcopy(net.state_dict()), 0
    for epoch in range(1, settings.max_epochs + 1):
        net.train()
        order = rng.permutation(train_data.starts)
        batch = max(1, settings.batch_rows // settings.window)
        train_loss = _epoch_loss(net, train_data, order, batch, step)
        net.eval()
        with torch.no_grad():
            val_loss = _epoch_loss(net, validation_data, validation_data.starts, 256, None)
        trained.history.append((train_loss, val_loss))
        if val_loss < best:
            best, best_weights, waited = val_loss, copy.deepcopy(net.state_dict()), 0
            trained.best_epoch = epoch
        else:
            waited += 1
            if waited >= settings.patience:
                break
    net.load_state_dict(best_weights)
    net.eval()
    trained.seconds = time.perf_counter() - start
    return trained
