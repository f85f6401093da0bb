"""Throughput of SlipRun-v0 and -v1, side by side in one run: single env, vector env, PPO vs a null env.

    python -m benchmarks.bench_env                  # a few minutes
    python -m benchmarks.bench_env --json bench_env.json --repeats 5

Measured (each ``repeats`` times; the medians are printed and written):

* ``single_env_steps_per_s``: ``SlipRunEnv.step`` (no Gymnasium wrappers), constant Table 4 action.
* ``vector_env_steps_per_s``: ``SlipRunVectorEnv`` for N = 1, 16, 256, 1024 on ONE numba thread,
  rows cycling P1-P4 with their Table 4 actions; counts stepped rows (autoreset steps excluded).
  For reference the bare kernel (``kernel.step_batch_serial`` on the same rows) is printed too.
* ``ppo_steps_per_s_sliprun`` / ``ppo_steps_per_s_null``: SB3 PPO("MlpPolicy") with SB3's default
  hyperparameters on 8 envs (``SlipRunSB3VecEnv``) and on a null VecEnv with identical spaces
  that does no work; ``ppo_ratio`` = SlipRun / null, the median over repeats of each repeat's back-to-back ratio (target >= 0.85). Torch uses one thread;
  the two are run alternately to share the machine's load changes.
* ``ppo_v1_*``: the same for SlipRun-v1 (``SlipRunSB3VecEnv(env_id="SlipRun-v1")`` against a null
  env with v1's 19 observations), once with SB3's defaults and once with the hyperparameters of
  agents/hyperparams/ppo.yml's SlipRun-v1 entry (what train.py runs: shorter rollouts, so the env
  is a larger share of the time).

Targets: ppo_ratio >= 0.85 and vector env >= 150 000 steps/s at N >= 256 on one core;
and PPO on SlipRun-v1 >= 0.9 of its speed on the null env.
The machine is shared: numbers are noisy, the 1-minute load average is printed alongside.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from dataclasses import asdict, dataclass
from typing import Any, Callable

import numpy as np


@dataclass
class Settings:
    repeats: int = 3
    single_seconds: float = 1.5
    vector_seconds: float = 1.5
    vector_sizes: tuple[int, ...] = (1, 16, 256, 1024)
    ppo_envs: int = 8
    ppo_rollouts: int = 2  # total_timesteps = ppo_rollouts * n_steps * ppo_envs
    ppo_n_steps: int = 2048  # SB3 default
    torch_threads: int = 1
    json: str | None = None


def table4_actions(names: list[str]) -> np.ndarray:
    from agents.baseline import TacticsPolicy

    return np.stack([TacticsPolicy.table4(n).action for n in names]).astype(np.float32)


def timed(fn: Callable[[], int], seconds: float) -> float:
    """Calls fn (returning steps done) until ``seconds`` have passed; steps per second."""
    steps, t0 = 0, time.perf_counter()
    while True:
        steps += fn()
        dt = time.perf_counter() - t0
        if dt >= seconds:
            return steps / dt


def bench_single(cfg: Settings) -> float:
    from slip_env.env import SlipRunEnv

    env = SlipRunEnv("P1")
    a = table4_actions(["P1"])[0]
    env.reset(seed=0)

    def chunk() -> int:
        for _ in range(200):
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
        return 200

    chunk()
    return timed(chunk, cfg.single_seconds)


def bench_vector(n: int, cfg: Settings) -> tuple[float, float]:
    """(vector env steps/s, bare kernel steps/s) for N = n."""
    import slip_env.model.kernel as K
    from slip_env.env import SlipRunVectorEnv

    names = [("P1", "P2", "P3", "P4")[i % 4] for i in range(n)]
    venv = SlipRunVectorEnv(n, participant=names)
    venv.reset(seed=0)
    acts = table4_actions(names)
    calls = max(1, 4096 // n)

    def chunk() -> int:
        done = 0
        for _ in range(calls):
            done += int(venv.step_arrays(acts)[2].sum())
        return done

    chunk()
    env_rate = timed(chunk, cfg.vector_seconds)
    params, states = venv.kernel_params, venv.kernel_states
    start = states.copy()
    recs = np.zeros((n, K.NR))
    active = np.ones(n, dtype=np.bool_)

    def kchunk() -> int:
        for _ in range(calls):
            K.step_batch_serial(params, states, recs, active)
            ended = states[:, K.S_T] >= params[:, K.P_DUR]
            states[ended] = start[ended]
        return calls * n

    kchunk()
    return env_rate, timed(kchunk, cfg.vector_seconds)


def make_null_vec_env(n: int, version: int = 0) -> Any:
    """SB3 VecEnv with SlipRun-v<version>'s spaces that does no work (zeros, episodes of 164 steps)."""
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv

    from slip_env.env import action_space_for, observation_space

    class NullVecEnv(VecEnv):
        def __init__(self) -> None:
            self.render_mode = None
            super().__init__(n, observation_space(version), action_space_for(True))
            self.dim = observation_space(version).shape[0]
            self.t = 0

        def reset(self) -> np.ndarray:
            self.t = 0
            return np.zeros((n, self.dim), dtype=np.float32)

        def step_async(self, actions: np.ndarray) -> None:
            pass

        def step_wait(self) -> Any:
            self.t += 1
            done = self.t % 164 == 0
            infos = [{"TimeLimit.truncated": done, **({"terminal_observation": np.zeros(self.dim, np.float32)} if done
                                                    else {})} for _ in range(n)]
            return (np.zeros((n, self.dim), dtype=np.float32), np.zeros(n, dtype=np.float32),
                    np.full(n, done), infos)

        def close(self) -> None:
            pass

        def get_attr(self, name: str, indices: Any = None) -> list[Any]:
            return [getattr(self, name)] * n

        def set_attr(self, name: str, value: Any, indices: Any = None) -> None:
            setattr(self, name, value)

        def env_method(self, name: str, *args: Any, indices: Any = None, **kw: Any) -> list[Any]:
            return [None] * n

        def env_is_wrapped(self, wrapper_class: Any, indices: Any = None) -> list[bool]:
            return [False] * n

    return NullVecEnv()


