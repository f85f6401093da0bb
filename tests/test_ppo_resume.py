"""PPO checkpoints (agents.ppo.checkpoint): a phase interrupted at any moment (an exception after a
checkpoint or inside a rollout, SIGINT, kill -9) and resumed gives bit for bit what the
uninterrupted phase gives, for both of train.py's phases; a resume executes no pickle; damaged
checkpoint files are one-line errors naming the file, before any work; the env states restore
exactly."""

from __future__ import annotations

import dataclasses
import io
import json
import pickle
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch

from agents import train
from agents.ppo import HYPERPARAMS, learn, load_vecnormalize, ppo_phases, run_phase
from agents.ppo.checkpoint import CHECKPOINT_DIR, read_checkpoint
from agents.ppo.hyperparams import apply_overrides

# small phases: a few rollouts each, a checkpoint at most rollout boundaries
SMALL = {"episode": {"n_envs": 4, "n_steps": 2, "batch_size": 8}, "step": {"n_envs": 4, "n_steps": 64}}
HPS = apply_overrides(HYPERPARAMS, SMALL)
BUDGET = {"episode": 8000, "step": 3000}
EVAL_FREQ = 800
ROW = {"episode": "ppo_episode", "step": "ppo_step"}
SEED = 1


def phase_of(decision: str, run_dir: Path):
    return ppo_phases("P3", run_dir, seed=SEED, timesteps=BUDGET[decision], decision=decision, eval_freq=EVAL_FREQ,
                      progress=False, hyperparams=HPS)[ROW[decision]]


def without_wall(rows):
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


def policy_tensors(phase_dir: Path) -> dict[str, torch.Tensor]:
    """The last checkpoint's policy and optimiser tensors (read without pickle)."""
    ck = read_checkpoint(phase_dir)
    assert ck is not None
    out = {f"policy.{k}": v for k, v in ck.tensors["policy"].items()}
    for i, st in ck.tensors["optimizer"]["state"].items():
        out.update({f"adam.{i}.{k}": v for k, v in st.items()})
    return out


def best_weights(phase_dir: Path) -> dict[str, torch.Tensor]:
    """best_model.zip's policy weights (SB3 stores them as a torch file inside the zip)."""
    with zipfile.ZipFile(phase_dir / "best_model.zip") as z:
        return torch.load(io.BytesIO(z.read("policy.pth")), weights_only=True)


def assert_same_phase(a: Path, b: Path, ra, rb) -> None:
    """Bit for bit: the curve, the best row, the cost, the weights (last and best), Adam's state,
    the normaliser."""
    ja, jb = (json.loads((d / "evaluations.json").read_text()) for d in (a, b))
    assert without_wall(ja) == without_wall(jb) and len(ja) >= 3
    assert without_wall([ra.final]) == without_wall([rb.final])
    assert (ra.training_steps, ra.evaluation_steps, ra.strides_simulated) == \
           (rb.training_steps, rb.evaluation_steps, rb.strides_simulated)
    for get in (policy_tensors, best_weights):
        ta, tb = get(a), get(b)
        assert ta.keys() == tb.keys()
        for k in ta:
            assert torch.equal(ta[k], tb[k]), k
    na, nb = (np.load(d / "vecnormalize.npz") for d in (a, b))
    assert na.files == nb.files and all(np.array_equal(na[k], nb[k]) for k in na.files)
    pa, pb = (json.loads((d / "progress.json").read_text()) for d in (a, b))
    assert pa["done"] and pb["done"] and pa["env_steps"] == pb["env_steps"]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """Each phase run once without interruption."""
    root = tmp_path_factory.mktemp("uninterrupted")
    return {d: (phase_of(d, root).out_dir, run_phase(phase_of(d, root))) for d in ("episode", "step")}


def test_a_phase_scores_with_its_own_evaluation(reference, tmp_path):
    """``Phase.evaluation`` (how the generalist scores on its validation set) replaces the default
    evaluation at every point of the curve; the training is the same (the default's scores, marked)."""
    calls = []

    def evaluation(policy, hp):
        calls.append(1)
        return {**learn.evaluate_phase(policy, "P3", "episode", hp=hp), "own": True}

    res = run_phase(dataclasses.replace(phase_of("episode", tmp_path), evaluation=evaluation))
    assert len(calls) == len(res.curve) >= 2 and all(r["own"] for r in res.curve)
    unmarked = [{k: v for k, v in r.items() if k != "own"} for r in res.curve]
    assert without_wall(unmarked) == without_wall(reference["episode"][1].curve)


