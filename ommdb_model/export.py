"""A trained fold as one ONNX file that a runtime without torch can run on the robot, frame by
frame as the paper evaluates (4.4): each call takes one frame's inputs and the LSTM's state,
and gives the frame's class scores and the next state. The file carries what a live
estimator needs to compute the same inputs: the scaling fitted on the fold's training
sessions, the flow settings and the order of the classes, as metadata."""

from __future__ import annotations

import json
import logging
import os
import warnings
from pathlib import Path

import onnx
import torch
from torch import nn

from ommdb_estimate import features
from ommdb_estimate.step import METADATA_PREFIX
from ommdb_model.errors import ModelInputError
from ommdb_model.model_file import SavedModel
from ommdb_model.network import CLASS_NAMES, HIDDEN, MOTOR_INPUTS, BreathingPhaseNet

INPUTS = ("flow", "imu", "motor", "h", "c")
OUTPUTS = ("logits", "h_next", "c_next")


class FrameStep(nn.Module):
    """The network on one frame, its LSTM state passed in and out as two plain tensors."""

    def __init__(self, net: BreathingPhaseNet) -> None:
        super().__init__()
        self.net = net

    def forward(
        self,
        flow: torch.Tensor,
        imu: torch.Tensor,
        motor: torch.Tensor,
        h: torch.Tensor,
        c: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        logits, (h_next, c_next) = self.net(flow, imu, motor, (h, c))
        return logits, h_next, c_next


def first_frame(net: BreathingPhaseNet) -> tuple[torch.Tensor, ...]:
    """Inputs of one frame from a zero state, shaped as the exported model takes them."""
    height, width = net.flow_shape
    return (
        torch.zeros(1, 1, 2, height, width),
        torch.zeros(1, 1, 6),
        torch.zeros(1, 1, MOTOR_INPUTS),
        torch.zeros(1, 1, HIDDEN),
        torch.zeros(1, 1, HIDDEN),
    )


def metadata(model: SavedModel) -> dict[str, str]:
    return {
        "classes": json.dumps(list(CLASS_NAMES)),
        "scaling": json.dumps(model.scaling.to_dict()),
        "flow_shape": json.dumps(list(model.net.flow_shape)),
        "flow_block": str(features.BLOCK),
        "flow_decode": features.DECODE_NAME,
        "flow_farneback": json.dumps(features.FARNEBACK),
        "flow_settings_tag": features.SETTINGS_TAG,
        "motor_inputs": features.MOTOR_COLUMNS,
        "release": model.release,
        "fold": model.fold,
    }


def _taken(out: Path) -> ModelInputError:
    return ModelInputError(f"--out {out}: exists; give a new file (an export never overwrites)")


def export_onnx(model: SavedModel, out: Path) -> None:
    if out.exists():
        raise _taken(out)
    if not out.parent.is_dir():
        raise ModelInputError(f"--out {out}: {out.parent} is not a folder; make it first")
    step = FrameStep(model.net.eval())
    # the exporter's own notices (deprecations; "torchvision is not installed") are not ours
    logging.getLogger("torch.onnx").setLevel(logging.ERROR)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        program = torch.onnx.export(
            step,
            first_frame(model.net),
            dynamo=True,
            input_names=list(INPUTS),
            output_names=list(OUTPUTS),
            verbose=False,
        )
    proto = program.model_proto
    for key, value in metadata(model).items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = METADATA_PREFIX + key, value
    partial = out.with_name(f".{out.name}.{os.getpid()}.partial")
    try:
        onnx.save(proto, partial)
        os.link(partial, out)  # fails if `out` appeared meanwhile: nothing is overwritten
    except FileExistsError:
        raise _taken(out) from None
    except OSError as e:
        raise ModelInputError(
            f"--out {out}: cannot write ({e.strerror}); give a writable folder"
        ) from None
    finally:
        partial.unlink(missing_ok=True)
