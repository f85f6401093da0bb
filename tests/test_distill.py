"""Rollout distillation (agents.distill) and the rollout with several base policies."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from agents.distill import DISTILL_ROUNDS, distill, fit, rollout_bases, round_dir
from agents.generalist import ADULT_DIR, GeneralistPolicy, met_in_run, run_generalist
from agents.lookahead import RolloutFilter, make_filter
from conftest import same_run


def test_the_shipped_adult_generalist_has_its_distilled_rounds():
    """The adult generalist's directory holds its rounds, each a policy that loads, made by
    ``python -m agents.distill`` with the defaults (its policy.json says so); the paper's has none."""
    bases = rollout_bases(GeneralistPolicy(ADULT_DIR))
    assert [b.path for b in bases] == [round_dir(ADULT_DIR, r) for r in range(1, DISTILL_ROUNDS + 1)]
    for r, b in enumerate(bases, start=1):
        rec = b.record["distilled"]
        assert rec["round"] == r and rec["runners"] == 300 and rec["epochs"] == 20 and rec["strides"] == 16
        assert rec["samples"] > 10_000 and 0 < rec["mse"] < 0.1
        assert b.env_kwargs == GeneralistPolicy(ADULT_DIR).env_kwargs
    assert rollout_bases(GeneralistPolicy()) == [] and rollout_bases(object()) == []


def test_a_second_copy_of_the_policy_as_a_base_changes_no_action():
    """With the policy itself as a second base, every candidate of the second block ties with its
    twin of the first, and ties go to the first: the run is the single-base rollout's, bit for
    bit, at twice the look-ahead's strides."""
    pol = GeneralistPolicy()
    one = RolloutFilter(pol, 4)
    two = RolloutFilter(pol, 4, bases=(GeneralistPolicy(),))
    (a,) = run_generalist(pol, ["P2"], seed=3, init_noise=1.0, lookahead=one)
    (b,) = run_generalist(pol, ["P2"], seed=3, init_noise=1.0, lookahead=two)
    assert same_run(a, b) and one.replaced[0] == two.replaced[0] >= 1
    assert two.strides_simulated[0] == 2 * one.strides_simulated[0]


def test_each_base_continues_its_own_candidates():
    """A base that always proposes one fixed action: its candidates are looked ahead with that
    action in the loop, so that where it is the best plan the run takes its first action."""

    class Fixed:
        def __init__(self, a):
            self.a = np.asarray(a, dtype=np.float32)

        def predict(self, obs, deterministic=True):
            obs = np.asarray(obs)
            return (np.tile(self.a, (len(obs), 1)) if obs.ndim == 2 else self.a.copy()), None

    pol = GeneralistPolicy()
    la = RolloutFilter(pol, 3, bases=(Fixed([0.0, 0.0, 0.0, 0.0]),))
    (run,) = run_generalist(pol, ["P1"], seed=0, init_noise=0.0, lookahead=la)
    assert run.n_falls == 0 and la.bases[0] is pol and len(la.bases) == 2
    k = la._base_of.reshape(18, 1)
    assert (k[:9] == 0).all() and (k[9:] == 1).all()
    with pytest.raises(ValueError, match="more rollout bases need the rollout look-ahead"):
        make_filter(pol, "safety", 4, (pol,))


def test_stacked_policies_act_as_each_policy_on_its_block():
    from agents.generalist import StackedPolicies

    pols = [GeneralistPolicy(ADULT_DIR), *rollout_bases(GeneralistPolicy(ADULT_DIR))]
    stacked = StackedPolicies(pols)
    rng = np.random.default_rng(1)
    for scale in (1.0, 30.0):  # (30: observations far out, clipped)
        obs = (pols[0].obs_mean + scale * rng.normal(size=(3 * 7, 19)) * np.sqrt(pols[0].obs_var)).astype(np.float32)
        want = np.concatenate([p.actions(obs[7 * i: 7 * i + 7]) for i, p in enumerate(pols)])
        got = stacked.actions(obs)
        assert got.dtype == want.dtype and np.array_equal(got, want)
    with pytest.raises(ValueError, match="the same layer shapes"):
        StackedPolicies([pols[0], _narrow(pols[0])])


def _narrow(p):
    import copy

    q = copy.copy(p)
    q.layers = [(w[:32], b[:32]) if i == 0 else ((w[:, :32], b) if i == 1 else (w, b)) for i, (w, b) in enumerate(p.layers)]
    return q