def test_the_generalist_phase_scores_on_its_validation_set(tmp_path):
    from agents.generalist import generalist_phase, validation_row

    assert generalist_phase(tmp_path).evaluation is validation_row


class Stop(KeyboardInterrupt):
    """What Ctrl-C raises, raised by the test at a chosen point."""


@pytest.mark.parametrize("decision", ["episode", "step"])
@pytest.mark.parametrize("where", ["after_checkpoint", "mid_rollout"])
def test_interrupted_then_resumed_phase_equals_uninterrupted(decision, where, reference, tmp_path, monkeypatch):
    """Stopped right after its 2nd checkpoint, or inside the evaluation that follows its first
    checkpoint (mid-rollout: work after the checkpoint is lost and redone), then resumed."""
    phase = phase_of(decision, tmp_path)
    calls = {"checkpoints": 0}
    real_save, real_eval = learn.save_checkpoint, learn.evaluate_phase

    def save(*args, **kw):
        real_save(*args, **kw)
        calls["checkpoints"] += 1
        if where == "after_checkpoint" and calls["checkpoints"] == 2:
            raise Stop

    def evaluate(*args, **kw):
        if where == "mid_rollout" and calls["checkpoints"] >= 1:
            raise Stop
        return real_eval(*args, **kw)

    monkeypatch.setattr(learn, "save_checkpoint", save)
    monkeypatch.setattr(learn, "evaluate_phase", evaluate)
    with pytest.raises(Stop):
        run_phase(phase)
    progress = json.loads((phase.out_dir / "progress.json").read_text())
    assert not progress["done"] and progress["env_steps"] > 0  # stopped mid-phase, from a checkpoint
    rows_at_stop = len(read_checkpoint(phase.out_dir).monitor["curve"])
    monkeypatch.setattr(learn, "save_checkpoint", real_save)
    monkeypatch.setattr(learn, "evaluate_phase", real_eval)
    torch.set_num_threads(2)
    try:
        res = run_phase(phase)
        assert torch.get_num_threads() == 1  # run_phase sets PyTorch's threads explicitly
    finally:
        torch.set_num_threads(1)
    ref_dir, ref = reference[decision]
    assert 1 <= rows_at_stop < len(res.curve)  # the resumed run did the rest of the phase
    assert_same_phase(ref_dir, phase.out_dir, ref, res)
    # one generation left, nothing temporary
    assert len(list((phase.out_dir / CHECKPOINT_DIR).iterdir())) == 3
    assert not [p for p in phase.out_dir.rglob(".tmp-*")]


CHILD = """
from pathlib import Path
import tests.test_ppo_resume as t  # python -c in the checkout's root (cwd): its tests and packages come first
from agents.ppo import run_phase
run_phase(t.phase_of({decision!r}, Path({root!r})))
"""


@pytest.mark.parametrize("decision, sig", [("step", signal.SIGKILL), ("episode", signal.SIGINT)])
def test_killed_process_then_resumed_equals_uninterrupted(decision, sig, reference, tmp_path, repo):
    """A real process killed (kill -9, or Ctrl-C) at some moment after its first checkpoint, maybe
    while writing one, then resumed."""
    phase = phase_of(decision, tmp_path)
    code = CHILD.format(decision=decision, root=str(tmp_path))
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=repo, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 180
    progress = phase.out_dir / "progress.json"
    while not progress.is_file():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "no checkpoint appeared"
        time.sleep(0.002)
    time.sleep(0.05)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode != 0, "the phase finished before the signal"
    assert not json.loads(progress.read_text())["done"]
    res = run_phase(phase)
    ref_dir, ref = reference[decision]
    assert_same_phase(ref_dir, phase.out_dir, ref, res)


# --------------------------------------------------------------------------- no pickle on resume
class Payload:
    """Unpickling this creates the file ``marker`` (harmless stand-in for code execution)."""

    def __init__(self, marker: Path):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def interrupted(decision: str, root: Path, monkeypatch, after: int = 1):
    """A phase stopped right after its ``after``-th checkpoint."""
    phase = phase_of(decision, root)
    real = learn.save_checkpoint
    n = {"c": 0}

    def save(*args, **kw):
        real(*args, **kw)
        n["c"] += 1
        if n["c"] == after:
            raise Stop

    monkeypatch.setattr(learn, "save_checkpoint", save)
    with pytest.raises(Stop):
        run_phase(phase)
    monkeypatch.setattr(learn, "save_checkpoint", real)
    return phase


