"""Figures of the thesis' worked examples (Ch 6, Ch 8). Each function takes result objects and
returns a :class:`matplotlib.figure.Figure`; nothing here writes files or touches pyplot state."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from .dengue import DengueSolution
from .toy import ToySolution

__all__ = ["plot_toy_solutions", "plot_dengue"]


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
