"""The arrows between packages point one way (DESIGN.md 2, docs/architecture.md). Every import
of every module, lazy ones inside functions included, is checked against the rules."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
OURS = ("devices", "protocols", "ommdb_collect", "ommdb_label", "ommdb_model", "ommdb_estimate")


def _inside(name: str, package: str) -> bool:
    return name == package or name.startswith(package + ".")


def allowed(importer: str, imported: str, lazy: bool = False) -> bool:
    """May module `importer` import module `imported` (both ours), at the top of the module
    or (`lazy`) inside a function?"""
    if importer == "ommdb_label.baselines":  # the model imports it: it must bring nothing
        return False
    if _inside(importer, "ommdb_collect.log"):
        return _inside(imported, "ommdb_collect.log")
    if _inside(importer, "devices.simulation"):
        return _inside(imported, "devices.simulation") or imported == "devices.clock"
    if _inside(importer, "devices.fake"):
        return _inside(imported, "devices")
    if _inside(importer, "devices"):  # a real driver never pulls in the simulator or a fake
        return _inside(imported, "devices") and not any(
            _inside(imported, p) for p in ("devices.simulation", "devices.fake")
        )
    if _inside(importer, "protocols"):
        return _inside(imported, "protocols") or imported in ("devices.clock", "devices.base")
    if _inside(importer, "ommdb_collect"):  # the live estimate's process, lazily: an extra
        if lazy and _inside(imported, "ommdb_estimate"):
            return True
        return any(_inside(imported, p) for p in ("devices", "protocols", "ommdb_collect"))
    if _inside(importer, "ommdb_label"):
        return (
            _inside(imported, "ommdb_label")
            or _inside(imported, "ommdb_collect.log")
            or imported == "ommdb_collect.console"
        )
    if _inside(importer, "ommdb_estimate"):  # the robot runs it: nothing else of ours
        return _inside(imported, "ommdb_estimate")
    if _inside(importer, "ommdb_model"):  # reads a release's files, not the toolkit's code
        return any(_inside(imported, p) for p in ("ommdb_model", "ommdb_estimate")) or imported in (
            "ommdb_label.baselines",  # the guesses that read no person, computed one way
            "ommdb_collect.console",  # the command lines' one-line errors
        )
    return True


def module_name(root: Path, path: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _is_module(root: Path, name: str) -> bool:
    base = root.joinpath(*name.split("."))
    return base.with_suffix(".py").exists() or (base / "__init__.py").exists()


def imports_of(root: Path, path: Path) -> list[tuple[int, str, bool]]:
    """(line, module, inside a function) of every import of one of our packages in the file."""
    me = module_name(root, path)
    found = []
    tree = ast.parse(path.read_text(), str(path))
    functions = (ast.FunctionDef, ast.AsyncFunctionDef)
    lazy = {
        id(inner)
        for node in ast.walk(tree)
        if isinstance(node, functions)
        for inner in ast.walk(node)
    }
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name, id(node) in lazy) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                package = me.split(".")[: -node.level] if path.name != "__init__.py" else None
                package = package if package is not None else me.split(".")[: 1 - node.level]
                base = ".".join([*package, *([base] if base else [])])
            for alias in node.names:
                full = f"{base}.{alias.name}"
                name = full if _is_module(root, full) else base
                found.append((node.lineno, name, id(node) in lazy))
    return [(line, name, inner) for line, name, inner in found if name.split(".")[0] in OURS]


def violations(root: Path) -> list[str]:
    out = []
    for package in OURS:
        for path in sorted((root / package).rglob("*.py")):
            importer = module_name(root, path)
            for line, imported, lazy in imports_of(root, path):
                if not allowed(importer, imported, lazy):
                    out.append(f"{path.relative_to(root)}:{line}: {importer} -> {imported}")
    return out


def test_every_import_points_the_right_way():
    assert violations(REPO) == []


def test_the_estimator_brings_no_torch():
    """The robot installs the `estimate` extra, without PyTorch (DESIGN.md 2)."""
    probe = (
        "import sys, ommdb_estimate.step, ommdb_estimate.features; print('torch' in sys.modules)"
    )
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=REPO)
    assert done.stdout.strip() == "False", done.stderr
    for path in sorted((REPO / "ommdb_estimate").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else []
            names += [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            assert not any(n.split(".")[0] == "torch" for n in names), path


def test_a_planted_back_edge_is_found(tmp_path):
    files = {
        "devices/__init__.py": "",
        "devices/base.py": "",
        "devices/belt.py": "import devices.base\nfrom devices.simulation import world\n",
        "devices/simulation/__init__.py": "",
        "devices/simulation/world.py": "",
        "protocols/__init__.py": "",
        "protocols/schedule.py": "def f():\n    from devices.simulation.world import X\n",
        "ommdb_collect/__init__.py": "",
        "ommdb_collect/rig.py": "",
        "ommdb_collect/live.py": (  # at the top: refused; inside a function: the extra's way
            "import ommdb_estimate.step\ndef f():\n    import ommdb_estimate\n"
        ),
        "ommdb_estimate/__init__.py": "",
        "ommdb_estimate/step.py": "",
        "ommdb_collect/log/__init__.py": "",
        "ommdb_collect/log/channels.py": "from devices.belt import BeltReading\n",
        "ommdb_collect/log/merge.py": "from ..rig import Rig\nfrom . import channels\n",
        "ommdb_label/__init__.py": "",
        "ommdb_label/cli.py": "from ommdb_collect.rig import Rig\nimport ommdb_collect.log\n",
    }
    for rel, text in files.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    assert violations(tmp_path) == [
        "devices/belt.py:2: devices.belt -> devices.simulation.world",
        "protocols/schedule.py:2: protocols.schedule -> devices.simulation.world",
        "ommdb_collect/live.py:1: ommdb_collect.live -> ommdb_estimate.step",
        "ommdb_collect/log/channels.py:1: ommdb_collect.log.channels -> devices.belt",
        "ommdb_collect/log/merge.py:1: ommdb_collect.log.merge -> ommdb_collect.rig",
        "ommdb_label/cli.py:1: ommdb_label.cli -> ommdb_collect.rig",
    ]


def test_the_log_vocabulary_agrees_with_the_protocol():
    from ommdb_collect.log import vocabulary
    from protocols.cadence import CADENCE_NAMES, PHASE_ORDER
    from protocols.conditions import CONDITIONS

    assert tuple(CONDITIONS) == vocabulary.CONDITIONS
    assert vocabulary.CADENCES == CADENCE_NAMES
    assert tuple(p.value for p in PHASE_ORDER) == vocabulary.PHASES
