"""Can a simulation-based fit help the real runners? A static probe (docs/MODEL.md, "Real
runners"): the leg's k and L0 scaled around the least-squares values, E_ref around the measured
flight energy, weights 1 and the runner's base gains held, 60 s each.

    python -m benchmarks.explore_simfit RUNNER.toml [RUNNER.toml ...]

Grid: k x 0.6 .. 2.0 (15 values), L0 x 0.94 .. 1.06 (13), E_ref - measured -40 .. +40 J step 4 (21):
4,095 runs per runner. A run counts as steady if it does not fall, settles, holds v_ref within
0.002 m/s and has a stride SD <= 2 mm; printed: the steady runs, their stride range, and those within
2 mm and 0.01 steps/s of the measured stride and cadence (with the smallest amplitude error).
"""

from __future__ import annotations

import sys
import time

import numpy as np


K_SCALES = np.linspace(0.6, 2.0, 15)
L0_SCALES = np.linspace(0.94, 1.06, 13)
DE_J = np.arange(-40.0, 41.0, 4.0)


def main(argv=None) -> int:
    from slip_env import simulate_batch
    from slip_env.measure import speed_ok
    from slip_env.model.participants import load_participant

    for f in (sys.argv[1:] if argv is None else argv):
        p = load_participant(f)
        t = p.targets()
        K, L, E = (a.ravel() for a in np.meshgrid(K_SCALES, L0_SCALES, DE_J, indexing="ij"))
        plist = [p.replace(k_n_per_m=p.k_n_per_m * k, l0_m=p.l0_m * l) for k, l in zip(K, L)]
        t0 = time.perf_counter()
        b = simulate_batch(plist, np.ones((K.size, 3)), p.table4_e_ref_j + E)
        ok = ((b["status"] == 0) & (b["settled"] > 0.5) & speed_ok(b["speed_mps"], p.v_ref_mps)
              & (b["stride_sd_m"] <= 0.002))
        ds = (b["stride_m"] - t.stride_m) * 1e3
        dc = b["cadence_hz"] - t.cadence_hz
        da = b["amplitude_m"] * 1e3 - t.amplitude_mm
        hit = ok & (np.abs(ds) <= 2.0) & (np.abs(dc) <= 0.01)
        line = (f"{p.name}: {K.size} runs in {time.perf_counter() - t0:.1f} s; no fall {int((b['status'] == 0).sum())}, "
                f"steady {int(ok.sum())}")
        if ok.any():
            line += f", steady strides {b['stride_m'][ok].min():.4f}-{b['stride_m'][ok].max():.4f} m"
        line += f"; within the stride and cadence targets {int(hit.sum())}"
        if hit.any():
            j = np.flatnonzero(hit)
            jj = j[np.argmin(np.abs(da[j]))]
            line += (f" (best amplitude: k x{K[jj]:.2f}, L0 x{L[jj]:.3f}, E_ref {E[jj]:+.0f} J: stride {ds[jj]:+.2f} mm, "
                     f"cadence {dc[jj]:+.4f}, amplitude {da[jj]:+.2f} mm)")
        print(line, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
