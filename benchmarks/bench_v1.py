"""SlipRun-v1's targets: standard PPO learns it from scratch.

    python -m benchmarks.bench_v1                          # everything: ~1 hour on 2 cores (2 workers)
    python -m benchmarks.bench_v1 --cases defaults,zoo     # only some cases
    python -m benchmarks.bench_v1 --report-only            # print what is on disk, run nothing

Cases (each measured over the steady window of one deterministic evaluation run, against the
runner's target: |stride error| <= 2 mm and |cadence error| <= 0.01 steps/s):

``ppo``         P1-P4 x seeds 0, 1, 2: train.py's ``ppo_step`` row (agents.ppo.train_ppo,
                decision="step": PPO from scratch on SlipRun-v1 with agents/hyperparams/ppo.yml's
                SlipRun-v1 entry, 1,000,000 env steps, evaluations included). The reported model is
                the best evaluation (train.py's rule); the cost at the first evaluation that met the
                target is printed beside it.
``identified``  the identified P2 runner (a synthetic 120 s P2 trial with the NOISY
                noise, seed 0, through ``python -m slip_env identify``), seeds 0, 1, 2, as ``ppo``.
``defaults``    out of the box: ``PPO("MlpPolicy", make_vec_env("SlipRun-v1", n_envs=8,
                env_kwargs={"participant": "P3"}), seed=0)``, SB3's defaults, 200,000 steps, then the
                final model's deterministic run (target: stride error <= 10 mm, no fall).
``zoo``         ``python -m rl_zoo3.train --algo ppo --env SlipRun-v1 --gym-packages slip_env
                --conf-file agents/hyperparams/ppo.yml --env-kwargs participant:"'P3'" --seed 0
                --num-threads 1``; then the stride error of its saved (final) model.

**Resumable**: each finished case is written to ``<out>/<case key>.json`` (atomically) and skipped
when the command is run again; the ``ppo`` and ``identified`` runs checkpoint as they train
(``<out>/runs/``) and continue where they stopped. PyTorch runs one thread per worker.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
import multiprocessing
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]

CASES = ("ppo", "identified", "defaults", "zoo")
PARTICIPANTS = ("P1", "P2", "P3", "P4")
SEEDS = (0, 1, 2)
BUDGET = 1_000_000  # the target: "within 1,000,000 env steps"
DEFAULTS_STEPS = 200_000  # the target: "trained for 200,000 steps"
DEFAULTS_STRIDE_TOL_M = 0.010  # the target: "a stride error <= 10 mm"


def write_json_atomic(path: Path, obj: Any) -> None:
    from slip_env.files import atomic_write_json

    atomic_write_json(path, obj, indent=1, default=float)


def one_thread() -> None:
    import torch

    torch.set_num_threads(1)


def evaluation_record(f: dict[str, Any], **extra: Any) -> dict[str, Any]:
    """The fields of an evaluation-curve row this benchmark reports."""
    return {"status": f["status"], "stride_error_mm": 1e3 * f["stride_error_m"], "cadence_error_hz": f["cadence_error_hz"],
            "amplitude_error_mm": f["amplitude_error_mm"], "meets_target": bool(f["meets_target"]),
            "weights": f["weights"], "e_ref_j": f["e_ref_j"], **extra}


def identified_p2(out: Path) -> str:
    """The identified P2 runner (the identification path): a synthetic NOISY trial -> identify -> TOML."""
    from slip_env.cli import main as cli_main
    from slip_env.identify.synthetic import NOISY, write_synthetic_trial

    toml = out / "identified_P2.toml"
    if not toml.is_file():
        csv = out / "identified_P2_trial.csv"
        write_synthetic_trial("P2", csv, noise=NOISY, seed=0)
        if cli_main(["identify", "--csv", str(csv), "--out", str(toml), "--name", "P2-identified"]) != 0:
            raise RuntimeError("identify failed")
    return str(toml)


def run_ppo(participant: str, seed: int, run_dir: Path) -> dict[str, Any]:
    """train.py's ppo_step row: from scratch on SlipRun-v1 with the yaml's hyperparameters."""
    from agents.ppo import train_ppo

    one_thread()
    t0 = time.perf_counter()
    r = train_ppo(participant, run_dir, seed=seed, timesteps=BUDGET, decision="step", progress=False)["ppo_step"]
    return evaluation_record(r.final, participant=participant, seed=seed, strides_simulated=r.strides_simulated,
                             strides_to_target=r.strides_to_target, best_at_steps=r.final["cost_steps"],
                             last=evaluation_record(r.last), wall_s=r.wall_s, run_s=time.perf_counter() - t0,
                             load_1min=os.getloadavg()[0])


def run_defaults(out: Path) -> dict[str, Any]:
    """SB3's defaults, as a new user would write them."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    from agents.evaluate import evaluate_policy

    one_thread()
    t0 = time.perf_counter()
    venv = make_vec_env("SlipRun-v1", n_envs=8, env_kwargs={"participant": "P3"}, seed=0)
    model = PPO("MlpPolicy", venv, seed=0, device="cpu")
    model.learn(DEFAULTS_STEPS)
    wall = time.perf_counter() - t0
    model.save(out / "defaults_P3_model.zip")
    ev = evaluate_policy(model, participant="P3", env_id="SlipRun-v1")
    f = ev.curve_row()
    ok = f["status"] == "ok" and abs(f["stride_error_m"]) <= DEFAULTS_STRIDE_TOL_M
    return evaluation_record(f, participant="P3", seed=0, steps=DEFAULTS_STEPS, wall_s=wall, meets_defaults_target=ok,
                             load_1min=os.getloadavg()[0])