def test_resume_never_unpickles_the_run_directory(reference, tmp_path, monkeypatch):
    """A crafted vecnormalize.pkl and a model.zip whose data member carries a payload: both would
    create a file when loaded by SB3 (shown here), a resume does not, and still equals the
    uninterrupted run."""
    from stable_baselines3 import PPO

    phase = interrupted("step", tmp_path / "run", monkeypatch)
    d = phase.out_dir
    marker = tmp_path / "pwned"
    payload = pickle.dumps(Payload(marker))
    for name in ("vecnormalize.pkl", "best_vecnormalize.pkl"):
        (d / name).write_bytes(payload)
    for name in ("model.zip", "best_model.zip"):
        with zipfile.ZipFile(d / name) as z:
            members = {n: z.read(n) for n in z.namelist()}
        data = json.loads(members["data"])
        import base64

        data["policy_class"][":serialized:"] = base64.b64encode(payload).decode()
        members["data"] = json.dumps(data).encode()
        with zipfile.ZipFile(d / name, "w") as z:
            for n, b in members.items():
                z.writestr(n, b)
    # the payloads are live: SB3's loaders run them
    shutil.copy(d / "model.zip", tmp_path / "probe.zip")
    try:
        PPO.load(tmp_path / "probe.zip", device="cpu")
    except Exception:
        pass
    assert marker.exists()
    marker.unlink()
    with open(d / "vecnormalize.pkl", "rb") as fh:
        pickle.load(fh)
    assert marker.exists()
    marker.unlink()
    # a resume: checks and training read none of them
    learn.check_phase(phase)
    res = run_phase(phase)
    assert not marker.exists()
    ref_dir, ref = reference["step"]
    assert_same_phase(ref_dir, d, ref, res)


@pytest.mark.parametrize("part", [".pt", ".npz"])
def test_pickled_checkpoint_parts_are_refused_not_run(tmp_path, monkeypatch, part):
    """A checkpoint generation file replaced by a pickle payload (with a matching SHA-256 in
    progress.json, as a crafted directory would have) is refused: torch.load(weights_only=True)
    and np.load(allow_pickle=False) do not execute it."""
    import hashlib

    phase = interrupted("step", tmp_path / "run", monkeypatch)
    marker = tmp_path / "pwned"
    prog_path = phase.out_dir / "progress.json"
    prog = json.loads(prog_path.read_text())
    name = next(n for n in prog["checkpoint"]["files"] if n.endswith(part))
    buf = io.BytesIO()
    if part == ".pt":
        torch.save({"policy": Payload(marker), "optimizer": {}, "torch_rng": torch.get_rng_state()}, buf)
    else:
        np.savez(buf, evil=np.array([Payload(marker)], dtype=object))
    (phase.out_dir / CHECKPOINT_DIR / name).write_bytes(buf.getvalue())
    prog["checkpoint"]["files"][name] = hashlib.sha256(buf.getvalue()).hexdigest()
    prog_path.write_text(json.dumps(prog))
    with pytest.raises(ValueError, match="damaged checkpoint file") as e:
        run_phase(phase)
    assert name in str(e.value) and "\n" not in str(e.value)
    assert not marker.exists()


# --------------------------------------------------------------------------- damaged files: train.py
@pytest.fixture(scope="module")
def train_run(tmp_path_factory):
    """A train.py run directory whose ppo_episode phase finished and whose ppo_step phase was
    stopped after its first checkpoint."""
    tmp = tmp_path_factory.mktemp("trainrun")
    overrides = [f"{ph}.{k}:{v}" for ph, kv in SMALL.items() for k, v in kv.items()]
    args = train.parse_args(["--participant", "P3", "--timesteps", "3000", "--eval-freq", str(EVAL_FREQ),
                             "--log-folder", str(tmp / "logs"), "--no-progress", "--hyperparams", *overrides])
    run_dir = train.start_run(args, train.get_participant("P3"))
    mp = pytest.MonkeyPatch()
    real = learn.save_checkpoint

    def save(out_dir, *a, **kw):
        real(out_dir, *a, **kw)
        if out_dir.name == "ppo_step":
            raise Stop

    mp.setattr(learn, "save_checkpoint", save)
    with pytest.raises(Stop):
        learn.train_ppo("P3", run_dir, seed=args.seed, timesteps=args.timesteps, eval_freq=args.eval_freq,
                        progress=False, hyperparams=args.hyperparams)
    mp.undo()
    return run_dir


