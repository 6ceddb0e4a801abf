"""Import layering: solvers/ knows nothing of study/, controllers nothing of the hidden plant."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# What a controller is built from: none may import the simulator's hidden model.
CONTROLLER_MODULES = ("controllers", "laws", "observer", "guidance", "governor", "mpc", "path")


def imports(path: Path) -> set[str]:
    """Every module a file imports, at any depth (function-level imports included)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
            out |= {f"{node.module}.{a.name}" for a in node.names}
    return out


def test_the_checker_sees_function_level_imports(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("def f():\n    from study import vehicle\n    import study.vehicle as v\n")
    assert {"study", "study.vehicle"} <= imports(f)


@pytest.mark.parametrize("path", sorted((ROOT / "solvers").rglob("*.py")), ids=lambda p: p.name)
def test_solvers_never_import_study(path):
    bad = {m for m in imports(path) if m == "study" or m.startswith("study.")}
    assert not bad, f"{path.name} imports {bad}"


@pytest.mark.parametrize("name", CONTROLLER_MODULES)
def test_controllers_never_import_the_hidden_model(name):
    bad = {m for m in imports(ROOT / "study" / f"{name}.py") if m.startswith("study.vehicle")}
    assert not bad, f"study/{name}.py imports {bad}"
