"""The exported model computes what the PyTorch one does: TorchScript on whole sequences, and
ONNX one frame a call with the state carried, run by onnxruntime (an independent runtime)
against the network run over the whole session at once."""

from __future__ import annotations

import json

import numpy as np
import onnx
import pytest

torch = pytest.importorskip("torch", reason="the model extra: pip install -e '.[model]'")

from ommdb_estimate import features  # noqa: E402
from ommdb_model.features import Scaling  # noqa: E402
from ommdb_model.model_file import SavedModel, save  # noqa: E402
from ommdb_model.network import HIDDEN, BreathingPhaseNet  # noqa: E402
from tests.ommdb_model.conftest import model  # noqa: E402

FLOW_SHAPE = (9, 16)  # 160 x 90 frames on 10 x 10 blocks
FRAMES = 60


def read_metadata(path) -> dict[str, str]:
    """The file's `ommdb.` metadata, read with onnx itself (the estimator reads it with
    onnxruntime)."""
    props = onnx.load(path).metadata_props
    return {p.key.removeprefix("ommdb."): p.value for p in props if p.key.startswith("ommdb.")}


def trained_looking_net(seed: int = 3) -> BreathingPhaseNet:
    """Random weights, made larger than at init so the LSTM's state matters from frame to
    frame (a net at init outputs nearly the same scores everywhere)."""
    torch.manual_seed(seed)
    net = BreathingPhaseNet(FLOW_SHAPE)
    with torch.no_grad():
        for p in net.parameters():
            p.mul_(3.0)
    return net.eval()


def session(seed: int = 4) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return (
        torch.randn(1, FRAMES, 2, *FLOW_SHAPE, generator=g),
        torch.randn(1, FRAMES, 6, generator=g),
        torch.rand(1, FRAMES, 2, generator=g),
    )


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    folder = tmp_path_factory.mktemp("export")
    scaling = Scaling(0.25, 1.5, np.arange(6, dtype=np.float32), np.ones(6, np.float32), 2.0, 9.0)
    saved = SavedModel(trained_looking_net(), scaling, "ommdb-0.1.0", "participant fold 0", [])
    save(folder / "model.pt", saved)
    done = model("export", str(folder / "model.pt"), "--out", str(folder / "model.onnx"))
    assert done.returncode == 0, done.stderr
    return saved, folder / "model.onnx", done


def test_onnx_one_frame_a_call_matches_the_network_over_the_session(exported):
    ort = pytest.importorskip(
        "onnxruntime", reason="the estimate extra: pip install -e '.[estimate]'"
    )
    saved, path, _ = exported
    flow, imu, motor = session()
    with torch.no_grad():
        expected, (h_end, c_end) = saved.net(flow, imu, motor)
    runtime = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    h = c = np.zeros((1, 1, HIDDEN), np.float32)
    got = []
    for i in range(FRAMES):
        frame = {"flow": flow[:, i : i + 1], "imu": imu[:, i : i + 1], "motor": motor[:, i : i + 1]}
        logits, h, c = runtime.run(
            None, {**{k: v.numpy() for k, v in frame.items()}, "h": h, "c": c}
        )
        got.append(logits[0, 0])
    expected = expected[0].numpy()
    assert np.abs(np.array(got) - expected).max() < 1e-5
    assert np.abs(h - h_end.numpy()).max() < 1e-5
    # the cell state is unbounded (tens here), so its float32 rounding is relative
    np.testing.assert_allclose(c, c_end.numpy(), rtol=1e-5, atol=1e-5)
    classes = expected.argmax(axis=1)
    assert len(set(classes)) > 1  # the check is of outputs that move, not one constant
    assert (np.array(got).argmax(axis=1) == classes).all()


def test_the_file_carries_the_scaling_the_flow_settings_and_the_class_order(exported):
    saved, path, done = exported
    meta = read_metadata(path)
    assert json.loads(meta["scaling"]) == saved.scaling.to_dict()
    assert json.loads(meta["classes"]) == ["inhale", "hold", "exhale"]
    assert json.loads(meta["flow_shape"]) == list(FLOW_SHAPE)
    assert json.loads(meta["flow_farneback"])["winsize"] == 9
    assert int(meta["flow_block"]) == 10 and meta["flow_decode"] == "IMREAD_REDUCED_GRAYSCALE_4"
    assert meta["flow_settings_tag"] == features.SETTINGS_TAG
    assert meta["motor_inputs"] == "position,velocity"
    assert (meta["release"], meta["fold"]) == ("ommdb-0.1.0", "participant fold 0")
    assert done.stdout.strip().startswith(f"{path}: participant fold 0 of ommdb-0.1.0")


def test_torchscript_compiles_and_gives_the_same_outputs_with_a_carried_state():
    net = trained_looking_net()
    scripted = torch.jit.script(net)
    flow, imu, motor = session()
    with torch.no_grad():
        first, state = net(flow[:, :30], imu[:, :30], motor[:, :30])
        second, _ = net(flow[:, 30:], imu[:, 30:], motor[:, 30:], state)
        s_first, s_state = scripted(flow[:, :30], imu[:, :30], motor[:, :30], None)
        s_second, _ = scripted(flow[:, 30:], imu[:, 30:], motor[:, 30:], s_state)
    assert torch.allclose(first, s_first, atol=1e-6) and torch.allclose(second, s_second, atol=1e-6)


