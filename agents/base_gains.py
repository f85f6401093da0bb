"""The paper's search for the base gains that reach steady state fastest (section 3.2.3).

Kitagawa et al. (Appl. Sci. 2025, 15(6), 3221), section 3.2.3: "the base gain K_base was
determined through an exhaustive search to minimize the time required to reach a steady
state ... The corresponding weight was set to 1.0." Table 3 lists the result (K_k_base,
K_theta_base, K_f_base) for P1-P4; the paper gives neither the search ranges nor the E_ref used.

Our protocol (docs/GRID.md, "Base gains"):

* weights 1 (K_j = K_j_base, Eq. 8-10), 60 s runs, the default :class:`ModelOptions`;
* E_ref = the participant's Table 4 E_ref (the only E_ref the paper pairs with each runner;
  ``--e-ref`` overrides it);
* exhaustive grid at Table 3's own resolution (100, 0.01, 1), wide enough that the optimum
  is inside it (a first search over Table 3's neighbourhood, K_k >= -3000 and K_f <= 30, put
  the optimum on that boundary; a coarse search out to K_k = -20000, K_theta = 1 and
  K_f = 150 put P1's optimum at -5500 / 0.22 / 50):
  K_k_base in [-8000, 0] N/m per m/s step 100 (81 values; Table 3: -600..-2000),
  K_theta_base in [0, 0.60] rad per m/s step 0.01 (61; Table 3: 0.15-0.16),
  K_f_base in [0, 80] N per J step 1 (81; Table 3: 8-14) -> 400,221 runs;
* criterion: among runs that meet the speed objective (status ``ok``, ``settled`` and
  ``|speed - v_ref| <= 0.002 m/s``, as in agents.grid), the smallest ``settling_time_s`` (slip_env.model.kernel.summarize:
  the apex time after which every step has its speed within 1 % of v_ref and its stride
  within 1 % of the steady-state mean); ties go to the smaller |speed - v_ref|, then to the
  smaller stride SD, then to the lowest run index.

Usage::

    python -m agents.base_gains --participant P1
    python -m agents.base_gains --participant P1 --kk -2000 0 50 --json base_P1.json
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import pandas as pd

from slip_env.cli.args import add_flags, from_flags, participant_setting, setting
from slip_env.cli.common import Parser, check_output, check_participant_output, resolve_participant, run
from slip_env.files import atomic_write, atomic_write_json, check_outputs
from slip_env.model.options import DEFAULT_OPTIONS, ModelOptions
from slip_env.checks import check_range
from slip_env.model.participants import RANGES, Participant, get_participant, is_participant_path, save_participant
from slip_env.simulate import DEFAULT_DURATION_S, E_REF_RANGE, check_duration, check_threads, simulate, simulate_batch

from slip_env.measure import SPEED_TOL_MPS, speed_objective_met
from slip_env.records import Record

from .grid import default_workers

DEFAULT_KK = (-8000.0, 0.0, 100.0)
DEFAULT_KTH = (0.0, 0.60, 0.01)
DEFAULT_KF = (0.0, 80.0, 1.0)
BATCH_RUNS = 2048
MAX_RUNS = 5_000_000


@dataclass(frozen=True)
class GainAxis:
    """One searched gain: values lo, lo + step, ... up to hi (inclusive)."""

    name: str
    lo: float
    hi: float
    step: float

    def values(self) -> np.ndarray:
        field = {"K_k": "k_k_base", "K_theta": "k_theta_base", "K_f": "k_f_base"}[self.name]
        lo_r, hi_r, li, hi_inc = RANGES[field]
        lo = check_range(f"{self.name} low", self.lo, lo_r, hi_r, li, hi_inc)
        hi = check_range(f"{self.name} high", self.hi, lo_r, hi_r, li, hi_inc)
        if hi < lo:
            raise ValueError(f"{self.name} range: high ({hi:g}) must be >= low ({lo:g})")
        step = check_range(f"{self.name} step", self.step, 0.0, 1e6, False, True)
        n = int(np.floor((hi - lo) / step + 1e-9)) + 1
        if n > 10**6:
            raise ValueError(f"{self.name} range has {n} values; increase its step")
        return np.round(lo + np.arange(n) * step, 10)


def search_table(participant: str | Participant, *, kk: Sequence[float] = DEFAULT_KK,
                 kth: Sequence[float] = DEFAULT_KTH, kf: Sequence[float] = DEFAULT_KF, e_ref_j: float | None = None,
                 duration_s: float = DEFAULT_DURATION_S, options: ModelOptions = DEFAULT_OPTIONS, workers: int | None = None,
                 progress: bool = True) -> pd.DataFrame:
    """Simulate every (K_k_base, K_theta_base, K_f_base) of the ranges with weights 1.

    Ranges are ``(low, high, step)``; units N/m per m/s, rad per m/s, N per J. ``e_ref_j`` (J)
    defaults to the participant's Table 4 E_ref. Returns one row per run with the gains,
    ``status, stride_m, stride_sd_m, cadence_hz, speed_mps, speed_sd_mps, settling_time_s,
    settled, n_steps``.
    """
    p = get_participant(participant)
    axes = [GainAxis("K_k", *kk).values(), GainAxis("K_theta", *kth).values(), GainAxis("K_f", *kf).values()]
    n = int(np.prod([len(a) for a in axes]))
    if n > MAX_RUNS:
        raise ValueError(f"the gain grid has {n:,} runs (max {MAX_RUNS:,}); use coarser steps")
    e_ref = p.table4_e_ref_j if e_ref_j is None else check_range("e_ref_j", e_ref_j, *E_REF_RANGE, False, True)
    duration_s = check_duration(duration_s)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    g = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    ones = np.ones((n, 3))
    eref = np.full(n, e_ref)
    cols: dict[str, list[np.ndarray]] = {}
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n, unit="run", unit_scale=True, desc=f"base gains {p.name}", mininterval=0.5)
    try:
        for a in range(0, n, BATCH_RUNS):
            b = min(a + BATCH_RUNS, n)
            # one participant per row carries the candidate base gains; weights 1 make K_j = K_j_base
            plist = [p.replace(k_k_base=float(x), k_theta_base=float(y), k_f_base=float(z)) for x, y, z in g[a:b]]
            out = simulate_batch(plist, ones[a:b], eref[a:b], duration_s=duration_s, options=options,
                                 threads=workers or default_workers())
            for key in ("status_name", "stride_m", "stride_sd_m", "cadence_hz", "speed_mps", "speed_sd_mps",
                        "settling_time_s", "settled", "n_steps"):
                cols.setdefault(key, []).append(out[key])
            if bar is not None:
                bar.update(b - a)
    finally:
        if bar is not None:
            bar.close()
    df = pd.DataFrame({"run": np.arange(n), "k_k_base": g[:, 0], "k_theta_base": g[:, 1], "k_f_base": g[:, 2]})
    for key, parts in cols.items():
        df["status" if key == "status_name" else key] = np.concatenate(parts)
    df["settled"] = df["settled"] > 0.5
    df["n_steps"] = df["n_steps"].astype(np.int64)
    df.attrs.update({"participant": p.name, "e_ref_j": e_ref, "duration_s": duration_s,
                     "bounds": {"k_k_base": (axes[0][0], axes[0][-1]), "k_theta_base": (axes[1][0], axes[1][-1]),
                                "k_f_base": (axes[2][0], axes[2][-1])}})
    return df


@dataclass(frozen=True)
class FastestGains(Record):
    """The fastest-settling base gains of a search, and the counts behind them."""

    k_k_base: float
    k_theta_base: float
    k_f_base: float
    on_range_edge: list[str]
    settling_time_s: float
    speed_mps: float
    stride_m: float
    cadence_hz: float
    n_settled: int
    n_runs: int
    n_ok: int


@dataclass(frozen=True)
class GainsRun(Record):
    """One set of base gains with weights 1, simulated."""

    k_k_base: float
    k_theta_base: float
    k_f_base: float
    status: str
    settled: bool
    settling_time_s: float
    speed_mps: float
    stride_m: float
    cadence_hz: float


@dataclass(frozen=True)
class BaseGainSearch(Record):
    """A base-gain search: ours (``best``, None if nothing settled: see ``best_error``) beside
    Table 3's gains (``table3``)."""

    participant: str
    e_ref_j: float
    duration_s: float
    ranges: dict[str, list[float]]
    speed_tol_mps: float
    n_runs: int
    status_counts: dict[str, int]
    best: FastestGains | None
    best_error: str | None
    table3: GainsRun
    wall_s: float
    total_steps: int