def test_the_fit_is_seeded_and_moves_the_actor_toward_the_teacher(tmp_path):
    pol = GeneralistPolicy(ADULT_DIR)
    rng = np.random.default_rng(0)
    obs = pol.obs_mean + rng.normal(size=(512, 19)) * np.sqrt(pol.obs_var)
    teacher = np.clip(pol.actions(obs) + 0.3, -1, 1)
    before = float(((pol.actions(obs) - teacher) ** 2).mean())
    a1, mse1 = fit(pol, obs, teacher, epochs=3, seed=5)
    a2, mse2 = fit(pol, obs, teacher, epochs=3, seed=5)
    assert mse1 == mse2 and all(np.array_equal(a1[k], a2[k]) for k in a1)
    assert mse1 < before
    from agents.ppo.checkpoint import npz_bytes

    (tmp_path / "policy.npz").write_bytes(npz_bytes(a1))
    shutil.copy(ADULT_DIR / "policy.json", tmp_path / "policy.json")
    q = GeneralistPolicy(tmp_path)
    assert np.isclose(float(((q.actions(obs) - teacher) ** 2).mean()), mse1, rtol=1e-4)
    assert np.array_equal(q.obs_mean, pol.obs_mean)


def test_distill_keeps_finished_rounds_and_refuses_other_settings(tmp_path):
    """Two rounds on 2 runners with a 2-stride look-ahead: round 1 is written, kept (bytes
    unchanged) when the command is run again for two rounds, and round 2 is then added; other
    settings over a finished round are refused in one line, before any work."""
    d = tmp_path / "pol"
    d.mkdir()
    for f in ("policy.npz", "policy.json"):
        shutil.copy(ADULT_DIR / f, d / f)
    lines: list[str] = []
    kw = dict(runners=2, epochs=1, strides=2, seed=0, log=lines.append)
    (r1,) = distill(d, rounds=1, **kw)
    first = (r1 / "policy.npz").read_bytes()
    rec = json.loads((r1 / "policy.json").read_text())["distilled"]
    assert rec["round"] == 1 and rec["runners"] == 2 and rec["samples"] > 100
    out = distill(d, rounds=2, **kw)
    assert out == [round_dir(d, 1), round_dir(d, 2)] and (r1 / "policy.npz").read_bytes() == first
    assert lines[1].startswith("round 1: kept") and lines[2].startswith("round 2: ")
    assert len(rollout_bases(GeneralistPolicy(d))) == 2
    with pytest.raises(ValueError, match="was distilled with other settings"):
        distill(d, rounds=1, **{**kw, "epochs": 2})
    (r1 / "policy.json").write_text("[1, 2]")  # (not a round's record: refused in one line too)
    with pytest.raises(ValueError, match="must hold a JSON object"):
        distill(d, rounds=1, **kw)


def test_tune_takes_the_distilled_bases_of_the_adult_generalist(tmp_path):
    """agents.tune with the adult generalist: by default its two rounds serve the rollout (27
    candidates a step, named in the JSON); ``--rollout-bases none`` is the policy's rollout alone."""
    from agents.tune import main

    on, off = tmp_path / "on.json", tmp_path / "off.json"
    args = ["--participant", "P1", "--policy", "adult", "--lookahead-strides", "4"]
    assert main([*args, "--json", str(on)]) == 0
    assert main([*args, "--rollout-bases", "none", "--json", str(off)]) == 0
    a, b = json.loads(on.read_text()), json.loads(off.read_text())
    assert len(a["rollout_bases"]) == 2 and b["rollout_bases"] == []
    own_a = a["strides_simulated"] - a["lookahead_strides_simulated"]
    assert 27 * 4 * (own_a - 4) < a["lookahead_strides_simulated"] <= 27 * 4 * own_a
    ro = RolloutFilter(GeneralistPolicy(ADULT_DIR), 4)
    (ref,) = run_generalist(ro.model, ["P1"], seed=0, init_noise=0.0, lookahead=ro)
    assert b["stride_m"] == ref.stride_m and b["lookahead_strides_simulated"] == int(ro.strides_simulated[0])
    assert met_in_run(ref) == (b["status"] == "met")


def test_distill_refuses_bad_input_before_any_work(tmp_path, capsys):
    from agents.distill import main

    for argv, words in (([ "--policy", str(tmp_path)], "policy.npz' does not exist"),
                        (["--policy", str(ADULT_DIR), "--rounds", "0"], "--rounds"),
                        (["--policy", str(ADULT_DIR), "--runners", "-3"], "--runners"),
                        ([], "--policy: give the generalist directory to distil")):
        with pytest.raises(SystemExit) as e:
            main(argv)
        err = capsys.readouterr().err
        assert e.value.code == 2 and words in err and err.count("\n") == 1, err
    assert not (tmp_path / "distilled").exists()


def _adult_copy(tmp_path):
    """A copy of the adult generalist's directory, its two shipped rounds included."""
    d = tmp_path / "adult"
    shutil.copytree(ADULT_DIR, d)
    return d


