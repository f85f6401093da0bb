"""``python -m slip_env.regenerate``: rewrite the checked-in generated modules from their sources
(the index constants of the kernel's layouts, :mod:`slip_env.model.indices`, and of the env's,
:mod:`slip_env.env.indices`; the unrolled DOP853 steps, :mod:`slip_env.model.dop853_steps`, from the
tableau of :mod:`slip_env.model.dop853`) and say which changed. tests/test_layouts.py checks that this
changes nothing."""

from __future__ import annotations

from pathlib import Path

from .env import schema
from .model import dop853, layout

ROOT = Path(__file__).resolve().parent


def generated() -> dict[Path, str]:
    """Each generated module's path and the text it must have."""
    return {ROOT / "model" / "indices.py": layout.indices_source(), ROOT / "env" / "indices.py": schema.indices_source(),
            ROOT / "model" / "dop853_steps.py": dop853.steps_module_source()}


def main() -> int:
    for path, text in generated().items():
        same = path.exists() and path.read_text() == text
        if not same:
            path.write_text(text)
        print(f"{path.relative_to(ROOT.parent)}: {'unchanged' if same else 'rewritten'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
