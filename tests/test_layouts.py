"""The layouts' index constants are plain names in checked-in generated modules
(slip_env/model/indices.py, slip_env/env/indices.py): regenerating them changes nothing, they equal
the layouts' columns, and the modules that read them import them by name."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from slip_env import regenerate
from slip_env.env import indices as env_indices
from slip_env.env import schema
from slip_env.model import indices as model_indices
from slip_env.model import kernel as K
from slip_env.model import layout

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("path", sorted(regenerate.generated(), key=str), ids=lambda p: p.parent.name)
def test_regenerating_changes_nothing(path):
    assert path.read_text() == regenerate.generated()[path], "run python -m slip_env.regenerate"


@pytest.mark.parametrize("module, constants", [(model_indices, layout.CONSTANTS), (env_indices, schema.CONSTANTS)])
def test_generated_constants_are_the_layouts_columns(module, constants):
    defined = {k: v for k, v in vars(module).items() if k.isupper()}
    assert defined == constants


def test_columns_by_name_and_by_constant_agree():
    assert K.P_EREF == layout.PARAMS.index("e_ref_j") and K.R_APEX_T == layout.RECORD.index("apex_time_s")
    assert env_indices.O_WP == schema.OBS.index("w_p_in_effect") and env_indices.I_REWARD == schema.INFO.index("reward")
    assert env_indices.NO == len(schema.OBS_SPEC) and env_indices.NO_V1 == len(schema.OBS_SPEC_V1)


def test_no_generated_globals_or_star_imports_in_the_package():
    """No ``globals().update`` and no ``import *``: every name a module uses is visible to a linter."""
    for path in sorted((ROOT / "slip_env").rglob("*.py")) + sorted((ROOT / "agents").rglob("*.py")):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                assert all(a.name != "*" for a in node.names), f"{path}: import *"
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "update":
                base = node.func.value
                assert not (isinstance(base, ast.Call) and getattr(base.func, "id", "") == "globals"), \
                    f"{path}:{node.lineno}: globals().update"


def test_the_grid_library_imports_no_command_line():
    """Importing ``agents.grid`` (the library) loads no command-line module; ``agents.grid.main``
    imports its command line only when called."""
    import subprocess
    import sys

    code = ("import sys, agents.grid; "
            "print(sorted(m for m in sys.modules if m.startswith(('slip_env.cli', 'agents.grid.cli'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "[]", out.stdout


def _scripts() -> list[Path]:
    root = Path(__file__).resolve().parents[1]
    return sorted([*(root / "benchmarks").rglob("*.py"), *(root / "tests").rglob("*.py")])


@pytest.mark.parametrize("path", _scripts(), ids=lambda p: f"{p.parent.name}/{p.name}")
def test_benchmarks_and_tests_use_the_public_api(path):
    """benchmarks/ and tests/ edit no ``sys.path`` and import no private name of slip_env or agents
    (``from slip_env.x import _y``), and tests import nothing from benchmarks/: they run on the
    installed package as a user's code would."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    bad = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] in ("slip_env", "agents"):
            bad += [f"line {node.lineno}: from {node.module} import {a.name}" for a in node.names
                    if a.name.startswith("_")]
        if (isinstance(node, ast.Attribute) and node.attr == "path" and isinstance(node.value, ast.Name)
                and node.value.id == "sys"):
            bad.append(f"line {node.lineno}: sys.path")
        if path.parent.name == "tests" and (
                (isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "benchmarks")
                or (isinstance(node, ast.Import) and any(a.name.split(".")[0] == "benchmarks" for a in node.names))):
            bad.append(f"line {node.lineno}: a test imports benchmarks/ (run it as python -m benchmarks.X)")
    assert not bad, "\n".join(bad)
