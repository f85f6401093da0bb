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


def rollout_bases(policy: Any) -> list[Any]:
    """The distilled rounds of ``policy`` (a :class:`agents.generalist.GeneralistPolicy`), in
    order: ``round_1``, ``round_2``, ... of its directory, up to the first one missing; [] for any
    other policy or a directory without them."""
    from .generalist import GeneralistPolicy

    path = getattr(policy, "path", None)
    if not isinstance(policy, GeneralistPolicy) or path is None:
        return []
    out = []
    for r in range(1, MAX_ROUNDS + 1):
        d = round_dir(path, r)
        if not (d / "policy.npz").exists():
            break
        out.append(GeneralistPolicy(d))
    return out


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
    from slip_env.files import json_text, read_input_json, write_together
    from slip_env.population import train_runners

    from .generalist import POLICY_JSON_MAX_BYTES, GeneralistPolicy
    from .ppo.checkpoint import npz_bytes

    if log is None:
        def log(line: str) -> None:
            print(line, flush=True)
    settings = {"runners": runners, "epochs": epochs, "strides": strides, "seed": seed}
    base = GeneralistPolicy(policy_dir)
    done: list[Path] = []
    pool: list[Any] | None = None
    for r in range(1, rounds + 1):
        out = round_dir(policy_dir, r)
        if (out / "policy.npz").exists():
            doc = read_input_json(out / "policy.json", "--policy", POLICY_JSON_MAX_BYTES)
            got = doc.get("distilled") if isinstance(doc, dict) else None
            got = got if isinstance(got, dict) else {}
            if {k: got.get(k) for k in settings} != settings or got.get("round") != r:
                raise ValueError(f"--policy: {str(out)!r} was distilled with other settings "
                                 f"({ {k: got.get(k) for k in settings} }); remove it or give those")
            log(f"round {r}: kept ({out})")
            base = GeneralistPolicy(out)
            done.append(out)
            continue
        t0 = time.perf_counter()
        if pool is None:
            pool = train_runners(runners, start=0, population=base.population)
        obs, act, met = collect(base, pool, seed, strides)
        arrays, mse = fit(base, obs, act, epochs=epochs, seed=seed + r)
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

    return run("distill: ", command)


if __name__ == "__main__":
    sys.exit(main())


__all__ = ["ROLLOUT_BASES", "DISTILLED_DIR", "DISTILL_ROUNDS", "DISTILL_RUNNERS", "DISTILL_EPOCHS", "DISTILL_LR", "DISTILL_BATCH",
           "MAX_ROUNDS", "round_dir", "rollout_bases", "collect", "fit", "distill", "Args", "main"]