def _gen_file(run_dir: Path, suffix: str) -> Path:
    return next((run_dir / "ppo_step" / CHECKPOINT_DIR).glob(f"state-*{suffix}"))


DAMAGE = {
    "model.zip": lambda r: r / "ppo_step" / "model.zip",
    "vecnormalize.pkl": lambda r: r / "ppo_step" / "vecnormalize.pkl",
    "vecnormalize.npz": lambda r: r / "ppo_step" / "vecnormalize.npz",
    "best_model.zip": lambda r: r / "ppo_step" / "best_model.zip",
    "state.pt": lambda r: _gen_file(r, ".pt"),
    "state.npz": lambda r: _gen_file(r, ".npz"),
    "state.json": lambda r: _gen_file(r, ".json"),
    "progress.json": lambda r: r / "ppo_step" / "progress.json",
    "finished phase model.zip": lambda r: r / "ppo_episode" / "model.zip",
}


def _snapshot(run_dir: Path) -> dict[str, tuple[int, int]]:
    return {str(p): (p.stat().st_size, p.stat().st_mtime_ns) for p in run_dir.rglob("*") if p.is_file()}


@pytest.mark.parametrize("what, how", [(w, h) for w in DAMAGE for h in ("truncated", "missing")
                                       if (w, h) != ("progress.json", "missing")])  # (that one starts over)
