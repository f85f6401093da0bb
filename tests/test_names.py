"""Participant names are safe path components (slip_env.checks.check_name): the rule is defined
once and applied where a name is set (Participant, TOML ``name``: tests/test_participants.py,
``identify --name``) and where the grid derives a directory from it, so no name can make the grid
write outside ``--out``."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import pytest

from agents import grid as G
from slip_env.checks import NAME_RULE, check_name
from slip_env.cli.identify import cli_identify
from slip_env.model.participants import PARTICIPANTS, load_participant

GOOD = ["P1", "runner", "P3-stiff", "P2_soft.v2", "a+b", "x" * 64, "0", "-dash", "R1.toml"]
BAD = ["", "/abs/path", "../../x", "..", ".", ".hidden", "a/b", "a\\b", "a b", "x" * 65, "tab\t", "new\nline",
       "caf\u00e9", "semi;colon", "star*", "~home", "a\0b", 12, None]


@pytest.mark.parametrize("name", GOOD)
def test_check_name_accepts(name):
    assert check_name("name", name) == name


@pytest.mark.parametrize("name", BAD)
def test_check_name_rejects_with_the_rule(name):
    with pytest.raises(ValueError) as exc:
        check_name("the_param", name)
    msg = str(exc.value)
    assert msg.startswith("the_param must be ") and NAME_RULE in msg and "\n" not in msg.replace(repr(name), "")


@pytest.mark.parametrize("name", ["/abs/path", "../../x", ".hidden", "a b", ""])
def test_participant_construction_rejects_unsafe_names(name):
    p1 = PARTICIPANTS["P1"]
    with pytest.raises(ValueError, match="participant name must be"):
        dataclasses.replace(p1, name=name)


@pytest.mark.parametrize("name", ["/abs/path", "../../x"])
def test_grid_cli_rejects_traversing_toml_names(tmp_path, repo, name):
    """The issue's cases: the grid would have written to <name>/... outside --out."""
    toml = tmp_path / "p.toml"
    toml.write_text(f'base = "P1"\nname = "{name}"\n')
    out = tmp_path / "out"
    out.mkdir()
    before = sorted(p.name for p in tmp_path.iterdir())
    res = subprocess.run([sys.executable, "-m", "agents.grid", "--participant", str(toml), "--w-step", "2",
                          "--e-step", "20", "--e-span", "0", "--workers", "1", "--no-progress", "--out", str(out)],
                         cwd=repo, capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and res.stderr.count("\n") == 1, res.stderr
    assert res.stderr.startswith(f"python -m agents.grid: error: participant file {str(toml)!r}: participant name "
                                 "must be") and NAME_RULE in res.stderr
    assert not any(out.iterdir()) and sorted(p.name for p in tmp_path.iterdir()) == before
    assert not (tmp_path / "x").exists() and not (tmp_path.parent / "x").exists()


def test_grid_directory_is_checked_where_it_is_derived(tmp_path):
    """Even a Participant whose name was forced past its own check never yields a directory
    outside out_dir: the grid checks the name again when it derives the path."""
    p = dataclasses.replace(PARTICIPANTS["P1"], name="ok")
    object.__setattr__(p, "name", "../../escape")  # bypasses __post_init__
    spec = G.GridSpec.build(p, w_step=2.0, e_step=20.0, e_span=0.0)
    with pytest.raises(ValueError, match="participant name must be"):
        spec.root(tmp_path)
    with pytest.raises(ValueError, match="participant name must be"):
        G.run_grid(spec, tmp_path, workers=1, progress=False)
    assert not any(tmp_path.iterdir())
    good = G.GridSpec.build(dataclasses.replace(PARTICIPANTS["P1"], name="a+b.c-d_e"), w_step=2.0, e_step=20.0,
                            e_span=0.0)
    assert good.root(tmp_path).parent == tmp_path / "a+b.c-d_e"


@pytest.mark.parametrize("extra, label", [
    (["--name", "../../x"], "--name must be"),
    (["--name", "/abs/path"], "--name must be"),
    ([], "--name (default: the --out file's stem) must be"),  # --out 'my runner.toml'
])
def test_identify_rejects_unsafe_names_before_reading(tmp_path, capsys, extra, label):
    out = tmp_path / ("my runner.toml" if not extra else "r.toml")
    missing_csv = tmp_path / "absent.csv"  # the name is checked before the trial is read
    rc = cli_identify(["--csv", str(missing_csv), "--out", str(out), *extra])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1, err
    assert err.startswith(f"python -m slip_env identify: error: {label}") and NAME_RULE in err
    assert not any(tmp_path.iterdir())


def test_identify_stores_a_safe_name(tmp_path, capsys, trial_csv):
    csv = trial_csv("P1")
    out = tmp_path / "r.toml"
    assert cli_identify(["--csv", str(csv), "--out", str(out), "--name", "P1-lab.2"]) == 0, capsys.readouterr().err
    assert load_participant(out).name == "P1-lab.2"
