"""The apex-speed rule of identification (``--apex-speed``) on the shipped real excerpts (Fukuchi,
Fukuchi & Duarte 2017, PeerJ 5:e3298): runner 2's pelvis centroid is not the centre of mass in
flight (docs/MODEL.md, "The apex speed of a marker COG")."""

from __future__ import annotations

import pytest

from slip_env.identify import IdentifyConfig, identify
from slip_env.identify.cog import assemble_trial

from real_trials import run_cli as _cli, series  # noqa: F401 (series: a fixture)


def test_impulse_apex_speed_lets_runner2_pelvis_run(series):
    """Runner 2 (4.5 m/s, shipped excerpt, pelvis COG): the pelvis centroid's mid-flight speed is below
    the mean speed, which no centre of mass can be when stance brakes, then propels; no base gains of
    the search then settle. With ``apex_speed="impulse"`` (the centre of mass's flight speed from the
    horizontal GRF) the apex speed is above the mean speed, the two COG methods give nearly the same
    one, and the search finds gains with which the default strategy (weights 1, E_ref = the measured
    flight energy) runs 60 s from the measured apex and settles at v_ref (docs/MODEL.md, "Real
    runners")."""
    from agents.base_gains import search, with_gains
    from slip_env import simulate
    from slip_env.identify import to_participant

    f, m = series["RBDS002runT45"]
    ids = {}
    for cog in ("pelvis", "grf"):
        cols, _ = assemble_trial(f, m, cog)
        for rule in ("cog", "impulse"):
            ids[cog, rule] = identify(cols, belt_speed_mps=4.5, v_ref_mps=4.5, config=IdentifyConfig(apex_speed=rule))
    assert ids["pelvis", "cog"].vx0_mps < ids["pelvis", "cog"].speed_mps < ids["pelvis", "impulse"].vx0_mps
    assert ids["grf", "impulse"].vx0_mps > ids["grf", "impulse"].speed_mps
    gap = {r: abs(ids["pelvis", r].vx0_mps - ids["grf", r].vx0_mps) for r in ("cog", "impulse")}
    assert gap["impulse"] < 0.01 < 0.05 < gap["cog"], gap
    for k in ("k_n_per_m", "l0_m", "theta0_deg", "y0_m"):  # only the apex speed and the energy move
        assert getattr(ids["pelvis", "impulse"], k) == getattr(ids["pelvis", "cog"], k)
    grid = dict(kk=(-8000.0, 0.0, 500.0), kth=(0.0, 0.6, 0.04), kf=(0.0, 80.0, 4.0), progress=False)
    runs = {}
    for rule in ("cog", "impulse"):
        p = to_participant(ids["pelvis", rule], name=f"r2_{rule}")
        runs[rule] = p, search(p, **grid)
    assert runs["cog"][1].best is None
    p, res = runs["impulse"]
    assert res.best is not None
    q = with_gains(p, res)
    assert q.vx0_mps == ids["pelvis", "impulse"].vx0_mps and q.table4_e_ref_j == ids["pelvis", "impulse"].flight_energy_j
    s = simulate(q, weights=(1.0, 1.0, 1.0), e_ref_j=q.table4_e_ref_j, duration_s=60.0).summary
    assert s.status == "ok" and s.settled and abs(s.speed_mps - 4.5) <= 0.002


@pytest.mark.parametrize("cog, rule, hint", [("pelvis", "cog", True), ("grf", "cog", False),
                                             ("pelvis", "impulse", False)])
def test_cli_says_when_the_cog_apex_speed_is_below_the_mean_speed(tmp_path, capsys, cog, rule, hint):
    """Runner 2's pelvis centroid has an apex speed below its mean speed (no centre of mass does): the
    report says so and names --apex-speed impulse; with the grf COG, or with impulse, it does not."""
    rc, _ = _cli(tmp_path, "RBDS002runT45", "--bootstrap", "0", "--cog", cog, "--apex-speed", rule)
    text = capsys.readouterr().out
    assert rc == 0, text
    assert ("is below its mean speed" in text and "--apex-speed impulse" in text) is hint, text


def test_cli_apex_speed_in_the_header_only_when_impulse(tmp_path, capsys):
    """Runner 2's excerpt: ``--apex-speed cog`` writes no apex-speed line; ``impulse`` does, with a
    higher apex speed and flight energy and the same leg; the default ``auto`` chooses ``impulse`` for
    the pelvis COG (its apex speed is below its mean speed) and says why, and ``cog`` for the grf COG,
    whose TOML is then the same bytes as with ``--apex-speed cog``."""
    from slip_env import load_participant

    outs = {}
    for cog in ("pelvis", "grf"):
        for rule in ("cog", "impulse", None):
            d = tmp_path / f"{cog}_{rule}"
            d.mkdir()
            extra = () if rule is None else ("--apex-speed", rule)
            rc, out = _cli(d, "RBDS002runT45", "--bootstrap", "0", "--cog", cog, "--name", "r2", *extra)
            outs[cog, rule] = capsys.readouterr().out, out.read_text(), load_participant(out)
            assert rc == 0, outs[cog, rule][0]
    text, head, cog_p = outs["pelvis", "cog"]
    assert "apex speed" not in head
    text, head, imp = outs["pelvis", "impulse"]
    assert "(apex speed: impulse)" in text and "apex speed (vx0_mps" in head and "auto" not in head
    assert imp.vx0_mps > cog_p.vx0_mps and imp.table4_e_ref_j > cog_p.table4_e_ref_j
    assert imp.k_n_per_m == cog_p.k_n_per_m
    text, head, auto = outs["pelvis", None]
    assert "(apex speed: impulse; chosen by --apex-speed auto: the COG's apex speed" in text
    assert "chosen by --apex-speed auto" in head and auto.vx0_mps == imp.vx0_mps
    assert outs["grf", None][1] == outs["grf", "cog"][1] and "apex speed" not in outs["grf", None][1]
