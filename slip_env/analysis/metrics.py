"""Metrics of a simulated run: per-step records, steady-state summaries, Table 5's comparison.

* :func:`steps_frame` turns a :class:`~slip_env.simulate.RunResult` into a pandas DataFrame,
  one row per complete running step (apex to apex), SI units in the column names.
* :func:`steady_mask` / :func:`window_stats` re-derive the steady-state summary from those
  rows with the kernel's window rule (see below), so the summary can be checked
  independently of :func:`slip_env.model.kernel.summarize`.
* :func:`table5_comparison` compares a run with the experiment of Table 5 (Kitagawa et al.
  2025): mean difference (simulation - experiment) with a 95 % Welch confidence interval,
  beside the paper's printed interval (``participants.TABLE5_CI_95``).

Steady-state window
    :func:`slip_env.measure.window_mask`: the last ``options.window_s`` seconds of the run
    (default 20 s), the rule of :func:`slip_env.model.kernel.summarize`.

Experimental sample size (assumed; the paper does not state it)
    The experimental side of Table 5 is given only as mean and SD. The Welch interval also
    needs the number of experimental steps ``n_exp``. We assume every step of the 2-minute
    treadmill trial (section 2: "the running was measured for 2 min") contributes one sample:
    ``n_exp = round(120 s x experimental cadence)`` = 335 / 306 / 325 / 278 steps for P1-P4
    (:func:`experimental_n`). That is the largest sample the trial can provide, so our
    intervals are the narrowest the data allow. The paper's printed intervals are wider:
    inverting the Welch formula on them (:func:`implied_experimental_n`) gives n_exp of about
    52 for P1 (all three metrics agree) and 100-210 for P2-P4 (the metrics disagree), i.e. the
    paper used fewer steps than the whole trial, or another procedure (:func:`paper_ci_check`
    recomputes the printed intervals from Table 5's own numbers).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
from scipy import optimize, stats

from ..model.layout import RECORD
from ..measure import mean_sd, window_mask
from ..model.participants import TABLE5_CI_95, GaitStats, Participant

if TYPE_CHECKING:  # pragma: no cover
    from ..simulate import RunResult

EXPERIMENT_DURATION_S = 120.0
"""Length of the treadmill trial (section 2 of the paper: "measured for 2 min")."""

TABLE5_METRICS = ("stride_m", "cadence_hz", "amplitude_mm")
"""Table 5's three metrics, named as in :class:`~slip_env.model.participants.GaitStats`."""

_SD_FIELD = {"stride_m": "stride_sd_m", "cadence_hz": "cadence_sd_hz", "amplitude_mm": "amplitude_sd_mm"}

SUMMARY_KEYS = ("stride_m", "cadence_hz", "speed_mps", "amplitude_mm", "settling_time_s")
"""The summary keys the command line's JSON promises."""


# --------------------------------------------------------------------------- per-step records
def steps_frame(run: "RunResult") -> pd.DataFrame:
    """Per-step records of a run as a DataFrame (complete steps only; a failing last step is
    dropped, as in :meth:`RunResult.strides`).

    Columns: ``step`` (0-based), every ``layout.RECORD`` field (SI units: s, m, m/s, J,
    N/m, rad, N), and derived ``theta_deg``, ``amplitude_mm``, ``cadence_hz`` (1 / period,
    steps/s), ``has_stride`` (False for step 0, which has no previous touchdown: its
    ``stride_m``, ``period_s`` and ``cadence_hz`` are 0) and ``in_window`` (the step belongs
    to the steady-state window, see the module docstring). Nothing is NaN.
    """
    n = run.n_complete
    rec = np.asarray(run.records[:n], dtype=float)
    df = pd.DataFrame(rec, columns=list(RECORD.fields))
    df.insert(0, "step", np.arange(n, dtype=np.int64))
    df["theta_deg"] = np.degrees(df["theta_rad"].to_numpy())
    df["amplitude_mm"] = df["amplitude_m"].to_numpy() * 1e3
    has = np.arange(n) >= 1
    period = df["period_s"].to_numpy()
    cad = np.zeros(n)
    np.divide(1.0, period, out=cad, where=has & (period > 0.0))
    df["cadence_hz"] = cad
    df["has_stride"] = has
    df["in_window"] = steady_mask(run)
    return df


def steady_mask(run: "RunResult") -> np.ndarray:
    """Boolean mask over the complete steps: True for the steps of the steady-state window
    (:func:`slip_env.measure.window_mask` with ``run.options.window_s``)."""
    return window_mask(run.column("apex_time_s"), run.options.window_s)


