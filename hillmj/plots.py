"""Figures of simulations and of the Ch 2 stability analysis. Each function takes result objects
and returns a :class:`matplotlib.figure.Figure`; the analyses draw their own in their packages'
``plots`` modules (:mod:`hillmj.sensitivity.plots`, :mod:`hillmj.reconstruction.plots`,
:mod:`hillmj.examples.plots`).

No function here writes files or touches global pyplot state: callers save figures where
they choose (``fig.savefig(path)``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from .dynamics import PHASE_NAMES
from .simulate import SimulationResult
from .stability import EquilibriumMap, PhiCurves, SlopeField

__all__ = [
    "plot_simulation",
    "plot_simulations",
    "plot_slope_fields",
    "plot_phi_curves",
    "plot_equilibrium_map",
]

_KIND_STYLE = {"stable": ("tab:green", "-"), "unstable": ("tab:red", "--"), "semi-stable": ("tab:orange", ":")}


def plot_simulation(result: SimulationResult, title: str | None = None) -> Figure:
    """Stimulation/activity, forces, lengths and velocities of one simulation."""
    return plot_simulations([result], title=title)


def plot_simulations(
    results: Sequence[SimulationResult], labels: Sequence[str] | None = None, title: str | None = None
) -> Figure:
    """Overlay several simulations (e.g. the ten thesis lengths, or reference vs MuJoCo)."""
    fig = Figure(figsize=(9, 8), constrained_layout=True)
    axs = fig.subplots(4, 1, sharex=True)
    labels = list(labels) if labels is not None else [None] * len(results)
    for r, lab in zip(results, labels):
        line = axs[0].plot(r.t, r.q, label=lab)[0]
        axs[0].plot(r.t, r.sigma, color=line.get_color(), lw=0.8, ls=":")
        axs[1].plot(r.t, r.F_MTC, color=line.get_color())
        axs[2].plot(r.t, r.l_CE * 1e3, color=line.get_color())
        axs[2].plot(r.t, r.l_MTC * 1e3 - r.muscle.see.l_see0 * 1e3, color=line.get_color(), ls="--", lw=0.8)
        axs[3].plot(r.t, r.v_CE, color=line.get_color())
    axs[0].set_ylabel("q (solid), σ (dotted)")
    axs[1].set_ylabel("F_MTC [N]")
    axs[2].set_ylabel("l_CE (solid),\nl_MTC - l_SEE,0 (dashed) [mm]")
    axs[3].set_ylabel("v_CE [m/s]")
    axs[3].set_xlabel("t [s]")
    if any(lab is not None for lab in labels):
        axs[0].legend(fontsize=7, ncol=min(5, len(results)))
    r0 = results[0]
    for ev in r0.events if len(results) == 1 else ():
        for ax in axs:
            ax.axvline(ev.t, color="0.6", lw=0.6, ls="--")
    if title is None and len(results) == 1:
        phases = sorted({PHASE_NAMES[int(p)] for p in np.unique(r0.phase) if p >= 0})
        title = f"{r0.protocol.mode} ({r0.engine}), {r0.muscle.name}/{r0.muscle.variant}; phases: {', '.join(phases)}"
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def plot_slope_fields(fields: Sequence[SlopeField], suptitle: str | None = None) -> Figure:
    """Side-by-side direction fields with trajectories and equilibria (Figs 2.1, 2.3, 2.5, 2.7)."""
    fig = Figure(figsize=(4.2 * len(fields), 3.8), constrained_layout=True)
    axs = np.atleast_1d(fig.subplots(1, len(fields), squeeze=False)[0])
    for ax, sf in zip(axs, fields):
        tt, yy = np.meshgrid(sf.t, sf.y)
        dt = (sf.t[-1] - sf.t[0]) / max(len(sf.t) - 1, 1)
        dy = (sf.y[-1] - sf.y[0]) / max(len(sf.y) - 1, 1)
        # unit arrows in axis-normalised coordinates
        u = np.ones_like(sf.dydt) / dt
        v = sf.dydt / dy
        norm = np.hypot(u, v)
        norm[norm == 0] = 1.0
        ax.quiver(tt, yy, u / norm, v / norm, angles="xy", color="0.55", width=0.003, headwidth=3, pivot="mid",
                  scale=1.0 / (0.7 * dt), scale_units="x")  # fmt: skip
        for t, y in sf.trajectories:
            ax.plot(t, y, color="tab:blue", lw=1.2)
        for value, kind in sf.equilibria:
            c, ls = _KIND_STYLE.get(kind, ("k", "-"))
            ax.axhline(value, color=c, ls=ls, lw=1.2, label=f"{kind}: {value:.4g}")
        ax.set_xlim(sf.t[0], sf.t[-1])
        ax.set_ylim(sf.y[0], sf.y[-1])
        ax.set_xlabel("t [s]")
        ax.set_ylabel(sf.ylabel)
        ax.set_title(sf.title, fontsize=8)
        if sf.equilibria:
            ax.legend(fontsize=7, loc="best")
    if suptitle:
        fig.suptitle(suptitle, fontsize=10)
    return fig


def plot_phi_curves(phi: PhiCurves, l_ce_opt: float, title: str = "Phi(l_CE) (Eq 2.13)") -> Figure:
    """Fig 2.6: Φ(l_CE) for several MTC lengths; lower curve σ = 1, upper σ = 0."""
    fig = Figure(figsize=(6, 4), constrained_layout=True)
    ax = fig.subplots()
    styles = ["-", "--", ":", "-."]
    lengths = sorted({k[0] for k in phi.curves})
    for (r, s), curve in sorted(phi.curves.items()):
        ls = styles[lengths.index(r) % len(styles)]
        ax.plot(phi.l_ce / l_ce_opt, curve, ls=ls, color="k" if s == max(k[1] for k in phi.curves) else "0.5",
                label=f"l_MTC={r:g} l_ref, sigma={s:g}")  # fmt: skip
        root = phi.roots[(r, s)]
        if np.isfinite(root):
            ax.plot(root / l_ce_opt, 0.0, "o", color="tab:red", ms=4)
    ax.axhline(0.0, color="0.7", lw=0.8)
    ax.set_xlabel("l_CE / l_CE,opt")
    ax.set_ylabel("Phi [N]")
    ax.set_ylim(-80, 80)
    ax.legend(fontsize=7)
    ax.set_title(title, fontsize=10)
    return fig


def plot_equilibrium_map(emap: EquilibriumMap, title: str = "Equilibrium CE lengths (Fig 2.8)") -> Figure:
    """Fig 2.8: l_CE*/l_CE,opt vs σ for each MTC length; one marker style per activation."""
    fig = Figure(figsize=(6.5, 4.5), constrained_layout=True)
    ax = fig.subplots()
    markers = [("o", "full"), ("o", "none"), ("s", "full"), ("s", "none")]
    for k, (name, arr) in enumerate(emap.l_ce_rel.items()):
        mk, fill = markers[k % len(markers)]
        for i, r in enumerate(emap.l_mtc_rel):
            ax.plot(emap.sigma, arr[i], color="0.6", ls="--", lw=0.7)
            ax.plot(emap.sigma, arr[i], mk, fillstyle=fill, color="k", ms=5, label=name if i == 0 else None)
            finite = np.isfinite(arr[i])
            if finite.any():
                j = int(np.flatnonzero(finite)[-1])
                ax.annotate(f"{r:g}", (emap.sigma[j], arr[i, j]), textcoords="offset points", xytext=(6, 0), fontsize=7)
    ax.set_xlabel("sigma")
    ax.set_ylabel("l_CE* / l_CE,opt")
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=10)
    return fig
