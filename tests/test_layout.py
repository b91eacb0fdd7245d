"""Architecture: imports flow one way along the chain, and the FMU runtimes stay small.

The stage order is written once, here: ``curvetrack_core`` (parameters → beam → periodic
solver → responses → table → rational model) → ``fmu_src`` (time-domain model, FMU) →
``vehicle_demo`` (co-simulation) → ``studies`` (parameter studies) → ``curvetrack`` (the
command line). A module may import from its own stage and earlier ones only.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
STAGES = ["curvetrack_core", "fmu_src", "vehicle_demo", "studies", "curvetrack"]


def _imports(path: Path) -> list[tuple[str, int]]:
    """(absolute module name, line) of every import in the file."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append((node.module, node.lineno))
    return out


def _modules(package: str) -> list[Path]:
    return sorted((ROOT / package).rglob("*.py"))


@pytest.mark.parametrize("stage", STAGES)
def test_no_module_imports_a_later_stage(stage):
    """Every import of a project package names the module's own stage or an earlier one."""
    later = set(STAGES[STAGES.index(stage) + 1 :])
    bad = [
        f"{path.relative_to(ROOT)}:{line} imports {name}"
        for path in _modules(stage)
        for name, line in _imports(path)
        if name.split(".")[0] in later
    ]
    assert not bad, "imports up the chain:\n" + "\n".join(bad)


def test_every_stage_has_modules():
    """The check above cannot pass vacuously: each stage holds Python modules."""
    for stage in STAGES:
        assert len(_modules(stage)) >= 2, stage


def _runtime_folders() -> dict[str, Path]:
    """What ships inside the pythonfmu FMUs: the folders their builds copy whole."""
    from fmu_src.build import RUNTIME_FOLDERS as TRACK
    from vehicle_demo.fmu import RUNTIME_FOLDERS as VEHICLE

    return {f"track {k}": v for k, v in TRACK.items()} | {
        f"vehicle {k}": v for k, v in VEHICLE.items()
    }


def test_fmu_runtime_folders_are_self_contained():
    """Each folder shipped inside a pythonfmu FMU (copied whole, `fmu_src.packaging`)
    imports only the standard library, numpy (and pythonfmu: the FMU's own runtime) and
    modules of the same folder, by relative import, so the FMUs run without the project
    installed."""
    allowed = set(sys.stdlib_module_names) | {"numpy", "pythonfmu"}
    bad = []
    for label, folder in _runtime_folders().items():
        modules = sorted(folder.glob("*.py"))
        assert (folder / "__init__.py") in modules, label
        for path in modules:
            tree = ast.parse(path.read_text(encoding="utf-8"))
            for node in ast.walk(tree):
                if isinstance(node, ast.ImportFrom) and node.level > 1:
                    bad.append(f"{path.relative_to(ROOT)}:{node.lineno} leaves its folder")
            bad += [
                f"{path.relative_to(ROOT)}:{line} imports {name}"
                for name, line in _imports(path)
                if name.split(".")[0] not in allowed
            ]
    assert not bad, "\n".join(bad)


def test_fmu_runtime_check_sees_a_violation(tmp_path):
    """The runtime check reads relative imports that leave the folder and absolute imports
    of the project."""
    f = tmp_path / "m.py"
    f.write_text("from ..x import y\nimport curvetrack_core\n", encoding="utf-8")
    tree = ast.parse(f.read_text(encoding="utf-8"))
    assert any(isinstance(n, ast.ImportFrom) and n.level == 2 for n in ast.walk(tree))
    assert ("curvetrack_core", 2) in _imports(f)


def test_layout_check_sees_a_violation(tmp_path):
    """The import reader finds an up-the-chain import when one is there."""
    f = tmp_path / "m.py"
    f.write_text("import os\nfrom vehicle_demo.cosim import run\n", encoding="utf-8")
    assert ("vehicle_demo.cosim", 2) in _imports(f)
