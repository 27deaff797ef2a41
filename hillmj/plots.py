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
from .plotstyle import guide_line, legend_outside, sequential_colors, series_styles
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
    """Overlay several simulations (e.g. the ten thesis lengths, or reference vs MuJoCo): more
    than four in the colours of a sequential map (they are usually ordered: lengths, loads,
    masses), named in a legend beside the top panel."""
    labelled = labels is not None and any(lab is not None for lab in labels)
    fig = Figure(figsize=(10.5 if labelled else 9, 8.5), constrained_layout=True)
    axs = fig.subplots(4, 1, sharex=True)
    labels = list(labels) if labels is not None else [None] * len(results)
    colors = (
        [st["color"] for st in series_styles(len(results))] if len(results) <= 4 else sequential_colors(len(results))
    )
    for r, lab, c in zip(results, labels, colors):
        axs[0].plot(r.t, r.q, color=c, label=lab)
        axs[0].plot(r.t, r.sigma, color=c, lw=0.8, ls=":")
        axs[1].plot(r.t, r.F_MTC, color=c)
        axs[2].plot(r.t, r.l_CE * 1e3, color=c)
        axs[2].plot(r.t, r.l_MTC * 1e3 - r.muscle.see.l_see0 * 1e3, color=c, ls="--", lw=0.8)
        axs[3].plot(r.t, r.v_CE, color=c)
    axs[0].set_ylabel("q (solid), σ (dotted) [-]")
    axs[1].set_ylabel("F_MTC [N]")
    axs[2].set_ylabel("l_CE (solid),\nl_MTC - l_SEE,0 (dashed) [mm]", fontsize=8)
    axs[3].set_ylabel("v_CE [m/s]")
    axs[3].set_xlabel("t [s]")
    if labelled:
        legend_outside(axs[0])
    r0 = results[0]
    for k, ev in enumerate(r0.events if len(results) == 1 else ()):
        for ax in axs:
            ax.axvline(ev.t, color="0.6", lw=0.6, ls="--", label="events" if k == 0 and ax is axs[0] else None)
    if len(results) == 1 and r0.events:
        legend_outside(axs[0])
    if title is None and len(results) == 1:
        phases = sorted({PHASE_NAMES[int(p)] for p in np.unique(r0.phase) if p >= 0})
        title = f"{r0.protocol.mode} ({r0.engine}), {r0.muscle.name}/{r0.muscle.variant}; phases: {', '.join(phases)}"
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def plot_slope_fields(fields: Sequence[SlopeField], suptitle: str | None = None) -> Figure:
    """Side-by-side direction fields with trajectories and equilibria (Figs 2.1, 2.3, 2.5, 2.7);
    the legend (direction field, trajectories, each equilibrium) sits under each panel."""
    fig = Figure(figsize=(4.4 * len(fields), 4.6), constrained_layout=True)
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
        ax.quiver(tt, yy, u / norm, v / norm, angles="xy", color="0.6", width=0.003, headwidth=3, pivot="mid",
                  scale=1.0 / (0.7 * dt), scale_units="x", label="direction field dy/dt")  # fmt: skip
        for k, (t, y) in enumerate(sf.trajectories):
            ax.plot(t, y, color="tab:blue", lw=1.2, label="trajectories" if k == 0 else None)
        kinds = {}
        for value, kind in sf.equilibria:
            kinds.setdefault(kind, []).append(value)
        for kind, values in kinds.items():  # one legend entry per kind, naming its equilibria
            c, ls = _KIND_STYLE.get(kind, ("k", "-"))
            for k, value in enumerate(values):
                label = f"{kind} equilibri{'a' if len(values) > 1 else 'um'}: " + ", ".join(f"{v:.4g}" for v in values)
                ax.axhline(value, color=c, ls=ls, lw=1.4, label=label if k == 0 else None)
        ax.set_xlim(sf.t[0], sf.t[-1])
        ax.set_ylim(sf.y[0], sf.y[-1])
        ax.set_xlabel("t [s]")
        ax.set_ylabel(sf.ylabel)
        ax.set_title(sf.title, fontsize=8)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14), frameon=False, ncol=1)
    if suptitle:
        fig.suptitle(suptitle, fontsize=10)
    return fig


def plot_phi_curves(phi: PhiCurves, l_ce_opt: float, title: str = "Phi(l_CE) (Eq 2.13)") -> Figure:
    """Fig 2.6: Φ(l_CE) for several MTC lengths (one colour each); solid σ = 0, dashed σ = 1;
    its zeros (the isometric equilibria) marked."""
    fig = Figure(figsize=(8, 4.5), constrained_layout=True)
    ax = fig.subplots()
    lengths = sorted({k[0] for k in phi.curves})
    sigmas = sorted({k[1] for k in phi.curves})
    colors = dict(zip(lengths, [st["color"] for st in series_styles(len(lengths))]))
    styles = dict(zip(sigmas, ["-", "--", "-.", ":"]))
    guide_line(ax)
    for (r, s), curve in sorted(phi.curves.items()):
        ax.plot(phi.l_ce / l_ce_opt, curve, ls=styles[s], color=colors[r], label=f"l_MTC = {r:g} l_ref, σ = {s:g}")
    roots = np.array([v for v in phi.roots.values() if np.isfinite(v)])
    if roots.size:
        ax.plot(roots / l_ce_opt, np.zeros_like(roots), "o", color="k", ms=4, label="Φ = 0: isometric equilibrium")
    ax.set_xlabel("l_CE / l_CE,opt [-]")
    ax.set_ylabel("Φ [N]")
    ax.set_ylim(-80, 80)
    legend_outside(ax)
    ax.set_title(title, fontsize=10)
    return fig


def plot_equilibrium_map(emap: EquilibriumMap, title: str = "Equilibrium CE lengths (Fig 2.8)") -> Figure:
    """Fig 2.8: l_CE*/l_CE,opt over σ, one panel per activation model, one colour per MTC length
    (named in the legend beside the panels); missing points have no equilibrium."""
    models = list(emap.l_ce_rel)
    fig = Figure(figsize=(4.2 * len(models) + 1.8, 4.5), constrained_layout=True)
    axs = np.atleast_1d(fig.subplots(1, len(models), sharey=True, squeeze=False)[0])
    colors = sequential_colors(len(emap.l_mtc_rel))
    for ax, name in zip(axs, models):
        arr = emap.l_ce_rel[name]
        guide_line(ax, 1.0)
        for i, (r, c) in enumerate(zip(emap.l_mtc_rel, colors)):
            none = "" if np.isfinite(arr[i]).any() else " (no equilibrium)"
            ax.plot(emap.sigma, arr[i], "o-", color=c, ms=4, lw=1.0, label=f"{r:g}{none}")
        ax.set_xlabel("σ [-]")
        ax.set_title(f"{name} activation", fontsize=9)
    axs[0].set_ylabel("l_CE* / l_CE,opt [-]")
    legend_outside(axs[-1], title="l_MTC / l_MTC,ref")
    fig.suptitle(title + ": isometric equilibria over the stimulation σ", fontsize=10)
    return fig
