"""How far the reachable stride of a runner depends on its base gains (docs/MODEL.md, "Real
runners").

    python -m benchmarks.reach_by_gains [--runs 10000] RUNNER.toml -- K_K/K_THETA/K_F [K_K/K_THETA/K_F ...]

For each gain set: ``--runs`` strategies drawn uniformly from the paper's box (weights in [0, 2],
E_ref in [E_min, E_min + 300 J], seed 0, the same draws for every gain set), 60 s each. Printed:
the runs that do not fall and hold v_ref within 0.002 m/s, the runs of those that also settle, and
the shortest stride of each group beside the measured stride.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np



def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runner")
    ap.add_argument("gains", nargs="+", help="K_k/K_theta/K_f")
    ap.add_argument("--runs", type=int, default=10000)
    a = ap.parse_args(argv)
    from slip_env import simulate_batch
    from slip_env.measure import speed_ok
    from slip_env.model.participants import load_participant
    from slip_env.strategy import E_REF_SPAN_J

    p0 = load_participant(a.runner)
    t = p0.targets()
    rng = np.random.default_rng(0)
    w = rng.uniform(0.0, 2.0, (a.runs, 3))
    e = p0.e_min_j + rng.uniform(0.0, E_REF_SPAN_J, a.runs)
    print(f"{p0.name}: measured stride {t.stride_m:.4f} m, {a.runs} strategies")
    for g in a.gains:
        kk, kth, kf = (float(v) for v in g.split("/"))
        p = p0.replace(k_k_base=kk, k_theta_base=kth, k_f_base=kf)
        b = simulate_batch(p, w, e)
        at = (b["status"] == 0) & (b["n_window"] >= 2) & speed_ok(b["speed_mps"], p.v_ref_mps)
        st = at & (b["settled"] > 0.5)

        def short(m):
            return f"{b['stride_m'][m].min():.4f} m ({(b['stride_m'][m].min() - t.stride_m) * 1e3:+.1f} mm)" if m.any() \
                else "-"
        print(f"  gains {kk:g}/{kth:g}/{kf:g}: no fall at v_ref {int(at.sum())}, shortest {short(at)}; settled "
              f"{int(st.sum())}, shortest {short(st)}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