def test_an_existing_out_is_never_overwritten_and_a_bad_model_is_named(exported, tmp_path):
    _, path, _ = exported
    target = tmp_path / "taken.onnx"
    target.write_bytes(b"keep")
    done = model("export", str(path.with_name("model.pt")), "--out", str(target))
    assert done.returncode == 2
    assert done.stderr.strip() == (
        f"error: --out {target}: exists; give a new file (an export never overwrites)"
    )
    assert target.read_bytes() == b"keep"
    done = model("export", str(path), "--out", str(tmp_path / "new.onnx"))
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1
    assert "not a model saved by `python -m ommdb_model train`" in done.stderr
    assert not (tmp_path / "new.onnx").exists()
    nowhere = tmp_path / "no" / "m.onnx"
    done = model("export", str(path.with_name("model.pt")), "--out", str(nowhere))
    assert done.returncode == 2
    assert done.stderr.strip() == (
        f"error: --out {nowhere}: {nowhere.parent} is not a folder; make it first"
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken.onnx"]  # no partial left


def test_after_a_gap_the_estimator_feeds_no_motion_over_it(exported, monkeypatch):
    """The motor's velocity, like the flow, restarts after lost frames: a move over the gap
    is not motion one frame apart, which is all the model trained on."""
    pytest.importorskip("onnxruntime", reason="the estimate extra: pip install -e '.[estimate]'")
    cv2 = pytest.importorskip("cv2", reason="the model extra: pip install -e '.[model]'")
    from ommdb_estimate.step import PhaseEstimator

    _, path, _ = exported
    estimator, fed = PhaseEstimator(path), []
    monkeypatch.setattr(estimator, "step", lambda *inputs: fed.append(inputs) or np.zeros(3))
    rng = np.random.default_rng(0)
    texture = cv2.GaussianBlur(rng.uniform(0, 255, (380, 640)), (0, 0), 4).astype(np.uint8)
    frames = [cv2.imencode(".jpg", texture[k : k + 360])[1].tobytes() for k in (0, 8, 16)]
    for jpeg, position_mm in zip(frames[:2], (2.0, 4.0), strict=True):
        estimator.logits(jpeg, np.zeros(6), position_mm)
    estimator.restart_motion()
    estimator.logits(frames[2], np.zeros(6), 9.0)
    (_, _, first), (moving_flow, _, moving), (after_flow, _, after) = fed
    assert first[1] == 0 and moving[1] == pytest.approx(20 / 7)  # 20 mm/s over a 7 mm span
    assert after.tolist() == [1.0, 0.0]  # at the span's top, and still
    assert np.abs(moving_flow - (-0.25 / 1.5)).max() > 0.5  # the texture moved between frames
    assert after_flow == pytest.approx(np.full_like(after_flow, -0.25 / 1.5))  # no flow


def test_a_model_saved_before_the_motor_velocity_is_named_with_the_fix(exported, tmp_path):
    _, path, _ = exported
    older = torch.load(path.with_name("model.pt"), weights_only=True)
    del older["motor_inputs"]  # and an LSTM fed one motor value, as every model before it
    weights = older["weights"]
    weights["lstm.weight_ih_l0"] = weights["lstm.weight_ih_l0"][:, :-1].clone()
    torch.save(older, tmp_path / "older.pt")
    done = model("export", str(tmp_path / "older.pt"), "--out", str(tmp_path / "older.onnx"))
    assert done.returncode == 2
    assert done.stderr.strip() == (
        f"error: {tmp_path / 'older.pt'}: takes the motor as position, not position,velocity; "
        "train it again with `python -m ommdb_model train`"
    )
    assert not (tmp_path / "older.onnx").exists()
    torch.save({"epoch": 3}, tmp_path / "other-tool.pt")  # a checkpoint of something else
    done = model("export", str(tmp_path / "other-tool.pt"), "--out", str(tmp_path / "o.onnx"))
    assert done.returncode == 2
    assert "other-tool.pt: not a model saved by `python -m ommdb_model train`" in done.stderr


def test_the_estimator_refuses_a_file_that_is_not_a_model_or_has_other_flow_settings(
    exported, tmp_path
):
    pytest.importorskip("onnxruntime", reason="the estimate extra: pip install -e '.[estimate]'")
    from ommdb_estimate.step import ModelFileError, PhaseEstimator

    _, path, _ = exported
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"not a model")
    with pytest.raises(ModelFileError, match=r"junk.onnx: not an ONNX model \("):
        PhaseEstimator(junk)
    proto = onnx.load(path)
    tag = next(p for p in proto.metadata_props if p.key == "ommdb.flow_settings_tag")
    tag.value = "0ther0cv"
    other = tmp_path / "other-opencv.onnx"
    onnx.save(proto, other)
    with pytest.raises(ModelFileError, match="trained on flow settings 0ther0cv, this estimator"):
        PhaseEstimator(other)
    proto = onnx.load(path)  # an export from before the motor's velocity was an input
    proto.metadata_props.remove(
        next(p for p in proto.metadata_props if p.key == "ommdb.motor_inputs")
    )
    older = tmp_path / "position-only.onnx"
    onnx.save(proto, older)
    with pytest.raises(
        ModelFileError, match="takes the motor as position, this estimator gives position,velocity"
    ):
        PhaseEstimator(older)
    assert PhaseEstimator(path).classes == ("inhale", "hold", "exhale")
