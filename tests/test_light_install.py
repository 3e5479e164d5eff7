"""The robot's install: `pip install .` with no extras records and inspects a fake session,
has none of the labeling stack, and `label` says in one line which extra it needs."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def run(args: list[str], cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run(
        args, cwd=cwd, capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL
    )


@pytest.mark.slow
def test_the_base_install_records_without_the_labeling_stack(tmp_path):
    venv = tmp_path / "venv"
    assert run([sys.executable, "-m", "venv", str(venv)], tmp_path).returncode == 0
    python, bin_dir = venv / "bin" / "python", venv / "bin"
    source = tmp_path / "source"  # a copy: building in place would leave build/ in the repo
    skip = shutil.ignore_patterns(".*", "*-data", "*.egg-info", "build", "tests")
    shutil.copytree(REPO, source, ignore=skip)
    pip = run([str(python), "-m", "pip", "install", "-q", str(source)], tmp_path)
    assert pip.returncode == 0, pip.stderr[-2000:]
    for module in ("pyarrow", "datasets", "mlcroissant", "label_studio_sdk", "pandas"):
        probe = run([str(python), "-c", f"import {module}"], tmp_path)
        assert probe.returncode != 0, f"{module} is installed by the base install"
    data = tmp_path / "data"
    recorded = run(
        [
            *(str(bin_dir / "collect"), "run", "--rig", "fake", "--speed", "sim", "--yes"),
            *("--condition", "breathing-lap", "--cadence", "4444", "--participant", "101"),
            *("--duration", "10", "--data", str(data)),
        ],
        tmp_path,
    )
    assert recorded.returncode == 0, recorded.stderr
    log = data / "raw" / "101" / "101_breathing-lap_4444.mcap"
    inspected = run([str(bin_dir / "collect"), "inspect", str(log), "--json"], tmp_path)
    assert inspected.returncode == 0, inspected.stderr
    assert '"/belt/force"' in inspected.stdout
    built = run(
        [
            *(str(bin_dir / "label"), "build", "--data", str(data)),
            *("--out", str(tmp_path / "out"), "--version", "1.0.0"),
        ],
        tmp_path,
    )
    assert built.returncode == 1
    assert built.stderr.strip().splitlines() == [
        "error: label needs the 'label' extra (label_studio_sdk, pyarrow, mlcroissant, "
        "datasets, threadpoolctl missing): pip install 'ommdb-toolkit[label]'"
    ]
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_the_robot_and_label_extras_together_fail_at_install_naming_numpy(tmp_path):
    """pyarrow 26 needs numpy 2 at import but does not declare it; the robot extra keeps numpy
    below 2. pip must refuse the pair when installing, not leave an install that cannot
    import pyarrow. The robot extra alone resolves (the label extra alone is the dev venv's)."""
    source = tmp_path / "source"
    skip = shutil.ignore_patterns(".*", "*-data", "*.egg-info", "build", "tests", "docs", "bench")
    shutil.copytree(REPO, source, ignore=skip)

    def dry_run(extras: str) -> subprocess.CompletedProcess:
        pip = [sys.executable, "-m", "pip", "install", "--dry-run", "--ignore-installed"]
        return run([*pip, f"{source}[{extras}]"], tmp_path)

    both = dry_run("robot,label")
    assert both.returncode != 0
    assert "ResolutionImpossible" in both.stderr
    assert 'numpy>=2; extra == "label"' in both.stdout + both.stderr
    assert 'numpy<2 and >=1.24; extra == "robot"' in both.stdout + both.stderr
    robot = dry_run("robot")
    assert robot.returncode == 0, robot.stderr[-2000:]