def fastest(df: pd.DataFrame, v_ref_mps: float, speed_tol_mps: float = SPEED_TOL_MPS) -> FastestGains:
    """The fastest-settling gains of a :func:`search_table` (criterion in the module docstring)."""
    speed = df["speed_mps"].to_numpy()
    ok = speed_objective_met((df["status"].astype(str) == "ok").to_numpy(), df["settled"].to_numpy(), speed, v_ref_mps,
                             speed_tol_mps)
    if not ok.any():
        raise ValueError(f"no gains reach a steady state at {v_ref_mps} m/s within the searched ranges")
    c = df[ok].assign(_dv=np.abs(speed - v_ref_mps)[ok])
    c = c.sort_values(["settling_time_s", "_dv", "stride_sd_m", "run"], kind="mergesort")
    r = c.iloc[0]
    bounds = df.attrs.get("bounds", {})
    edge = [k for k, (lo, hi) in bounds.items() if float(r[k]) in (float(lo), float(hi)) and lo != hi]
    return FastestGains(k_k_base=float(r["k_k_base"]), k_theta_base=float(r["k_theta_base"]),
                        k_f_base=float(r["k_f_base"]), on_range_edge=edge, settling_time_s=float(r["settling_time_s"]),
                        speed_mps=float(r["speed_mps"]), stride_m=float(r["stride_m"]),
                        cadence_hz=float(r["cadence_hz"]), n_settled=int(ok.sum()), n_runs=int(len(df)),
                        n_ok=int((df["status"].astype(str) == "ok").sum()))