def test_damaged_checkpoint_file_is_one_line_exit_2_before_any_work(train_run, tmp_path, what, how, capsys):
    run_dir = tmp_path / "run"
    shutil.copytree(train_run, run_dir)
    path = DAMAGE[what](run_dir)
    if how == "truncated":
        data = path.read_bytes()
        path.write_bytes(data[: len(data) // 2])
    else:
        path.unlink()
    before = _snapshot(run_dir)
    with pytest.raises(SystemExit) as e:
        train.parse_args(["--resume", str(run_dir), "--no-progress"])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("train.py: error:"), err
    assert str(path) in err, err
    assert _snapshot(run_dir) == before  # nothing written, nothing removed


def test_progress_json_missing_means_start_over(train_run, tmp_path):
    """What a process killed before its first checkpoint leaves: the phase starts over (no error)."""
    run_dir = tmp_path / "run"
    shutil.copytree(train_run, run_dir)
    (run_dir / "ppo_step" / "progress.json").unlink()
    assert train.parse_args(["--resume", str(run_dir), "--no-progress"]).resume == str(run_dir)


def test_damaged_model_zip_from_the_shell(train_run, tmp_path, repo):
    run_dir = tmp_path / "run"
    shutil.copytree(train_run, run_dir)
    z = run_dir / "ppo_step" / "model.zip"
    z.write_bytes(z.read_bytes()[:100])
    r = subprocess.run([sys.executable, str(repo / "train.py"), "--resume", str(run_dir), "--no-progress"],
                       capture_output=True, text=True, cwd=repo, timeout=300)
    assert r.returncode == 2 and r.stdout == "", r.stdout
    assert len(r.stderr.strip().splitlines()) == 1 and str(z) in r.stderr, r.stderr
    assert not (run_dir / "rows").exists()  # no row was computed


def test_intact_run_resumes_and_the_npz_statistics_equal_the_pickled_ones(train_run, tmp_path):
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from slip_env.env import SlipRunV1Env

    run_dir = tmp_path / "run"
    shutil.copytree(train_run, run_dir)
    args = train.parse_args(["--resume", str(run_dir), "--no-progress"])  # every check passes
    assert args.resume == str(run_dir)
    d = run_dir / "ppo_step"
    venv = lambda: DummyVecEnv([lambda: SlipRunV1Env("P3")])
    a, b = VecNormalize.load(str(d / "vecnormalize.pkl"), venv()), load_vecnormalize(d / "vecnormalize.npz", venv())
    assert a.obs_rms.count == b.obs_rms.count > 1 and (a.norm_obs, a.norm_reward) == (b.norm_obs, b.norm_reward)
    assert np.array_equal(a.obs_rms.mean, b.obs_rms.mean) and np.array_equal(a.obs_rms.var, b.obs_rms.var)
    obs = np.random.default_rng(0).normal(size=(3, 19)).astype(np.float32)
    assert np.array_equal(a.normalize_obs(obs), b.normalize_obs(obs))


# --------------------------------------------------------------------------- env states
def _run(venv, actions):
    out = []
    for a in actions:
        venv.step_async(a)
        obs, rew, done, infos = venv.step_wait()
        out.append((obs.copy(), rew.copy(), done.copy()))
    return out


def test_batched_env_state_restores_exactly_with_random_resets():
    """SlipRunSB3VecEnv with init_noise (every autoreset draws from the row's generator) and a
    short episode, so that resets happen after the snapshot: a fresh env given the state steps on
    exactly as the original."""
    from agents.vec_env import SlipRunSB3VecEnv

    kw = dict(num_envs=3, env_id="SlipRun-v1", participant="P2", init_noise=0.5, duration_s=3.0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(40, 3, 4)).astype(np.float32)
    a = SlipRunSB3VecEnv(**kw)
    a.seed(5)
    a.reset()
    _run(a, actions[:7])
    state = a.get_state()
    state = json.loads(json.dumps(state[0])), {k: v.copy() for k, v in state[1].items()}  # through JSON
    ref = _run(a, actions[7:])
    assert sum(int(d.sum()) for _, _, d in ref) >= 3  # episodes ended (and were reset) after the snapshot
    b = SlipRunSB3VecEnv(**kw)
    b.set_state(state, "test")
    got = _run(b, actions[7:])
    for (o1, r1, d1), (o2, r2, d2) in zip(ref, got):
        assert np.array_equal(o1, o2) and np.array_equal(r1, r2) and np.array_equal(d1, d2)
    with pytest.raises(ValueError, match="source-file"):
        SlipRunSB3VecEnv(**{**kw, "num_envs": 2}).set_state(state, "source-file")


def test_bandit_state_restores_exactly_with_random_resets():
    from stable_baselines3.common.vec_env import DummyVecEnv

    from agents.ppo import EpisodeBandit, env_kwargs_for
    from agents.ppo.checkpoint import set_vec_env_state, vec_env_state
    from slip_env.env import SlipRunEnv

    kw = env_kwargs_for("P3", "episode", {"init_noise": 1.0, "duration_s": 4.0})
    make = lambda: DummyVecEnv([lambda: EpisodeBandit(SlipRunEnv(**kw)) for _ in range(2)])
    actions = np.random.default_rng(1).uniform(-1, 1, size=(6, 2, 4)).astype(np.float32)
    a = make()
    a.seed(3)
    a.reset()
    _run(a, actions[:2])
    state = vec_env_state(a)
    ref = _run(a, actions[2:])
    assert not np.array_equal(ref[0][0], ref[1][0])  # the contexts differ: the resets drew noise
    b = make()
    set_vec_env_state(b, (json.loads(json.dumps(state[0])), state[1]), "test")
    got = _run(b, actions[2:])
    for (o1, r1, _), (o2, r2, _) in zip(ref, got):
        assert np.array_equal(o1, o2) and np.array_equal(r1, r2)


# --------------------------------------------------------------------------- loading without pickle
@pytest.mark.parametrize("decision", ["episode", "step"])
def test_load_policy_reads_no_pickle_and_reproduces_the_best_evaluation(decision, reference, tmp_path):
    """agents.ppo.load_policy on a copy whose pickles are replaced by payloads: the loaded best
    policy evaluates exactly to the curve's best row, and acts as SB3's own loaders (on the
    intact files) do."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from agents.ppo import NormalizedPolicy, evaluate_phase, load_policy
    from slip_env.env import SlipRunEnv, SlipRunV1Env

    ref_dir, ref = reference[decision]
    d = tmp_path / "copy"
    shutil.copytree(ref_dir, d)
    marker = tmp_path / "pwned"
    (d / "best_vecnormalize.pkl").write_bytes(pickle.dumps(Payload(marker)))
    pol = load_policy(d, "P3")
    ev = evaluate_phase(pol, "P3", decision, hp=HPS[decision])
    assert ev == {k: ref.final[k] for k in ev} and ev["steps"] > 0
    assert not marker.exists()
    env = SlipRunV1Env("P3") if decision == "step" else SlipRunEnv("P3", **HPS["episode"]["env_kwargs"])
    sb3 = NormalizedPolicy(PPO.load(ref_dir / "best_model.zip", device="cpu"),
                           VecNormalize.load(str(ref_dir / "best_vecnormalize.pkl"), DummyVecEnv([lambda: env])))
    obs = np.stack([env.reset(seed=s)[0] for s in range(4)])
    assert np.array_equal(pol.predict(obs)[0], sb3.predict(obs)[0])
