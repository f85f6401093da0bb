"""The identification's picture: stance detection and measured vs fitted leg force (PNG)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .pipeline import Identification

MARGIN_S = 0.15
"""Time drawn before the first and after the last stance shown (s)."""

MARGINS = dict(left=0.07, right=0.985, bottom=0.06, top=0.965, hspace=0.42, wspace=0.18)
"""Fixed subplot margins (figure fractions) of the 11 x 8.5 in figure. Fixed rather than
``layout="tight"``, whose extra layout pass (every text measured once more) cost about a third of
the rendering time; the labels are fixed, so the margins need no measuring."""


def figure_identification(ident: Identification, n_stances: int = 3) -> Figure:
    """Stance detection (raw and filtered resultant GRF, threshold, detected stance and model
    contact) above the measured vs fitted leg force over ``n_stances`` stances."""
    d = ident.diagnostics
    if d is None:
        raise ValueError("this Identification carries no diagnostics to plot")
    cfg = ident.config
    sig, fit = d.signals, d.fit
    t = sig.t
    shown = d.stances[1:1 + n_stances]
    i0 = max(shown[0].a - int(MARGIN_S * ident.rate_hz), 0)
    i1 = min(shown[-1].b + int(MARGIN_S * ident.rate_hz), t.size)
    fig = Figure(figsize=(11, 8.5))
    FigureCanvasAgg(fig)
    fig.subplots_adjust(**MARGINS)
    grid = fig.add_gridspec(3, 2, height_ratios=(1, 1, 1.1))
    ax0 = fig.add_subplot(grid[0, :])
    ax1 = fig.add_subplot(grid[1, :], sharex=ax0)
    ax2, ax3 = fig.add_subplot(grid[2, 0]), fig.add_subplot(grid[2, 1])
    ax0.plot(t[i0:i1], sig.f_res_raw[i0:i1], color="0.6", lw=0.8, label="raw resultant GRF")
    ax0.plot(t[i0:i1], sig.f_res[i0:i1], color="k", lw=1, label="filtered resultant GRF")
    ax0.axhline(cfg.stance_threshold_n, color="r", ls="--", lw=0.8, label=f"{cfg.stance_threshold_n:g} N threshold")
    for j, s in enumerate(shown):
        ax0.axvspan(t[s.a], t[s.b - 1], color="tab:blue", alpha=0.15, label="stance (>= threshold)" if j == 0 else None)
        cm = np.flatnonzero(s.contact) + s.e0
        ax0.axvspan(t[cm[0]], t[cm[-1]], ymax=0.08, color="tab:orange", alpha=0.8,
                    label="contact in the model (l <= L0)" if j == 0 else None)
    ax0.set_ylim(-0.05 * sig.f_res[i0:i1].max(), 1.35 * sig.f_res[i0:i1].max())
    ax0.set_ylabel("GRF (N)")
    ax0.legend(loc="upper center", fontsize=7, ncol=3)
    ax0.set_title("stance detection")
    tt = np.concatenate([t[s.a:s.b] if cfg.filter_model else t[s.lo:s.hi] for s in d.stances])
    fitted = "fitted: Eq. 11" + (" + push" if cfg.push_term else "") + (", filter-matched" if cfg.filter_model else "")
    for j in range(1, 1 + n_stances):
        m = fit.seg == j
        ax1.plot(tt[m], fit.f_leg_n[m], color="k", lw=1, label="measured f_grf (GRF along the leg)" if j == 1 else None)
        ax1.plot(tt[m], fit.f_fit_n[m], color="tab:red", ls="--", lw=1, label=fitted if j == 1 else None)
    ax1.set_xlabel("time (s)")
    ax1.set_ylabel("leg force (N)")
    ax1.set_title(f"k = {ident.k_n_per_m:.0f} N/m, c = {ident.c_ns_per_m:.1f} N s/m, L0 = {ident.l0_m:.4f} m, "
                  f"f_push = {ident.f_push_n:.0f} N; R^2 = {ident.r2:.5f}, RMS = {ident.rms_n:.2f} N", fontsize=9)
    ax1.set_ylim(top=1.25 * fit.f_leg_n.max())
    ax1.legend(loc="upper center", fontsize=7, ncol=2)
    _residual_by_phase(ax2, ident)
    _force_length(ax3, ident)
    return fig


def _residual_by_phase(ax, ident: Identification) -> None:
    """Residual (measured - fitted leg force) against stance phase, all stances, with bin means."""
    fit = ident.diagnostics.fit
    if fit.phase is None:
        return
    r = fit.f_leg_n - fit.f_fit_n
    ax.plot(fit.phase, r, ",", color="0.6", alpha=0.5)
    if ident.residual_phase:
        ph, m, rms = np.array(ident.residual_phase).T
        ax.plot(ph, m, "o-", color="tab:red", ms=3, lw=1, label="bin mean")
        ax.plot(ph, rms, "s--", color="tab:blue", ms=3, lw=1, label="bin RMS")
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xlabel("stance phase (0 = touchdown, 1 = take-off at the 50 N threshold)")
    ax.set_ylabel("residual (N)")
    ax.set_title(f"residual by stance phase (all {int(fit.seg.max()) + 1} stances)", fontsize=9)
    ax.legend(loc="lower right", fontsize=7)  # (a fixed place: "best" searches all the points)


def _force_length(ax, ident: Identification) -> None:
    """Leg force against leg length (the force-length loop): measured and fitted, all stances."""
    fit = ident.diagnostics.fit
    ax.plot(fit.l_m, fit.f_leg_n, ",", color="k", alpha=0.4)
    ax.plot(fit.l_m, fit.f_fit_n, ",", color="tab:red", alpha=0.4)
    j = 1 if fit.seg.max() >= 1 else 0
    m = fit.seg == j
    ax.plot(fit.l_m[m], fit.f_leg_n[m], color="k", lw=1, label=f"measured (stance {j + 1})")
    ax.plot(fit.l_m[m], fit.f_fit_n[m], color="tab:red", lw=1, ls="--", label="fitted")
    ax.axvline(ident.l0_m, color="0.5", ls=":", lw=0.8, label=f"L0 = {ident.l0_m:.4f} m")
    ax.set_xlabel("leg length l = |COG - COP| (m)")
    ax.set_ylabel("leg force (N)")
    bounds = ", ".join(ident.active_bounds) if ident.active_bounds else "none"
    ax.set_title(f"force-length loop; active bounds: {bounds}", fontsize=9)
    ax.legend(loc="upper right", fontsize=7)  # (a fixed place: the loop runs from upper left to lower right)


def plot_identification(ident: Identification, path: str | Path, n_stances: int = 3) -> None:
    """Write :func:`figure_identification` as a PNG."""
    figure_identification(ident, n_stances).savefig(path, dpi=110)