def table3_run(p: Participant, e_ref_j: float, duration_s: float = DEFAULT_DURATION_S,
               options: ModelOptions = DEFAULT_OPTIONS) -> GainsRun:
    """Table 3's base gains with weights 1, simulated with our model (same E_ref)."""
    s = simulate(p, weights=(1.0, 1.0, 1.0), e_ref_j=e_ref_j, duration_s=duration_s, options=options).summary
    return GainsRun(k_k_base=p.k_k_base, k_theta_base=p.k_theta_base, k_f_base=p.k_f_base, status=s.status,
                    settled=s.settled, settling_time_s=s.settling_time_s, speed_mps=s.speed_mps, stride_m=s.stride_m,
                    cadence_hz=s.cadence_hz)


def search(participant: str | Participant, *, kk: Sequence[float] = DEFAULT_KK, kth: Sequence[float] = DEFAULT_KTH,
           kf: Sequence[float] = DEFAULT_KF, e_ref_j: float | None = None, duration_s: float = DEFAULT_DURATION_S,
           options: ModelOptions = DEFAULT_OPTIONS, workers: int | None = None, progress: bool = True,
           speed_tol_mps: float = SPEED_TOL_MPS) -> BaseGainSearch:
    """Run the base-gain search; returns ours (``best``) beside Table 3 (``table3``)."""
    p = get_participant(participant)
    t0 = time.perf_counter()
    df = search_table(p, kk=kk, kth=kth, kf=kf, e_ref_j=e_ref_j, duration_s=duration_s, options=options,
                      workers=workers, progress=progress)
    wall = time.perf_counter() - t0
    e_ref = df.attrs["e_ref_j"]
    counts = df["status"].value_counts()
    try:
        best: FastestGains | None = fastest(df, p.v_ref_mps, speed_tol_mps)
        why = None
    except ValueError as e:
        best, why = None, str(e)
    return BaseGainSearch(
        participant=p.name, e_ref_j=e_ref, duration_s=duration_s,
        ranges={"k_k_base": list(kk), "k_theta_base": list(kth), "k_f_base": list(kf)},
        speed_tol_mps=speed_tol_mps, n_runs=int(len(df)), status_counts={str(k): int(v) for k, v in counts.items()},
        best=best, best_error=why, table3=table3_run(p, e_ref, duration_s, options), wall_s=round(wall, 2),
        total_steps=int(df["n_steps"].sum()),
    )


PROG = "python -m agents.base_gains"


