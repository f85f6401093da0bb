"""A candidate the fourth tactic did not get: a stiffness profile
(docs/MODEL.md, "The fourth tactic"). Static probe only.

    python -m benchmarks.explore_stiffness_profile [--participants P1,P3] [--ratios 0.8,0.9,1.1,1.2]

The leg's stiffness in the extension phase (from maximum compression to take-off) is k x ratio
instead of k; the compression phase keeps k. A settled tactic acts like a static change of what it
drives, so a static ratio bounds what a stiffness-profile tactic could reach. The runs use the
reference integrator (scipy) with its stance's extension phase patched, three tactics with Table 4's
weights, and E_ref bisected onto the experimental stride; printed: the amplitude error at the
stride and the speed error. The patch tells the phases apart by the push-off force, so a stance
whose push is exactly 0 (the first, F_in0 = 0) keeps k. About 15 s per runner and ratio.
"""

from __future__ import annotations

import argparse
import sys



def patched(ratio: float):
    """A context in which the reference stance's extension phase uses k x ratio."""
    import contextlib

    from slip_env.model import reference as R

    @contextlib.contextmanager
    def ctx():
        orig = R.stance_rhs

        def factory(k, c, l0, m, g, push, pperp=0.0):
            return orig(k * ratio if push != 0.0 else k, c, l0, m, g, push, pperp)

        R.stance_rhs = factory
        try:
            yield
        finally:
            R.stance_rhs = orig

    return ctx()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--participants", default="P1,P3")
    ap.add_argument("--ratios", default="0.8,0.9,1.1,1.2")
    ap.add_argument("--duration", type=float, default=60.0)
    a = ap.parse_args(argv)
    from slip_env.analysis.reproduce import e_ref_for_stride
    from slip_env.model.options import ModelOptions
    from slip_env.model.participants import get_participant

    o = ModelOptions(rtol=1e-8)
    print(f"{'runner':6} {'ratio':>5} {'E_ref J':>8} {'stride err mm':>13} {'speed err':>9} {'amp err mm':>10}")
    for name in a.participants.split(","):
        p = get_participant(name)
        t = p.targets()
        for ratio in [float(x) for x in a.ratios.split(",")]:
            with patched(ratio):  # 4 J steps out from Table 4's E_ref (up to 80 J), bisected to 0.05 J
                found = e_ref_for_stride(p, p.table4_weights, o, t.stride_m, p.table4_e_ref_j, a.duration,
                                         half_width_j=80.0, step_j=4.0, tol_j=0.05, integrator="reference")
            if found is None:
                print(f"{name:6} {ratio:5.2f}   (no run reaches the stride within Table 4's E_ref +- 80 J)", flush=True)
                continue
            e, s = found[0], found[1].summary
            print(f"{name:6} {ratio:5.2f} {e:8.2f} {(s.stride_m - t.stride_m) * 1e3:+13.2f} "
                  f"{s.speed_mps - p.v_ref_mps:+9.4f} {s.amplitude_mm - t.amplitude_mm:+10.2f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
