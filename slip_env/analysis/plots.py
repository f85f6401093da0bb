"""Fig. 3 of Kitagawa et al. (2025) for any run: four panels over time, PNG via matplotlib's Agg.

Panels (the paper's Fig. 3 caption):

1. COG height y (m): dense samples from :func:`slip_env.trajectory.sample_trajectory` (the
   reference integrator re-runs the same run; it agrees with the fast one to ~1e-9 m).
2. Per-step mean speed v_ave(i) (blue, the speed the tactics saw, m/s) and the reference
   speed v_ref (red).
3. Step energy E(i) (purple, J) and the reference energy E_ref (red).
4. Leg angle theta(i) at touchdown (green, degrees, left axis) and stiffness k(i) (blue, kN/m,
   right axis).

Per-step values are drawn at the step's apex time (speed, energy: measured at the end of the
step) or touchdown time (theta, k: the controls the step used). No pyplot state is touched:
figures are built with :class:`matplotlib.figure.Figure` on an Agg canvas, so this works in
threads and headless runs.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..files import atomic_write
from ..model.layout import RECORD

if TYPE_CHECKING:  # pragma: no cover
    from ..simulate import RunResult

PLOT_DPI = 110
"""Resolution of the PNG figures (dots per inch)."""

TRAJECTORY_RATE_HZ = 500.0
"""Sampling rate (Hz) of the COG-height panel."""


def cog_trajectory(run: "RunResult", t_max_s: float | None = None, rate_hz: float = TRAJECTORY_RATE_HZ) -> dict[str, Any]:
    """Dense COG samples of ``run`` (re-simulated by the reference integrator up to ``t_max_s``)."""
    from ..trajectory import sample_trajectory

    duration = run.duration_s if t_max_s is None else min(run.duration_s, float(t_max_s))
    return sample_trajectory(run.participant, weights=run.weights, e_ref_j=run.e_ref_j, duration_s=duration,
                             options=run.options, rate_hz=rate_hz)


def figure3(run: "RunResult", t_max_s: float | None = None, title: str | None = None,
            trajectory: dict[str, Any] | None = None) -> Figure:
    """Fig. 3's four panels for ``run`` as a matplotlib Figure (Agg canvas attached).

    Args:
        run: a :class:`~slip_env.simulate.RunResult` (any status; complete steps are drawn).
        t_max_s: draw only the first ``t_max_s`` seconds (Fig. 3a shows the first 20 s).
        title: figure title (default: participant, weights, E_ref, status).
        trajectory: pre-computed :func:`~slip_env.trajectory.sample_trajectory` output (else
            sampled here).
    """
    traj = cog_trajectory(run, t_max_s) if trajectory is None else trajectory
    n = run.n_complete
    rec = run.records[:n]
    col = RECORD.columns(rec)
    t_apex = col["apex_time_s"]
    t_td = col["touchdown_time_s"]
    keep_a = np.ones(n, dtype=bool) if t_max_s is None else t_apex <= t_max_s
    keep_t = np.ones(n, dtype=bool) if t_max_s is None else t_td <= t_max_s
    t_samp = np.asarray(traj["time_s"])
    keep_s = np.ones(t_samp.size, dtype=bool) if t_max_s is None else t_samp <= t_max_s
    t_right = float(t_max_s) if t_max_s is not None else max(float(t_apex[-1]) if n else 0.0, float(t_samp[-1]))

    fig = Figure(figsize=(8.0, 9.0), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(4, 1, sharex=True)
    p = run.participant
    if title is None:
        title = (f"{p.name}: weights {tuple(run.weights)}, E_ref {run.e_ref_j:g} J, {run.integrator}, "
                 f"status {run.status}")
    fig.suptitle(title)

    ax = axes[0]
    ax.plot(t_samp[keep_s], np.asarray(traj["cog_y_m"])[keep_s], color="black", lw=0.8)
    ax.set_ylabel("COG height (m)")

    ax = axes[1]
    ax.plot(t_apex[keep_a], col["speed_mps"][keep_a], color="tab:blue", marker=".", ms=3, lw=1, label="v_ave (per step)")
    ax.axhline(p.v_ref_mps, color="tab:red", lw=1, label=f"v_ref = {p.v_ref_mps:g} m/s")
    ax.set_ylabel("speed (m/s)")
    ax.legend(loc="lower right", fontsize="small")

    ax = axes[2]
    ax.plot(t_apex[keep_a], col["energy_j"][keep_a], color="tab:purple", marker=".", ms=3, lw=1, label="E (per step)")
    ax.axhline(run.e_ref_j, color="tab:red", lw=1, label=f"E_ref = {run.e_ref_j:g} J")
    ax.set_ylabel("energy (J)")
    ax.legend(loc="lower right", fontsize="small")

    ax = axes[3]
    ax.plot(t_td[keep_t], np.degrees(col["theta_rad"][keep_t]), color="tab:green", marker=".", ms=3, lw=1)
    ax.set_ylabel("theta (deg)", color="tab:green")
    ax.tick_params(axis="y", colors="tab:green")
    ax2 = ax.twinx()
    ax2.plot(t_td[keep_t], col["k_n_per_m"][keep_t] * 1e-3, color="tab:blue", marker=".", ms=3, lw=1)
    ax2.set_ylabel("k (kN/m)", color="tab:blue")
    ax2.tick_params(axis="y", colors="tab:blue")
    ax.set_xlabel("time (s)")
    ax.set_xlim(0.0, t_right if t_right > 0 else 1.0)
    return fig


def plot_format(label: str, path: str | Path) -> str:
    """The image format of a plot written to ``path``: its suffix, which must be one that
    matplotlib writes (png, pdf, svg, ...); ValueError naming ``label`` otherwise. Called before
    any work; the figure is then saved with this format, whatever the temporary file's name."""
    fmt = Path(path).suffix[1:].lower()
    formats = FigureCanvasAgg.get_supported_filetypes()
    if fmt not in formats:
        raise ValueError(f"{label} {str(path)!r}: the file name must end in one of "
                         f"{', '.join('.' + f for f in sorted(formats))} (the image format), got "
                         f"{'.' + fmt if fmt else 'no suffix'}")
    return fmt


def plot_run(run: "RunResult", path: str | Path, t_max_s: float | None = None, title: str | None = None,
             dpi: int = PLOT_DPI) -> Path:
    """Write :func:`figure3` of ``run`` to ``path`` atomically (PNG; ValueError if it cannot be written)."""
    fmt = plot_format("plot", path)
    fig = figure3(run, t_max_s, title)
    return atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format=fmt))