def run_zoo(out: Path) -> dict[str, Any]:
    """RL Zoo's own train script on the yaml, then its saved final model's evaluation run."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from agents.evaluate import evaluate_policy
    from agents.ppo import NormalizedPolicy
    from slip_env.env import SlipRunV1Env

    logs = out / "zoo"
    cmd = [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", "SlipRun-v1", "--gym-packages", "slip_env",
           "--conf-file", str(ROOT / "agents" / "hyperparams" / "ppo.yml"), "--env-kwargs", "participant:'P3'",
           "--seed", "0", "--num-threads", "1", "--log-folder", str(logs), "--verbose", "0", "--eval-freq", "-1"]
    t0 = time.perf_counter()
    before = set(logs.glob("ppo/SlipRun-v1_*")) if logs.is_dir() else set()
    subprocess.run(cmd, check=True, cwd=ROOT, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    (run,) = set(logs.glob("ppo/SlipRun-v1_*")) - before
    model = PPO.load(str(run / "SlipRun-v1.zip"), device="cpu")
    vn = VecNormalize.load(str(run / "SlipRun-v1" / "vecnormalize.pkl"), DummyVecEnv([lambda: SlipRunV1Env("P3")]))
    f = evaluate_policy(NormalizedPolicy(model, vn), participant="P3", env_id="SlipRun-v1").curve_row()
    return evaluation_record(f, participant="P3", seed=0, command=" ".join(cmd[1:]), run_dir=str(run), wall_s=wall,
                             load_1min=os.getloadavg()[0])


def jobs(cases: list[str], participants: list[str], seeds: list[int], out: Path) -> list[tuple[str, Any, tuple]]:
    """(result key, function, arguments) of every selected case."""
    todo: list[tuple[str, Any, tuple]] = []
    if "ppo" in cases:
        todo += [(f"ppo_{p}_seed{s}", run_ppo, (p, s, out / "runs" / f"{p}_seed{s}")) for p in participants for s in seeds]
    if "identified" in cases:
        toml = identified_p2(out)
        todo += [(f"identified_P2_seed{s}", run_ppo, (toml, s, out / "runs" / f"identified_P2_seed{s}")) for s in seeds]
    if "defaults" in cases:
        todo.append(("defaults_P3", run_defaults, (out,)))
    if "zoo" in cases:
        todo.append(("zoo_P3", run_zoo, (out,)))
    return todo


def report(out: Path) -> None:
    results = {p.stem: json.loads(p.read_text()) for p in sorted(out.glob("*.json"))}
    print("SlipRun-v1: PPO from scratch, step mode (agents/hyperparams/ppo.yml), budget 1,000,000 env steps")
    print(f"{'case':24s} {'status':8s} {'stride err':>11s} {'cadence err':>12s} {'met':>5s} "
          f"{'first met at':>13s} {'best at':>10s} {'wall':>8s}")
    met = {"ppo": [0, 0], "identified": [0, 0]}
    for key, r in results.items():
        kind = key.split("_")[0]
        if kind not in met:
            continue
        met[kind][0] += int(r["meets_target"])
        met[kind][1] += 1
        first = "-" if r["strides_to_target"] is None else f"{r['strides_to_target']:,}"
        print(f"{key:24s} {r['status']:8s} {r['stride_error_mm']:+8.2f} mm {r['cadence_error_hz']:+9.4f} Hz "
              f"{'yes' if r['meets_target'] else 'NO':>5s} {first:>13s} {r['best_at_steps']:>10,} {r['wall_s']:7.0f}s")
    for kind, (m, n) in met.items():
        if n:
            print(f"{kind}: {m} of {n} met the target within {BUDGET:,} env steps")
    if "defaults_P3" in results:
        r = results["defaults_P3"]
        print(f"out of the box (SB3 defaults, n_envs 8, {r['steps']:,} steps, P3): status {r['status']}, stride error "
              f"{r['stride_error_mm']:+.2f} mm, cadence error {r['cadence_error_hz']:+.4f} Hz -> "
              f"{'meets' if r['meets_defaults_target'] else 'MISSES'} the target (<= 10 mm, no fall); wall {r['wall_s']:.0f} s")
    if "zoo_P3" in results:
        r = results["zoo_P3"]
        print(f"RL Zoo (python -m {r['command'].split(' ', 1)[1] if ' ' in r['command'] else r['command']}):")
        print(f"  saved model: status {r['status']}, stride error {r['stride_error_mm']:+.2f} mm, cadence error "
              f"{r['cadence_error_hz']:+.4f} Hz -> {'meets' if r['meets_target'] else 'MISSES'} the target; "
              f"wall {r['wall_s']:.0f} s")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="bench_v1", help="results directory")
    ap.add_argument("--cases", default=",".join(CASES), help=f"comma-separated subset of {', '.join(CASES)}")
    ap.add_argument("--participants", default=",".join(PARTICIPANTS))
    ap.add_argument("--seeds", default=",".join(map(str, SEEDS)))
    ap.add_argument("--workers", type=int, default=2, help="parallel processes (default 2: the 2-core machine)")
    ap.add_argument("--report-only", action="store_true")
    a = ap.parse_args(argv)
    cases = a.cases.split(",")
    bad = sorted(set(cases) - set(CASES))
    if bad:
        ap.error(f"--cases: unknown {bad}; allowed: {', '.join(CASES)}")
    if a.workers < 1:
        ap.error("--workers must be >= 1")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    if not a.report_only:
        todo = [(k, fn, args) for k, fn, args in jobs(cases, a.participants.split(","),
                                                      [int(s) for s in a.seeds.split(",")], out)
                if not (out / f"{k}.json").is_file()]
        print(f"{len(todo)} case(s) to run with {a.workers} worker(s)", flush=True)
        with ProcessPoolExecutor(max_workers=a.workers, mp_context=multiprocessing.get_context("spawn")) as pool:
            futures = {pool.submit(fn, *args): k for k, fn, args in todo}
            for fut in as_completed(futures):  # each result is stored as soon as it is done
                write_json_atomic(out / f"{futures[fut]}.json", fut.result())
                print(f"done: {futures[fut]}", flush=True)
    report(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
