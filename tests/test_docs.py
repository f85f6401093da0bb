"""The rendered docs: ``mkdocs build --strict`` passes, and the docs name no path of one machine.

(a) needs the ``docs`` extra (mkdocs, mkdocs-material, mkdocstrings[python]) and is skipped
without it. (b) always runs.
"""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

DOCS_MODULES = ("mkdocs", "material", "mkdocstrings", "mkdocstrings_handlers.python")
"""What ``mkdocs build`` needs for this project's mkdocs.yml (theme, plugin, handler)."""

MACHINE_PATH_RE = re.compile(r"(?<![\w.~-])/(?:work|root|tmp)/")
"""An absolute path of the machine the docs were written on (a user's machine has none of them)."""


def _missing_docs_modules() -> list[str]:
    missing = []
    for name in DOCS_MODULES:
        try:
            found = importlib.util.find_spec(name) is not None
        except ModuleNotFoundError:
            found = False
        if not found:
            missing.append(name)
    return missing


def test_mkdocs_build_strict(tmp_path):
    missing = _missing_docs_modules()
    if missing:
        pytest.skip(f"the docs extra is not installed (missing {', '.join(missing)}): pip install -e '.[docs]'")
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, f"mkdocs build --strict failed:\n{proc.stdout}\n{proc.stderr}"
    site = tmp_path / "site"
    for page in ("index.html", "tutorials/tune-your-own-runner/index.html", "tutorials/train-an-agent/index.html",
                 "api/env/index.html"):
        assert (site / page).is_file(), f"{page} was not built"
    # the API reference is generated from the docstrings: SlipRunV1Env's contract is on its page
    env_page = (site / "api/env/index.html").read_text(encoding="utf-8")
    assert 'id="slip_env.env.SlipRunV1Env"' in env_page and "Observation Space" in env_page


def _doc_files() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


def test_doc_files_found():
    names = {p.relative_to(ROOT).as_posix() for p in _doc_files()}
    assert {"README.md", "docs/index.md", "docs/MODEL.md", "docs/TUNING.md"} <= names


@pytest.mark.parametrize("path", _doc_files(), ids=lambda p: p.relative_to(ROOT).as_posix())
def test_no_machine_paths(path):
    hits = [f"{path.relative_to(ROOT).as_posix()}:{n}: {line.strip()[:120]}"
            for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1) if MACHINE_PATH_RE.search(line)]
    assert not hits, "absolute paths of this machine in the docs:\n" + "\n".join(hits)


@pytest.mark.parametrize("text, found", [("--conf-file /work/main/agents/hyperparams/ppo.yml", True),
                                         ("'json': '/tmp/bench/bench_env.json'", True), ("see /root/x", True),
                                         ("agents/hyperparams/ppo.yml", False), ("logs/tmp/x", False),
                                         ("~/work/x", False), ("http://example.org/tmp/x", False)])
def test_machine_path_pattern(text, found):
    assert bool(MACHINE_PATH_RE.search(text)) is found


INTERNAL_ISSUE_RE = re.compile(r"\b[Ii]ssues? #?\d+|\b[Ii]ssue \"")
"""The project's internal issues, by number ("issue 13", "Issue 5's") or by title ('issue "scale"'),
which a user cannot look up.
Another project's issue (``numba issue #2811``) names its project and is allowed."""


def _user_facing_files() -> list[Path]:
    py = [p for d in ("slip_env", "agents", "benchmarks") for p in sorted((ROOT / d).rglob("*.py"))]
    return [*_doc_files(), *py, ROOT / "train.py"]


@pytest.mark.parametrize("path", _user_facing_files(), ids=lambda p: p.relative_to(ROOT).as_posix())
def test_no_internal_issue_numbers(path):
    hits = [f"{path.relative_to(ROOT).as_posix()}:{n}: {line.strip()[:120]}"
            for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1)
            if INTERNAL_ISSUE_RE.search(line.replace("numba issue #", "numba-issue-"))]
    assert not hits, "internal issue numbers in what users read:\n" + "\n".join(hits)


@pytest.mark.parametrize("text, found", [("Targets (issue 5): k", True), ("Issue 13's targets", True),
                                         ("issues 4 and 5", True), ("numba issue #2811", False),
                                         ("an issue with the fit", False), ("tissue 5", False),
                                         ('(issue "a potential-energy tactic")', True)])
def test_internal_issue_pattern(text, found):
    assert bool(INTERNAL_ISSUE_RE.search(text.replace("numba issue #", "numba-issue-"))) is found
