"""Rollout distillation: policies fitted to the rollout look-ahead's choices, to serve it as more bases.

    python -m agents.distill --policy agents/models/generalist_adult            # 2 rounds, ~4 minutes
    python -m agents.distill --policy logs/ppo/SlipRun-v1-adult_1/policy --rounds 1

The rollout look-ahead (:class:`agents.lookahead.RolloutFilter`) improves a policy by one step of
simulation. Its choices are therefore a better policy than the one it looks ahead with, and a
network can be fitted to them: approximate policy iteration (Bertsekas, "Rollout, Policy Iteration,
and Distributed Reinforcement Learning", 2020, ch. 5), the rollout's choices serving as the
teacher's actions. Round r:

1. runs the rollout look-ahead of round r - 1's policy (round 0: the given policy) on
   ``runners`` training runners of the policy's population (training indices 0 .. runners - 1,
   init_noise 1, row i seeded with ``seed + i``), and records each step's observation and the
   action it ran;
2. fits a copy of round r - 1's network to those actions (mean squared error of the clipped
   action, Adam, ``epochs`` passes in batches of 256, torch on one thread, seeded);
3. writes ``<policy>/distilled/round_<r>/policy.npz`` and ``policy.json`` (the record of the
   given policy with a ``distilled`` entry: the round, its settings, the samples and the fit's
   error), together.

A finished round is kept: a run that is interrupted and run again starts at the first round that
is not written, and gives what an uninterrupted run gives.

A distilled policy alone runs worse than the policy it came from (on held-out adult runners it met
fewer, docs/TUNING.md "Distilled bases"): it is made to serve the look-ahead. ``python -m agents.tune``
looks ahead with the policy and every distilled round in its directory, each continued by itself,
and runs the first action whose look-ahead costs least (``--rollout-bases``, :func:`rollout_bases`).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from slip_env.cli.args import add_flags, check_settings, flag_of, from_flags, setting
from slip_env.cli.common import Parser, run

DISTILLED_DIR = "distilled"
"""The folder of a policy directory that holds its distilled rounds (``round_1``, ``round_2``, ...)."""

DISTILL_ROUNDS = 2
"""Rounds of ``python -m agents.distill`` (the shipped adult generalist's two)."""

DISTILL_RUNNERS = 300
"""Training runners whose rollout runs each round fits (about 44,000 steps)."""

DISTILL_EPOCHS = 20
"""Passes over a round's samples."""

DISTILL_LR = 3e-4
"""Adam's step size (SB3's PPO default)."""

DISTILL_BATCH = 256
"""Samples per gradient step."""

MAX_ROUNDS = 8
"""Most rounds accepted."""

ROLLOUT_BASES = ("distilled", "none")
"""``python -m agents.tune --rollout-bases``: the policy's distilled rounds as more bases of the
rollout look-ahead (the default), or none (the policy alone, as before they existed)."""


def round_dir(policy_dir: str | Path, r: int) -> Path:
    """Where round ``r`` of the policy in ``policy_dir`` is written."""
    return Path(policy_dir) / DISTILLED_DIR / f"round_{r}"


ROUND_SETTINGS = ("runners", "epochs", "strides", "seed")
"""The settings a round's record keeps (its ``distilled`` entry), checked when the round is kept."""


def _present(d: Path) -> bool:
    """Is a round written at ``d`` (or something else in its place)? An empty directory is not:
    a round's two files are written together, and a failed write leaves at most the directory."""
    if not d.is_dir() or d.is_symlink():
        return d.exists() or d.is_symlink()
    return any(True for _ in d.iterdir())


def round_count(policy_dir: str | Path) -> int:
    """How many distilled rounds the policy in ``policy_dir`` has: round_1 .. round_k present, and
    none after a missing one. ValueError (one line, naming the directory) for a ``distilled``
    that is not a directory, or a round present after a missing one (each round is fitted from
    the one before it, so a later round without its predecessors is not this policy's)."""
    root = Path(policy_dir) / DISTILLED_DIR
    if not root.exists() and not root.is_symlink():
        return 0
    if root.is_symlink() or not root.is_dir():
        raise ValueError(f"--policy: {str(root)!r} is not a directory (it holds a policy's distilled rounds)")
    k = 0
    while k < MAX_ROUNDS and _present(round_dir(policy_dir, k + 1)):
        k += 1
    later = [r for r in range(k + 2, MAX_ROUNDS + 1) if _present(round_dir(policy_dir, r))]
    if later:
        raise ValueError(f"--policy: {str(round_dir(policy_dir, later[0]))!r} is there without "
                         f"{str(round_dir(policy_dir, k + 1))!r}: a round is fitted from the one before it; "
                         "remove the later rounds")
    return k


def load_round(policy: Any, r: int, settings: dict[str, int] | None = None) -> Any:
    """Round ``r`` of ``policy`` (a :class:`agents.generalist.GeneralistPolicy`), checked: its
    directory holds a generalist policy (policy.npz and policy.json, with their checks) with the
    policy's layers and observation statistics, whose record is the policy's own (its training
    command, config, env settings and validation) with a ``distilled`` entry of round ``r`` whose
    settings are integers (with ``settings``: those).
    ValueError (one line, naming the round's directory) otherwise."""
    from .generalist import GeneralistPolicy

    d = round_dir(policy.path, r)
    if d.is_symlink() or not d.is_dir():
        raise ValueError(f"--policy: {str(d)!r} is not a directory (a distilled round: policy.npz, policy.json)")
    for name in ("policy.npz", "policy.json"):
        if not (d / name).is_file() and not (d / name).is_symlink():
            raise ValueError(f"--policy: {str(d)!r} has no {name} (a round's two files are written together; "
                             "remove the round to make it again)")
    out = GeneralistPolicy(d)
    got = out.record.get("distilled")
    if not isinstance(got, dict):
        raise ValueError(f"--policy: {str(d)!r} is not a distilled round (its policy.json has no 'distilled' object)")
    keys = ("round", *ROUND_SETTINGS)
    bad = [k for k in keys if type(got.get(k)) is not int]
    if bad:
        raise ValueError(f"--policy: {str(d)!r}: its policy.json's distilled.{bad[0]} must be an integer, "
                         f"got {got.get(bad[0])!r}")
    if got["round"] != r:
        raise ValueError(f"--policy: {str(d)!r} holds round {got['round']}, not round {r}")
    own = {k: v for k, v in policy.record.items() if k != "distilled"}
    theirs = {k: v for k, v in out.record.items() if k != "distilled"}
    if theirs != own:
        diff = sorted(k for k in set(own) | set(theirs) if own.get(k) != theirs.get(k))
        raise ValueError(f"--policy: {str(d)!r} is not a round of {str(policy.path)!r} (its policy.json differs "
                         f"from the policy's in {', '.join(diff)})")
    same_net = ([(w.shape, b.shape) for w, b in out.layers] == [(w.shape, b.shape) for w, b in policy.layers]
                and out.layer_names == policy.layer_names)
    same_obs = (np.array_equal(out.obs_mean, policy.obs_mean) and np.array_equal(out.obs_var, policy.obs_var)
                and out.clip_obs == policy.clip_obs and out.epsilon == policy.epsilon)
    if not (same_net and same_obs):
        raise ValueError(f"--policy: {str(d)!r} is not a round of {str(policy.path)!r} (its "
                         f"{'network has other layers' if not same_net else 'observation statistics differ'}: "
                         "a round is a copy of the policy's network, fitted)")
    if settings is not None and {k: got[k] for k in ROUND_SETTINGS} != settings:
        raise ValueError(f"--policy: {str(d)!r} was distilled with other settings "
                         f"({ {k: got[k] for k in ROUND_SETTINGS} }); remove it or give those")
    return out


def rollout_bases(policy: Any) -> list[Any]:
    """The distilled rounds of ``policy`` (a :class:`agents.generalist.GeneralistPolicy`), in
    order: ``round_1``, ``round_2``, ... of its directory (:func:`round_count`), each checked
    (:func:`load_round`); [] for any other policy or a directory without them. A damaged round is
    a one-line ValueError, not left out."""
    from .generalist import GeneralistPolicy

    path = getattr(policy, "path", None)
    if not isinstance(policy, GeneralistPolicy) or path is None:
        return []
    return [load_round(policy, r) for r in range(1, round_count(path) + 1)]


class _Recorder:
    """The rollout filter of a policy that records each live row's observation and the action it
    chose."""

    def __init__(self, model: Any, strides: int):
        from .lookahead import RolloutFilter

        self.filter = RolloutFilter(model, strides)
        self.model = model
        self.obs: list[np.ndarray] = []
        self.act: list[np.ndarray] = []

    def __call__(self, venv: Any, obs: np.ndarray, actions: np.ndarray, done: np.ndarray) -> np.ndarray:
        out = self.filter(venv, obs, actions, done)
        live = ~np.asarray(done)
        self.obs.append(np.asarray(obs)[live].copy())
        self.act.append(np.asarray(out)[live].copy())
        return out


def collect(policy: Any, runners: Sequence[Any], seed: int, strides: int) -> tuple[np.ndarray, np.ndarray, int]:
    """The observations and the rollout look-ahead's actions of one run of ``policy`` on each of
    ``runners`` (init_noise 1), and how many of the runs met their target."""
    from .evaluate import evaluate_runners
    from .generalist import ENV_ID, met_in_run

    rec = _Recorder(policy, strides)
    evs = evaluate_runners(policy, list(runners), seed=seed, init_noise=1.0, env_id=ENV_ID, action_filter=rec,
                           **policy.env_kwargs)
    return np.concatenate(rec.obs), np.concatenate(rec.act), sum(met_in_run(e) for e in evs)


def fit(policy: Any, obs: np.ndarray, act: np.ndarray, *, epochs: int, seed: int) -> tuple[dict[str, np.ndarray], float]:
    """The arrays of ``policy.npz`` for a copy of ``policy``'s actor fitted to ``act`` on ``obs``
    (its observation statistics kept), and the fit's final mean squared error."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        x = torch.tensor(policy.normalize(np.asarray(obs, dtype=np.float64)), dtype=torch.float32)
        y = torch.tensor(np.asarray(act), dtype=torch.float32)
        params = [(torch.tensor(w, dtype=torch.float32, requires_grad=True),
                   torch.tensor(b, dtype=torch.float32, requires_grad=True)) for w, b in policy.layers]

        def actor(v: Any) -> Any:
            for w, b in params[:-1]:
                v = torch.tanh(v @ w.T + b)
            w, b = params[-1]
            return torch.clamp(v @ w.T + b, -1.0, 1.0)

        opt = torch.optim.Adam([t for pair in params for t in pair], lr=DISTILL_LR)
        gen = torch.Generator().manual_seed(seed)
        for _ in range(epochs):
            perm = torch.randperm(len(x), generator=gen)
            for i in range(0, len(x), DISTILL_BATCH):
                b = perm[i:i + DISTILL_BATCH]
                loss = ((actor(x[b]) - y[b]) ** 2).mean()
                opt.zero_grad()
                loss.backward()
                opt.step()
        with torch.no_grad():
            mse = float(((actor(x) - y) ** 2).mean())
    finally:
        torch.set_num_threads(threads)
    arrays: dict[str, np.ndarray] = {}
    names = list(policy.layer_names)
    arrays["layers"] = np.array(names)
    for name, (w, b) in zip(names, params):
        arrays[f"{name}.weight"] = w.detach().numpy().astype(np.float32)
        arrays[f"{name}.bias"] = b.detach().numpy().astype(np.float32)
    arrays["obs_mean"], arrays["obs_var"] = policy.obs_mean.copy(), policy.obs_var.copy()
    arrays["clip_obs"], arrays["epsilon"] = np.asarray(policy.clip_obs), np.asarray(policy.epsilon)
    return arrays, mse


@dataclass
class Args:
    """The distillation's settings: the command line (one flag each) and its defaults."""

    policy: str = setting("", "the generalist directory (policy.npz, policy.json) to distil; its rounds go to "
                              "<policy>/distilled/round_<r>/", metavar="DIR")
    rounds: int = setting(DISTILL_ROUNDS, "rounds of distillation", low=1, high=MAX_ROUNDS)
    runners: int = setting(DISTILL_RUNNERS, "training runners whose rollout runs each round fits", low=1, high=10_000)
    epochs: int = setting(DISTILL_EPOCHS, "passes over a round's samples", low=1, high=1000)
    strides: int = setting(16, "the rollout look-ahead's strides", low=1, high=100)
    seed: int = setting(0, "seed of the runs (row i: seed + i) and of the fit (seed + round)", low=0, high=2**31 - 1)

    def __post_init__(self) -> None:
        check_settings(self, label=flag_of)


def distill(policy_dir: str | Path, *, rounds: int = DISTILL_ROUNDS, runners: int = DISTILL_RUNNERS,
            epochs: int = DISTILL_EPOCHS, strides: int = 16, seed: int = 0,
            log: Any = None) -> list[Path]:
    """Rounds 1 .. ``rounds`` of the policy in ``policy_dir`` (module docstring); the rounds'
    directories. Rounds already written are kept (and must have been made with these settings)."""
    from slip_env.files import json_text, writable_error, write_together
    from slip_env.population import train_runners

    from .generalist import GeneralistPolicy
    from .ppo.checkpoint import npz_bytes

    if log is None:
        def log(line: str) -> None:
            print(line, flush=True)
    settings = {"runners": runners, "epochs": epochs, "strides": strides, "seed": seed}
    policy = GeneralistPolicy(policy_dir)
    # every round already written, checked before any work (a bad one is refused, not redone)
    kept = [load_round(policy, r, settings) for r in range(1, min(round_count(policy_dir), rounds) + 1)]
    for r in range(len(kept) + 1, rounds + 1):  # and where the others go
        out = round_dir(policy_dir, r)
        bad = out.is_symlink() or (out.exists() and not out.is_dir())  # (an empty directory is fine)
        reason = "it is not a directory" if bad else writable_error(out / "policy.npz")
        if reason is not None:
            raise ValueError(f"cannot write round {r} to {str(out)!r}: {reason}")
    base = policy
    done: list[Path] = []
    pool: list[Any] | None = None
    for r in range(1, rounds + 1):
        out = round_dir(policy_dir, r)
        if r <= len(kept):
            log(f"round {r}: kept ({out})")
            base = kept[r - 1]
            done.append(out)
            continue
        t0 = time.perf_counter()
        if pool is None:
            pool = train_runners(runners, start=0, population=base.population)
        obs, act, met = collect(base, pool, seed, strides)
        arrays, mse = fit(base, obs, act, epochs=epochs, seed=seed + r)
        if not (np.isfinite(mse) and all(np.all(np.isfinite(a)) for a in arrays.values() if a.dtype.kind == "f")):
            raise ValueError(f"round {r}: the fit diverged (fit error {mse}); nothing is written for it")
        record = dict(base.record)
        record["distilled"] = {"round": r, **settings, "samples": int(len(obs)), "teacher_met": int(met),
                               "mse": mse, "wall_s": round(time.perf_counter() - t0, 1)}
        out.mkdir(parents=True, exist_ok=True)
        write_together([(out / "policy.npz", npz_bytes(arrays)), (out / "policy.json", json_text(record))])
        log(f"round {r}: {len(obs):,} samples of {len(pool)} runners (the look-ahead met {met}), "
            f"fit error {mse:.4f}, {time.perf_counter() - t0:.0f} s -> {out}")
        base = GeneralistPolicy(out)
        done.append(out)
    return done


def main(argv: Sequence[str] | None = None) -> int:
    def command() -> int:
        ap = Parser(prog="python -m agents.distill", description=__doc__.split("\n\n")[0] if __doc__ else None)
        add_flags(ap, Args)
        a = from_flags(Args, ap.parse_args(argv))
        if not a.policy:
            raise ValueError("--policy: give the generalist directory to distil")
        from .generalist import GeneralistPolicy

        GeneralistPolicy(a.policy)  # (checked before any work)
        distill(a.policy, rounds=a.rounds, runners=a.runners, epochs=a.epochs, strides=a.strides, seed=a.seed)
        return 0

    return run("python -m agents.distill: ", command)


if __name__ == "__main__":
    sys.exit(main())


__all__ = ["ROLLOUT_BASES", "DISTILLED_DIR", "DISTILL_ROUNDS", "DISTILL_RUNNERS", "DISTILL_EPOCHS", "DISTILL_LR", "DISTILL_BATCH",
           "MAX_ROUNDS", "ROUND_SETTINGS", "round_dir", "round_count", "load_round", "rollout_bases", "collect", "fit", "distill", "Args", "main"]
