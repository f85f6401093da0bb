"""The identification's picture: stance detection and measured vs fitted leg force (PNG)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .pipeline import Identification

MARGIN_S = 0.15
"""Time drawn before the first and after the last stance shown (s)."""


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
    fig = Figure(figsize=(9, 6.5), layout="tight")
    FigureCanvasAgg(fig)
    ax0, ax1 = fig.subplots(2, 1, sharex=True)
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
    return fig


def plot_identification(ident: Identification, path: str | Path, n_stances: int = 3) -> None:
    """Write :func:`figure_identification` as a PNG."""
    figure_identification(ident, n_stances).savefig(path, dpi=110)