def _damage(d, how):
    r1, r2 = round_dir(d, 1), round_dir(d, 2)
    if how == "round is a file":
        shutil.rmtree(r2)
        shutil.rmtree(r1)
        r1.write_text("x")
    elif how == "npz missing":
        (r1 / "policy.npz").unlink()
    elif how == "later round without its predecessor":
        shutil.rmtree(r1)
    elif how == "foreign round":
        for f in ("policy.npz", "policy.json"):  # the paper generalist's files, with a round's record
            shutil.copy(ADULT_DIR.parent / "generalist" / f, r1 / f)
        rec = json.loads((r1 / "policy.json").read_text())
        rec["distilled"] = json.loads((round_dir(ADULT_DIR, 1) / "policy.json").read_text())["distilled"]
        (r1 / "policy.json").write_text(json.dumps(rec))
    elif how in ("no distilled entry", "round as text", "other env settings"):
        rec = json.loads((r1 / "policy.json").read_text())
        if how == "no distilled entry":
            del rec["distilled"]
        elif how == "round as text":
            rec["distilled"]["round"] = "1"
        else:
            rec["env_kwargs"]["action_increment"] = 0.5
        (r1 / "policy.json").write_text(json.dumps(rec))
    elif how == "other observation statistics":
        from agents.ppo.checkpoint import npz_bytes

        with np.load(r1 / "policy.npz") as z:
            a = {k: z[k] for k in z.files}
        a["obs_var"] = a["obs_var"] * 2.0
        (r1 / "policy.npz").write_bytes(npz_bytes(a))


DAMAGE = {"round is a file": "is not a directory", "npz missing": "has no policy.npz",
          "later round without its predecessor": "is there without",
          "foreign round": "is not a round of", "no distilled entry": "is not a distilled round",
          "round as text": "distilled.round must be an integer, got '1'",
          "other env settings": "differs from the policy's in env_kwargs",
          "other observation statistics": "observation statistics differ"}


@pytest.mark.parametrize("how", list(DAMAGE))
def test_a_damaged_or_foreign_round_is_refused_not_left_out(tmp_path, how, monkeypatch, capsys):
    """agents.tune and agents.distill refuse, in one line and before any work, a round that is
    damaged, not distilled, not this policy's, or present after a missing one; before, tune left
    such rounds out without a word, and distill redid or kept them."""
    import agents.distill as D
    from agents.tune import main as tune_main

    d = _adult_copy(tmp_path)
    _damage(d, how)
    with pytest.raises(ValueError, match=DAMAGE[how]):
        rollout_bases(GeneralistPolicy(d))
    out = tmp_path / "t.json"
    with pytest.raises(SystemExit) as e:
        tune_main(["--participant", "P3", "--policy", str(d), "--json", str(out)])
    err = capsys.readouterr().err
    assert e.value.code == 2 and DAMAGE[how] in err and err.count("\n") == 1 and not out.exists(), err

    def no_work(*a, **k):
        raise AssertionError("a round's work started")

    monkeypatch.setattr("slip_env.population.train_runners", no_work)
    before = sorted(p.relative_to(d) for p in d.rglob("*"))
    with pytest.raises(SystemExit) as e:
        D.main(["--policy", str(d), "--runners", "300"])
    err = capsys.readouterr().err
    assert e.value.code == 2 and err.startswith("python -m agents.distill: error: ") and err.count("\n") == 1, err
    assert sorted(p.relative_to(d) for p in d.rglob("*")) == before


def test_a_diverged_fit_writes_no_round(tmp_path, monkeypatch):
    """A fit whose error is not finite (weights that overflow float32) is a one-line error, and
    its round is not written."""
    import agents.distill as D

    d = tmp_path / "pol"
    d.mkdir()
    for f in ("policy.npz", "policy.json"):
        shutil.copy(ADULT_DIR / f, d / f)
    monkeypatch.setattr(D, "collect", lambda policy, runners, seed, strides: (
        np.zeros((4, policy.obs_mean.shape[0])), np.zeros((4, 4), dtype=np.float32), 0))
    monkeypatch.setattr("slip_env.population.train_runners", lambda n, start, population: [])
    real_fit = D.fit
    monkeypatch.setattr(D, "fit", lambda *a, **k: (real_fit(*a, **k)[0], float("nan")))
    with pytest.raises(ValueError, match="round 1: the fit diverged"):
        distill(d, rounds=1, runners=2, epochs=1, strides=2, log=lambda line: None)
    assert not (d / "distilled" / "round_1" / "policy.npz").exists()


def test_the_distilled_bases_meet_where_the_policys_rollout_misses():
    """Adult test runner 114 from its init_noise-1 start (seed 114, as in the benchmark): the
    adult generalist's rollout alone runs the 60 s but misses the target; with its two distilled
    rounds as more bases the run meets it, and its look-ahead costs three times the strides."""
    from slip_env.population import draw_runner

    pol = GeneralistPolicy(ADULT_DIR)
    p = draw_runner("test", 114, population="adult").participant
    one = make_filter(pol, "rollout", 16)
    (alone,) = run_generalist(pol, [p], seed=114, init_noise=1.0, lookahead=one)
    assert alone.n_falls == 0 and not met_in_run(alone)
    more = make_filter(pol, "rollout", 16, tuple(rollout_bases(pol)))
    (run,) = run_generalist(pol, [p], seed=114, init_noise=1.0, lookahead=more)
    assert run.n_falls == 0 and met_in_run(run)
    steps = run.episodes[0].steps
    assert 27 * 16 * (steps - 16) < more.strides_simulated[0] <= 27 * 16 * steps