def bench_ppo(venv: Any, cfg: Settings, yaml_entry: str | None = None) -> float:
    """PPO steps/s on ``venv``: SB3's defaults (with ``ppo_n_steps``), or a yaml entry's hyperparameters."""
    from stable_baselines3 import PPO

    if yaml_entry is None:
        model = PPO("MlpPolicy", venv, n_steps=cfg.ppo_n_steps, seed=0, device="cpu", verbose=0)
        n_steps = cfg.ppo_n_steps
    else:
        from stable_baselines3.common.vec_env import VecNormalize

        from agents.ppo.hyperparams import load_hyperparams, normalize_arguments, ppo_arguments

        entry = load_hyperparams()[yaml_entry]
        hp = ppo_arguments(entry)
        venv = VecNormalize(venv, **normalize_arguments(entry))  # as train.py and RL Zoo wrap it
        model = PPO(entry["policy"], venv, seed=0, device="cpu", verbose=0, **hp)
        n_steps = hp["n_steps"] * 4  # as many samples per rollout as SB3's defaults' 2048
    total = cfg.ppo_rollouts * n_steps * venv.num_envs
    t0 = time.perf_counter()
    model.learn(total_timesteps=total)
    return model.num_timesteps / (time.perf_counter() - t0)


def median(xs: list[float]) -> float:
    return float(statistics.median(xs))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", default=None, help="write the medians to this JSON file")
    ap.add_argument("--repeats", type=int, default=Settings.repeats)
    ap.add_argument("--ppo-rollouts", type=int, default=Settings.ppo_rollouts)
    args = ap.parse_args(argv)
    if args.repeats < 1 or args.ppo_rollouts < 1:
        print("error: --repeats and --ppo-rollouts must be >= 1", file=sys.stderr)
        return 2
    cfg = Settings(repeats=args.repeats, ppo_rollouts=args.ppo_rollouts, json=args.json)

    import numba
    import torch

    numba.set_num_threads(1)
    torch.set_num_threads(cfg.torch_threads)
    from agents.vec_env import SlipRunSB3VecEnv

    print(f"settings: {asdict(cfg)}; load average at start {os.getloadavg()[0]:.2f}", flush=True)
    single, vec, kern = [], {n: [] for n in cfg.vector_sizes}, {n: [] for n in cfg.vector_sizes}
    ppo_slip, ppo_null = [], []
    v1 = {k: [] for k in ("defaults_sliprun", "defaults_null", "yaml_sliprun", "yaml_null")}
    for r in range(cfg.repeats):
        single.append(bench_single(cfg))
        for n in cfg.vector_sizes:
            e, k = bench_vector(n, cfg)
            vec[n].append(e)
            kern[n].append(k)
        ppo_slip.append(bench_ppo(SlipRunSB3VecEnv(cfg.ppo_envs, participant="P1"), cfg))
        ppo_null.append(bench_ppo(make_null_vec_env(cfg.ppo_envs), cfg))
        for kind, entry in (("defaults", None), ("yaml", "SlipRun-v1")):
            v1[f"{kind}_sliprun"].append(bench_ppo(SlipRunSB3VecEnv(cfg.ppo_envs, env_id="SlipRun-v1", participant="P1"),
                                                   cfg, entry))
            v1[f"{kind}_null"].append(bench_ppo(make_null_vec_env(cfg.ppo_envs, version=1), cfg, entry))
        print(f"repeat {r + 1}/{cfg.repeats}: single {single[-1]:,.0f}/s; vector "
              + ", ".join(f"N={n} {vec[n][-1]:,.0f}/s (kernel {kern[n][-1]:,.0f}/s)" for n in cfg.vector_sizes)
              + f"; PPO SlipRun {ppo_slip[-1]:,.0f}/s, null {ppo_null[-1]:,.0f}/s; v1 defaults "
              f"{v1['defaults_sliprun'][-1]:,.0f}/{v1['defaults_null'][-1]:,.0f}, v1 yaml "
              f"{v1['yaml_sliprun'][-1]:,.0f}/{v1['yaml_null'][-1]:,.0f}; "
              f"load {os.getloadavg()[0]:.2f}", flush=True)
    out = {
        "single_env_steps_per_s": median(single),
        "vector_env_steps_per_s": {str(n): median(v) for n, v in vec.items()},
        "ppo_steps_per_s_sliprun": median(ppo_slip),
        "ppo_steps_per_s_null": median(ppo_null),
        # each repeat measures SlipRun and the null env back to back: the median of those paired
        # ratios (the machine's load changes between repeats, so medians of each side would mix them)
        "ppo_ratio": median([a / b for a, b in zip(ppo_slip, ppo_null)]),
        **{f"ppo_v1_{k}_steps_per_s": median(v) for k, v in v1.items()},
        "ppo_v1_defaults_ratio": median([a / b for a, b in zip(v1["defaults_sliprun"], v1["defaults_null"])]),
        "ppo_v1_yaml_ratio": median([a / b for a, b in zip(v1["yaml_sliprun"], v1["yaml_null"])]),
    }
    print("\nmedians over", cfg.repeats, "repeats (steps/s):")
    print(f"  single env                 {out['single_env_steps_per_s']:>12,.0f}")
    for n in cfg.vector_sizes:
        flag = "" if n < 256 else ("  (target >= 150,000: met)" if median(vec[n]) >= 150_000
                                   else "  (target >= 150,000: NOT met)")
        print(f"  vector env N={n:<5}         {median(vec[n]):>12,.0f}   bare kernel {median(kern[n]):>12,.0f}"
              f"   env/kernel {median(vec[n]) / median(kern[n]):.2f}{flag}")
    print(f"  PPO SlipRun (8 envs)       {out['ppo_steps_per_s_sliprun']:>12,.0f}")
    print(f"  PPO null env (8 envs)      {out['ppo_steps_per_s_null']:>12,.0f}")
    met = "met" if out["ppo_ratio"] >= 0.85 else "NOT met"
    print(f"  PPO ratio SlipRun/null     {out['ppo_ratio']:>12.3f}   (target >= 0.85: {met})")
    for kind, label in (("defaults", "SB3 defaults"), ("yaml", "ppo.yml SlipRun-v1")):
        ratio = out[f"ppo_v1_{kind}_ratio"]
        print(f"  PPO SlipRun-v1, {label:18s} {out[f'ppo_v1_{kind}_sliprun_steps_per_s']:>10,.0f}   null "
              f"{out[f'ppo_v1_{kind}_null_steps_per_s']:>10,.0f}   ratio {ratio:.3f}   "
              f"(target >= 0.9: {'met' if ratio >= 0.9 else 'NOT met'})")
    print(f"load average at end {os.getloadavg()[0]:.2f} (2 shared cores: numbers are noisy)")
    if cfg.json:
        from slip_env.files import atomic_write_json

        atomic_write_json(cfg.json, out)  # (valid JSON: a non-finite number is written as null)
        print("wrote", cfg.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