def window_samples(run: "RunResult") -> dict[str, np.ndarray]:
    """Per-step samples of the steady-state window: ``stride_m``, ``cadence_hz`` (1/period),
    ``speed_mps`` (v_ave), ``amplitude_mm``."""
    mask = steady_mask(run)
    return {
        "stride_m": run.column("stride_m")[mask],
        "cadence_hz": 1.0 / run.column("period_s")[mask],
        "speed_mps": run.column("speed_mps")[mask],
        "amplitude_mm": run.column("amplitude_m")[mask] * 1e3,
    }


def window_stats(run: "RunResult") -> dict[str, float]:
    """Mean and SD (ddof = 1; 0 for a single step) of the window samples, plus ``n_window``.

    Keys ``<metric>`` and ``<metric>_sd`` for stride_m, cadence_hz, speed_mps, amplitude_mm.
    An empty window (a run that fell before its second step) gives zeros, as the kernel does.
    """
    samples = window_samples(run)
    out: dict[str, float] = {}
    n = len(samples["stride_m"])
    for name, x in samples.items():
        m, sd = mean_sd(x) if n else (0.0, 0.0)
        out[name], out[f"{name}_sd"] = m, sd
    out["n_window"] = float(n)
    return out


def summary_dict(run: "RunResult") -> dict[str, Any]:
    """The run's full :class:`~slip_env.simulate.Summary` as a plain dict (JSON-ready)."""
    return run.summary.as_dict()


# --------------------------------------------------------------------------- Welch interval
@dataclass(frozen=True)
class WelchCI:
    """Mean difference ``a - b`` with a Welch (unequal variances) confidence interval."""

    diff: float
    lo: float
    hi: float
    se: float
    dof: float
    level: float

    @property
    def contains_zero(self) -> bool:
        return self.lo <= 0.0 <= self.hi

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def welch_ci(mean_a: float, sd_a: float, n_a: int, mean_b: float, sd_b: float, n_b: int,
             level: float = 0.95) -> WelchCI:
    """Welch's interval for ``mean_a - mean_b`` from two samples' means, SDs and sizes.

    ``se = sqrt(sd_a^2/n_a + sd_b^2/n_b)``; Welch-Satterthwaite degrees of freedom;
    ``diff +/- t_{(1+level)/2, dof} se``. Sizes must be >= 2, SDs >= 0, level in (0, 1).
    Two zero SDs give a zero-width interval (dof = n_a + n_b - 2).
    """
    for name, v in (("mean_a", mean_a), ("mean_b", mean_b), ("sd_a", sd_a), ("sd_b", sd_b)):
        if not math.isfinite(v):
            raise ValueError(f"{name} must be finite, got {v!r}")
    if sd_a < 0 or sd_b < 0:
        raise ValueError(f"standard deviations must be >= 0, got sd_a={sd_a!r}, sd_b={sd_b!r}")
    if int(n_a) < 2 or int(n_b) < 2:
        raise ValueError(f"sample sizes must be >= 2, got n_a={n_a!r}, n_b={n_b!r}")
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level!r}")
    va = sd_a**2 / n_a
    vb = sd_b**2 / n_b
    se = math.sqrt(va + vb)
    diff = float(mean_a - mean_b)
    if se == 0.0:
        return WelchCI(diff, diff, diff, 0.0, float(n_a + n_b - 2), level)
    dof = (va + vb) ** 2 / (va**2 / (n_a - 1) + vb**2 / (n_b - 1))
    half = float(stats.t.ppf(0.5 + level / 2.0, dof)) * se
    return WelchCI(diff, diff - half, diff + half, se, float(dof), level)


def experimental_n(p: Participant, duration_s: float = EXPERIMENT_DURATION_S) -> int:
    """Assumed number of experimental steps: ``round(duration_s x experimental cadence)``
    (default the 2-minute trial, section 2). See the module docstring for the reasoning."""
    return int(round(duration_s * p.targets().cadence_hz))


def implied_experimental_n(p: Participant, metric: str, n_sim: int | None = None) -> float:
    """The experimental n at which Welch's 95 % interval, computed from Table 5's own means
    and SDs (simulation and experiment), is as wide as the interval Table 5 prints.

    ``n_sim`` is the paper's number of simulated steps (unknown; default: equal to the
    experimental n). The simulated SDs are 30-300 x smaller than the experimental ones, so
    the answer hardly depends on it. Returns a real number (continuous n).
    """
    if metric not in TABLE5_METRICS:
        raise ValueError(f"metric must be one of {', '.join(TABLE5_METRICS)}; got {metric!r}")
    if p.paper_sim is None or p.experiment is None or p.name not in TABLE5_CI_95:
        raise ValueError(f"participant {p.name!r} has no Table 5 entry")
    lo, hi = TABLE5_CI_95[p.name][metric]
    half = 0.5 * (hi - lo)
    sd_s = getattr(p.paper_sim, _SD_FIELD[metric])
    sd_e = getattr(p.experiment, _SD_FIELD[metric])

    def excess(n: float) -> float:
        ns = n if n_sim is None else n_sim
        return welch_ci(0.0, sd_s, ns, 0.0, sd_e, n).hi - half  # type: ignore[arg-type]

    # welch_ci wants sizes >= 2 and casts nothing: continuous n is fine for the formula.
    return float(optimize.brentq(excess, 2.0001, 1e7))


