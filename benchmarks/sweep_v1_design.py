"""Evidence for SlipRun-v1's control lag (slip_env.env.core.CONTROL_FILTER; docs/TUNING.md, "SlipRun-v1").

    python -m benchmarks.sweep_v1_design          # ~30 s

A fresh PPO policy explores with Gaussian noise around its mean action: SB3's default initial
std is exp(0) = 1, the yaml's SlipRun-v1 entry starts at exp(-1) = 0.37. This prints, for P1-P4,
the share of 60 s episodes that fall (64 episodes each) when the neutral action is perturbed by
such noise every step, on one action component or on all four, for control_filter 1 (each action
applied at once, as in SlipRun-v0) and the default 0.25, and the mean episode length in steps.
"""

from __future__ import annotations

import sys

import numpy as np


from slip_env.env import SlipRunV1VectorEnv

COMPONENTS = {"w_k": [0], "w_theta": [1], "w_f": [2], "E_ref": [3], "all four": [0, 1, 2, 3]}


def falls(participant: str, std: float, dims: list[int], control_filter: float, n: int = 64,
          seed: int = 0) -> tuple[float, float]:
    """(share of episodes that fell, mean steps) under per-step N(0, std) noise on ``dims``, clipped to the box."""
    venv = SlipRunV1VectorEnv(n, participant=participant, control_filter=control_filter)
    venv.reset(seed=seed)
    rng = np.random.default_rng(seed)
    done = np.zeros(n, dtype=bool)
    fell = np.zeros(n, dtype=bool)
    steps = np.zeros(n)
    while not done.all():
        a = np.zeros((n, 4))
        a[:, dims] = np.clip(rng.normal(0.0, std, (n, len(dims))), -1.0, 1.0)
        _, _, term, trunc, _ = venv.step(a)
        steps += ~done
        fell |= term & ~done
        done |= term | trunc
    return float(fell.mean()), float(steps.mean())


def main() -> int:
    print(f"{'runner':6s} {'noise on':9s} {'std':>5s}   {'falls, filter 1':>16s} {'falls, filter 0.25':>19s}")
    for p in ("P1", "P2", "P3", "P4"):
        for label, dims in COMPONENTS.items():
            for std in (1.0, float(np.exp(-1.0))):
                (f1, s1), (f2, s2) = falls(p, std, dims, 1.0), falls(p, std, dims, 0.25)
                print(f"{p:6s} {label:9s} {std:5.2f}   {f1:6.0%} ({s1:4.0f} steps) {f2:7.0%} ({s2:4.0f} steps)",
                      flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
