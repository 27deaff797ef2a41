"""Figures of the thesis' worked examples (Ch 6, Ch 8). Each function takes result objects and
returns a :class:`matplotlib.figure.Figure`; nothing here writes files or touches pyplot state."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from ..plotstyle import DATA_COLOR, legend_outside, sequential_colors
from .dengue import DengueSolution
from .toy import ToySolution

__all__ = ["plot_toy_solutions", "plot_dengue"]


def plot_toy_solutions(
    solutions: Sequence[ToySolution], target, title: str | None = None, exact: Sequence[ToySolution] | None = None
) -> Figure:
    """Figs 6.2-6.7: state against the desired output (upper row) and control (lower row), one
    column per ω; the toy problems are dimensionless."""
    fig = Figure(figsize=(3.4 * len(solutions) + 1.6, 5), constrained_layout=True)
    axs = fig.subplots(2, len(solutions), sharex=True, squeeze=False)
    for j, s in enumerate(solutions):
        tt = np.linspace(s.t[0], s.t[-1], 1001)
        axs[0, j].plot(tt, target(tt), color=DATA_COLOR, lw=2.0, label="x̄ (desired)")
        step = max(1, s.t.size // 60)
        axs[0, j].plot(s.t[::step], s.x[::step], "o", ms=3, mfc="none", color="k", label=f"x* ({s.method})")
        axs[1, j].plot(s.t, s.sigma, "k--", lw=1.0, label=f"σ* ({s.method})")
        if exact is not None:
            axs[0, j].plot(exact[j].t, exact[j].x, color="tab:red", lw=0.8, label="x, exact optimum")
            axs[1, j].plot(exact[j].t, exact[j].sigma, color="tab:red", lw=0.8, label="σ, exact optimum")
        axs[0, j].set_title(f"ω = {s.omega:g}: J = {s.objective:.5g}", fontsize=9)
        axs[1, j].set_xlabel("t [-]")
    axs[0, 0].set_ylabel("x [-]")
    axs[1, 0].set_ylabel("σ [-]")
    legend_outside(axs[0, -1])
    legend_outside(axs[1, -1])
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def plot_dengue(solutions: Sequence[DengueSolution]) -> Figure:
    """Figs 8.1-8.6: infective host and vector, the two controls (one colour per weight ω,
    named beside the panels), and J^x, J^u over ω."""
    fig = Figure(figsize=(12.5, 6.5), constrained_layout=True)
    axs = fig.subplots(2, 3)
    t = solutions[0].solution.t
    colors = sequential_colors(len(solutions))
    for s, c in zip(solutions, colors):
        lab = f"{s.omega:.0e}"
        axs[0, 0].plot(t, s.solution.states[:, 1], color=c, label=lab)
        axs[0, 1].plot(t, s.solution.states[:, 4], color=c, label=lab)
        axs[1, 0].plot(t, s.solution.controls[:, 0], color=c, label=lab)
        axs[1, 1].plot(t, s.solution.controls[:, 1], color=c, label=lab)
    om = np.array([s.omega for s in solutions])
    axs[0, 2].semilogx(om, [s.j_x for s in solutions], "ko-", label="J^x, optimal u")
    axs[0, 2].axhline(solutions[0].j_x_uncontrolled, color=DATA_COLOR, ls="--", label="J^x, u = 0")
    axs[1, 2].semilogx(om, [s.j_u for s in solutions], "ks-", label="J^u = ω/2 ‖u‖²")
    labels = ("infective hosts I_h [ind]", "infective vectors I_v [ind]", "J^x = ½‖I_h‖² + ½‖I_v‖² [ind²·month]",
              "vaccination rate u_1 [1/month]", "fogging rate u_2 [1/month]", "J^u [ind²·month]")  # fmt: skip
    for ax, lab in zip(axs.ravel(), labels):
        ax.set_ylabel(lab, fontsize=8)
    handles, names = axs[0, 0].get_legend_handles_labels()
    fig.legend(handles, names, loc="outside lower center", ncol=len(names), title="weight ω", fontsize=7,
               title_fontsize=7, frameon=False)  # fmt: skip
    for ax in axs[:, 2]:
        legend_outside(ax)
    for ax in axs[1, :2]:
        ax.set_xlabel("t [month]")
    for ax in axs[:, 2]:
        ax.set_xlabel("ω [-]")
    fig.suptitle(
        "Dengue model (thesis Ch 8, Figs 8.1-8.6): optimal vaccination and fogging over 10 months", fontsize=10
    )
    return fig
