"""A trained fold on disk: the weights, the scaling fitted on its training sessions, and
what it was trained and tested on, in one file `torch.load(weights_only=True)` can read."""

from __future__ import annotations

import pickle
from dataclasses import dataclass
from pathlib import Path

import torch

from ommdb_estimate.features import MOTOR_COLUMNS, Scaling
from ommdb_model.errors import ModelInputError
from ommdb_model.network import BreathingPhaseNet


@dataclass(frozen=True)
class SavedModel:
    net: BreathingPhaseNet
    scaling: Scaling
    release: str
    fold: str
    test_sessions: list[str]
    without: str = ""  # an ablation's: the input it was trained without (ablation.PARTS)


def save(path: Path, model: SavedModel) -> None:
    torch.save(
        {
            "weights": model.net.state_dict(),
            "flow_shape": list(model.net.flow_shape),
            "scaling": model.scaling.to_dict(),
            "release": model.release,
            "fold": model.fold,
            "test_sessions": model.test_sessions,
            "without": model.without,
            "motor_inputs": MOTOR_COLUMNS,
        },
        path,
    )


def load(path: Path) -> SavedModel:
    try:
        saved = torch.load(path, weights_only=True)
        if not isinstance(saved, dict):
            raise TypeError(f"a {type(saved).__name__}, not a saved fold's dict")
        weights, flow_shape = saved["weights"], tuple(saved["flow_shape"])  # a model's keys
        motor = saved.get("motor_inputs", "position")  # saved before round 34: position alone
        if motor != MOTOR_COLUMNS:
            raise ModelInputError(
                f"{path}: takes the motor as {motor}, not {MOTOR_COLUMNS}; train it again "
                "with `python -m ommdb_model train`"
            )
        net = BreathingPhaseNet(flow_shape)
        net.load_state_dict(weights)
        model = SavedModel(
            net,
            Scaling.from_dict(saved["scaling"]),
            saved["release"],
            saved["fold"],
            list(saved["test_sessions"]),
            str(saved.get("without", "")),
        )
    except (OSError, EOFError, RuntimeError, KeyError, TypeError, pickle.UnpicklingError) as e:
        raise ModelInputError(
            f"{path}: not a model saved by `python -m ommdb_model train` ({e.__class__.__name__}); "
            "give a fold's model.pt"
        ) from None
    net.eval()
    return model
