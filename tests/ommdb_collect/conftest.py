import subprocess
import sys
from pathlib import Path

import pytest

# the reference model's fold 0, trained on a fake study (tests/fixtures/README.md)
LIVE_MODEL = Path(__file__).resolve().parents[1] / "fixtures" / "live-model.pt"


@pytest.fixture(scope="session")
def model_file(tmp_path_factory) -> str:
    """The fixture model exported here, so its flow settings are this machine's OpenCV's."""
    pytest.importorskip("torch", reason="the model extra: pip install -e '.[model]'")
    pytest.importorskip("onnxruntime", reason="the estimate extra: pip install -e '.[estimate]'")
    out = tmp_path_factory.mktemp("model") / "live-model.onnx"
    done = subprocess.run(
        [sys.executable, "-m", "ommdb_model", "export", str(LIVE_MODEL), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    return str(out)