@dataclass(frozen=True)
class BaseGainsArgs:
    """The command's settings (one flag each); the ranges are checked by :class:`GainAxis`."""

    participant: str = participant_setting()
    kk: tuple[float, float, float] = setting(DEFAULT_KK, "K_k_base range LOW HIGH STEP, N/m per m/s", nargs=3,
                                             metavar=("LOW", "HIGH", "STEP"))
    kth: tuple[float, float, float] = setting(DEFAULT_KTH, "K_theta_base range LOW HIGH STEP, rad per m/s", nargs=3,
                                              metavar=("LOW", "HIGH", "STEP"))
    kf: tuple[float, float, float] = setting(DEFAULT_KF, "K_f_base range LOW HIGH STEP, N per J", nargs=3,
                                             metavar=("LOW", "HIGH", "STEP"))
    e_ref: float | None = setting(None, "E_ref in J (none: the participant's Table 4)")
    duration: float = setting(DEFAULT_DURATION_S, "seconds per run")
    workers: int | None = setting(None, "threads (none: the cores)")
    progress: bool = setting(True, "progress bar", negate="--no-progress")
    json: str | None = setting(None, "also write the result to this JSON file")
    out: str | None = setting(None, "write the participant with the gains found here (a participant TOML: a runner "
                                    "identified from a trial gets base gains tuned to its own speed); nothing is "
                                    "written if no gains settle", metavar="FILE.toml")


def run_command(argv: Sequence[str] | None) -> int:
    ap = Parser(prog=PROG, description=__doc__.split("\n\n")[0])
    add_flags(ap, BaseGainsArgs)
    args = from_flags(BaseGainsArgs, ap.parse_args(argv))
    p = resolve_participant(args.participant)
    if args.workers is not None:
        check_threads("--workers", args.workers)
    check_output("--json", args.json)
    check_participant_output("--out", args.out)
    check_outputs([("--json", args.json), ("--out", args.out)],
                  inputs=[("--participant", args.participant if is_participant_path(args.participant) else None)])
    res = search(p, kk=args.kk, kth=args.kth, kf=args.kf, e_ref_j=args.e_ref, duration_s=args.duration,
                 workers=args.workers, progress=args.progress)
    b, t = res.best, res.table3
    print(f"base gains {res.participant} (weights 1, E_ref {res.e_ref_j:g} J, {res.n_runs:,} runs, "
          f"{res.total_steps:,} steps, {res.wall_s:.1f} s; status {res.status_counts})")
    if b is None:
        print(f"  ours   : none ({res.best_error})")
    else:
        print(f"  ours   : K_k {b.k_k_base:g}, K_theta {b.k_theta_base:g}, K_f {b.k_f_base:g} -> "
              f"settling {b.settling_time_s:.2f} s, speed {b.speed_mps:.4f} m/s, stride {b.stride_m:.4f} m "
              f"({b.n_settled:,} runs settle with the speed objective)"
              + (f"; on the edge of the searched range: {', '.join(b.on_range_edge)}" if b.on_range_edge else ""))
    print(f"  Table 3: K_k {t.k_k_base:g}, K_theta {t.k_theta_base:g}, K_f {t.k_f_base:g} -> "
          f"{t.status}, {'settling' if t.settled else 'NOT settled by'} {t.settling_time_s:.2f} s, "
          f"speed {t.speed_mps:.4f} m/s")
    if args.json:
        atomic_write_json(args.json, res.as_dict())
    if args.out and b is not None:
        q = with_gains(p, res)
        atomic_write(args.out, lambda tmp: save_participant(q, tmp, f"{q.name}: base gains by {PROG} "
                                                                     f"({q.base_gains_source})"))
        print(f"wrote {args.out}")
    return 0 if b is not None else 1


def with_gains(p: Participant, res: BaseGainSearch) -> Participant:
    """The participant with the search's fastest-settling gains and their provenance."""
    b = res.best
    if b is None:
        raise ValueError(f"no base gains for {p.name}: {res.best_error}")
    r = res.ranges
    return p.replace(k_k_base=b.k_k_base, k_theta_base=b.k_theta_base, k_f_base=b.k_f_base,
                     base_gains_source=(f"agents.base_gains: fastest settling at {p.v_ref_mps:g} m/s, weights 1, "
                                        f"E_ref {res.e_ref_j:.2f} J, grid K_k {r['k_k_base']}, K_theta "
                                        f"{r['k_theta_base']}, K_f {r['k_f_base']} ({res.n_runs} runs): "
                                        f"settles in {b.settling_time_s:.2f} s"))


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; bad arguments exit with status 2 and one line (``SystemExit``)."""
    return run(f"{PROG}: ", lambda: run_command(argv))


if __name__ == "__main__":
    sys.exit(main())
