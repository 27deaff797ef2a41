"""Figures of the control layer. Each function takes result objects and returns a
:class:`matplotlib.figure.Figure`; nothing here writes files or touches pyplot state."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure

from ..recordings import Recording
from .dengue import DengueSolution
from .reconstruct import ReconstructionResult
from .toy import ToySolution

__all__ = [
    "plot_reconstruction",
    "plot_reconstruction_grid",
    "plot_toy_solutions",
    "plot_dengue",
]

_STYLE = {
    "ocp": ("k", "-", 1.6),
    "direct": ("tab:blue", "--", 1.2),
    "asm": ("tab:red", "-.", 1.2),
    "rl": ("tab:green", ":", 1.4),
}


def _style(method: str):
    return _STYLE.get(method, ("tab:purple", ":", 1.2))


def plot_reconstruction(
    results: Sequence[ReconstructionResult], recording: Recording | None = None, title: str | None = None
) -> Figure:
    """σ* of each method against the true σ̄, and the recorded against the reconstructed output
    (the layout of Figs 7.1/7.2, 7.5/7.6, 9.2; for a concentric lift also the MTC velocity, Fig 9.3)."""
    results = list(results)
    r0 = results[0]
    concentric = r0.mode == "concentric"
    fig = Figure(figsize=(8, 8.5 if concentric else 6.5), constrained_layout=True)
    axs = fig.subplots(3 if concentric else 2, 1, sharex=True)
    truth = None if recording is None else recording.sigma
    if truth is not None:
        axs[0].plot(r0.t, truth, color="0.65", lw=3.0, label="σ̄ (true)")
    scale, unit = (1.0, "N") if not concentric else (1e3, "mm")
    axs[1].plot(r0.t, r0.target * scale, color="0.65", lw=2.5, label="recorded")
    for r in results:
        c, ls, lw = _style(r.method)
        lab = f"{r.method}: J = {r.objective.total:.4g}"
        axs[0].plot(r.t, r.sigma, color=c, ls=ls, lw=lw, label=lab)
        axs[1].plot(r.t, r.output * scale, color=c, ls=ls, lw=lw, label=f"{r.method} (replayed on {r.engine})")
        if concentric:
            axs[2].plot(r.t, np.gradient(r.output, r.t) * 1e3, color=c, ls=ls, lw=lw, label=r.method)
        if r.method == "asm" and "sigma_coarse_optimum" in r.details:
            axs[0].plot(r.t, np.clip(r.details["sigma_coarse_optimum"], 0, 1), color="tab:red", lw=0.7, alpha=0.5,
                        label="asm: coarse optimum σ̂*")  # fmt: skip
    if concentric:
        axs[2].plot(r0.t, np.gradient(r0.target, r0.t) * 1e3, color="0.65", lw=2.5, label="recorded", zorder=0)
        axs[2].set_ylabel("dl_MTC/dt [mm/s]")
        axs[2].legend(fontsize=7)
    axs[0].set_ylabel("σ")
    axs[0].set_ylim(-0.05, 1.1)
    axs[1].set_ylabel(("F_MTC" if not concentric else "l_MTC") + f" [{unit}]")
    axs[-1].set_xlabel("t [s]")
    for ax in axs[:2]:
        ax.legend(fontsize=7, loc="best")
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def plot_reconstruction_grid(
    results: Mapping[str, Sequence[ReconstructionResult]],
    recordings: Mapping[str, Recording] | None = None,
    title: str | None = None,
) -> Figure:
    """Outputs and σ* of several recordings side by side (Figs 7.3/7.4, 7.5/7.6, 8.7/8.8): one
    column per recording (labelled by its key), recorded vs replayed output above, σ of every
    method against the truth (grey) below."""
    labels = list(results)
    fig = Figure(figsize=(2.3 * len(labels) + 1, 5.4), constrained_layout=True)
    axs = fig.subplots(2, len(labels), sharex=False, squeeze=False)
    for j, label in enumerate(labels):
        res = list(results[label])
        r0 = res[0]
        scale, unit = (1.0, "F_MTC [N]") if r0.output_name == "force_N" else (1e3, "l_MTC [mm]")
        axs[0, j].plot(r0.t, r0.target * scale, color="0.65", lw=2.0, label="recorded")
        if recordings is not None and recordings[label].sigma is not None:
            axs[1, j].plot(r0.t, recordings[label].sigma, color="0.65", lw=2.0, label="true σ")
        for r in res:
            c, ls, lw = _style(r.method)
            axs[0, j].plot(r.t, r.output * scale, color=c, ls=ls, lw=lw, label=r.method)
            axs[1, j].plot(r.t, r.sigma, color=c, ls=ls, lw=lw, label=r.method)
        axs[0, j].set_title(label, fontsize=8)
        axs[0, j].set_ylabel(unit, fontsize=8)
        axs[1, j].set_ylim(-0.05, 1.1)
        axs[1, j].set_xlabel("t [s]", fontsize=8)
        for ax in axs[:, j]:
            ax.tick_params(labelsize=7)
    axs[1, 0].set_ylabel("σ")
    axs[0, 0].legend(fontsize=6)
    axs[1, 0].legend(fontsize=6)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def plot_toy_solutions(
    solutions: Sequence[ToySolution], target, title: str | None = None, exact: Sequence[ToySolution] | None = None
) -> Figure:
    """Figs 6.2-6.7: state against the desired output (upper row) and control (lower row), one
    column per ω."""
    fig = Figure(figsize=(3.4 * len(solutions), 5), constrained_layout=True)
    axs = fig.subplots(2, len(solutions), sharex=True, squeeze=False)
    for j, s in enumerate(solutions):
        tt = np.linspace(s.t[0], s.t[-1], 1001)
        axs[0, j].plot(tt, target(tt), color="0.6", lw=2.0, label="x̄")
        step = max(1, s.t.size // 60)
        axs[0, j].plot(s.t[::step], s.x[::step], "o", ms=3, mfc="none", color="k", label=f"x ({s.method})")
        axs[1, j].plot(s.t, s.sigma, "k--", lw=1.0, label="σ")
        if exact is not None:
            axs[0, j].plot(exact[j].t, exact[j].x, color="tab:red", lw=0.8, label="exact")
            axs[1, j].plot(exact[j].t, exact[j].sigma, color="tab:red", lw=0.8)
        axs[0, j].set_title(f"ω = {s.omega:g}: J = {s.objective:.5g}", fontsize=9)
        axs[1, j].set_xlabel("t")
    axs[0, 0].set_ylabel("x")
    axs[1, 0].set_ylabel("σ")
    axs[0, 0].legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def plot_dengue(solutions: Sequence[DengueSolution]) -> Figure:
    """Figs 8.1-8.6: infective host and vector, the two controls, and J^x, J^u over ω."""
    fig = Figure(figsize=(11, 6.5), constrained_layout=True)
    axs = fig.subplots(2, 3)
    t = solutions[0].solution.t
    for s in solutions:
        lab = f"ω = {s.omega:.0e}"
        axs[0, 0].plot(t, s.solution.states[:, 1], label=lab)
        axs[0, 1].plot(t, s.solution.states[:, 4], label=lab)
        axs[1, 0].plot(t, s.solution.controls[:, 0], label=lab)
        axs[1, 1].plot(t, s.solution.controls[:, 1], label=lab)
    om = np.array([s.omega for s in solutions])
    axs[0, 2].semilogx(om, [s.j_x for s in solutions], "ko-", label="J^x")
    axs[0, 2].axhline(solutions[0].j_x_uncontrolled, color="0.6", ls="--", label="J^x, u = 0")
    axs[1, 2].semilogx(om, [s.j_u for s in solutions], "ks-", label="J^u")
    for ax, lab in zip(axs.ravel(), ("I_h", "I_v", "J^x", "u_1 (vaccination)", "u_2 (fogging)", "J^u")):
        ax.set_ylabel(lab)
        ax.legend(fontsize=6)
    for ax in axs[1, :2]:
        ax.set_xlabel("t [month]")
    axs[1, 2].set_xlabel("ω")
    fig.suptitle("Dengue model (thesis Ch 8): optimal vaccination and fogging", fontsize=10)
    return fig