# --------------------------------------------------------------------------- Table 5
def table5_comparison(run: "RunResult", n_exp: int | None = None, level: float = 0.95) -> pd.DataFrame:
    """Table 5 for one run: simulation (steps of the steady window) vs experiment.

    One row per metric (``stride_m``, ``cadence_hz``, ``amplitude_mm``); columns
    ``sim_mean, sim_sd, sim_n`` (this run), ``exp_mean, exp_sd, exp_n`` (Table 5, with
    ``n_exp`` or :func:`experimental_n`), ``diff, ci_lo, ci_hi, dof, contains_zero`` (Welch,
    sim - exp), ``paper_sim_mean``, ``rel_diff_paper_sim`` (ours / paper's simulation - 1),
    ``paper_ci_lo, paper_ci_hi`` (the interval Table 5 prints; these paper columns are
    omitted for participants the paper does not have, and for a copy of one whose model
    changed: it has no ``paper_sim``, :data:`~slip_env.model.participants.RESULT_FIELDS`).

    Raises ValueError if the participant has no experimental targets or the window holds
    fewer than 2 steps (a run that fell early).
    """
    p = run.participant
    exp: GaitStats = p.targets()
    ne = experimental_n(p) if n_exp is None else int(n_exp)
    samples = window_samples(run)
    ns = len(samples["stride_m"])
    if ns < 2:
        raise ValueError(f"run of {p.name} ({run.status}) has {ns} steps in its steady window; need >= 2")
    printed = TABLE5_CI_95.get(p.name) if p.paper_sim is not None else None  # the paper's runner only
    rows = []
    for metric in TABLE5_METRICS:
        x = samples[metric]
        m_s, sd_s = mean_sd(x)
        m_e = float(getattr(exp, metric))
        sd_e = float(getattr(exp, _SD_FIELD[metric]))
        ci = welch_ci(m_s, sd_s, ns, m_e, sd_e, ne, level)
        row: dict[str, Any] = {
            "metric": metric, "sim_mean": m_s, "sim_sd": sd_s, "sim_n": ns,
            "exp_mean": m_e, "exp_sd": sd_e, "exp_n": ne,
            "diff": ci.diff, "ci_lo": ci.lo, "ci_hi": ci.hi, "dof": ci.dof, "contains_zero": ci.contains_zero,
        }
        if p.paper_sim is not None:
            ps = float(getattr(p.paper_sim, metric))
            row["paper_sim_mean"] = ps
            row["rel_diff_paper_sim"] = m_s / ps - 1.0
        if printed is not None:
            row["paper_ci_lo"], row["paper_ci_hi"] = printed[metric]
        rows.append(row)
    return pd.DataFrame(rows).set_index("metric")


def paper_ci_check(p: Participant, n_exp: int | None = None, n_sim: int | None = None) -> pd.DataFrame:
    """Welch intervals recomputed from Table 5's own numbers (paper's simulation vs
    experiment) with our assumed ``n_exp``, beside the printed ones and the implied n.

    ``n_sim`` defaults to ``n_exp``. Columns ``diff, ci_lo, ci_hi, paper_ci_lo, paper_ci_hi,
    width_ratio`` (printed width / ours) and ``implied_n_exp``.
    """
    if p.paper_sim is None or p.name not in TABLE5_CI_95:
        raise ValueError(f"participant {p.name!r} has no Table 5 entry")
    ne = experimental_n(p) if n_exp is None else int(n_exp)
    nsim = ne if n_sim is None else int(n_sim)
    rows = []
    for metric in TABLE5_METRICS:
        sd = _SD_FIELD[metric]
        ci = welch_ci(getattr(p.paper_sim, metric), getattr(p.paper_sim, sd), nsim,
                      getattr(p.experiment, metric), getattr(p.experiment, sd), ne)
        lo, hi = TABLE5_CI_95[p.name][metric]
        rows.append({"metric": metric, "diff": ci.diff, "ci_lo": ci.lo, "ci_hi": ci.hi,
                     "paper_ci_lo": lo, "paper_ci_hi": hi, "width_ratio": (hi - lo) / (ci.hi - ci.lo),
                     "implied_n_exp": implied_experimental_n(p, metric, n_sim)})
    return pd.DataFrame(rows).set_index("metric")
