"""Figures of the reconstruction. Each function takes result objects and returns a
:class:`matplotlib.figure.Figure`; nothing here writes files or touches pyplot state."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure

from ..plotstyle import DATA_COLOR, legend_outside, method_style
from ..recordings import Recording
from .problem import ReconstructionResult

__all__ = ["plot_reconstruction", "plot_reconstruction_grid", "plot_activation_comparison"]


def plot_reconstruction(
    results: Sequence[ReconstructionResult], recording: Recording | None = None, title: str | None = None
) -> Figure:
    """σ* of each method against the true σ̄, and the recorded against the reconstructed output
    (the layout of Figs 7.1/7.2, 7.5/7.6, 9.2; for a concentric lift also the MTC velocity, Fig 9.3)."""
    results = list(results)
    r0 = results[0]
    concentric = r0.mode == "concentric"
    fig = Figure(figsize=(10, 8.5 if concentric else 6.5), constrained_layout=True)
    axs = fig.subplots(3 if concentric else 2, 1, sharex=True)
    truth = None if recording is None else recording.sigma
    if truth is not None:
        axs[0].plot(r0.t, truth, color=DATA_COLOR, lw=3.0, label="σ̄ (true)")
    scale, unit = (1.0, "N") if not concentric else (1e3, "mm")
    axs[1].plot(r0.t, r0.target * scale, color=DATA_COLOR, lw=2.5, label="recorded")
    banded = [r for r in results if r.band is not None]
    for r in banded[:1]:  # one band (the first method's): several would hide each other
        b = r.band
        c = method_style(r.method)[0]
        axs[0].fill_between(r.t, b.lower, b.upper, color=c, alpha=0.18, lw=0,
                            label=f"{r.method}: {100 * b.level:.0f} % band ({1e3 * b.window_s:.0f} ms mean)")  # fmt: skip
        undetermined = ~b.identified
        if np.any(undetermined):
            # a strip under the axis where the recording does not determine σ to ± the tolerance
            axs[0].fill_between(r.t, -0.05, -0.01, where=undetermined, color="0.35", lw=0, step="mid",
                                label=f"σ not determined to ±{b.tolerance:g}")  # fmt: skip
    for r in results:
        c, ls, lw = method_style(r.method)
        lab = f"{r.method}: J = {r.objective.total:.4g}"
        axs[0].plot(r.t, r.sigma, color=c, ls=ls, lw=lw, label=lab)
        axs[1].plot(r.t, r.output * scale, color=c, ls=ls, lw=lw, label=f"{r.method} (replayed on {r.engine})")
        if concentric:
            axs[2].plot(r.t, np.gradient(r.output, r.t) * 1e3, color=c, ls=ls, lw=lw, label=r.method)
        if r.method == "asm" and "sigma_coarse_optimum" in r.details:
            axs[0].plot(r.t, np.clip(r.details["sigma_coarse_optimum"], 0, 1), color="tab:red", lw=0.7, alpha=0.5,
                        label="asm: coarse optimum σ̂*")  # fmt: skip
    if concentric:
        axs[2].plot(r0.t, np.gradient(r0.target, r0.t) * 1e3, color=DATA_COLOR, lw=2.5, label="recorded", zorder=0)
        axs[2].set_ylabel("dl_MTC/dt [mm/s]")
        legend_outside(axs[2])
    axs[0].set_ylabel("σ [-]")
    axs[0].set_ylim(-0.05, 1.1)
    axs[1].set_ylabel(("F_MTC" if not concentric else "l_MTC") + f" [{unit}]")
    axs[-1].set_xlabel("t [s]")
    for ax in axs[:2]:
        legend_outside(ax)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def plot_reconstruction_grid(
    results: Mapping[str, Sequence[ReconstructionResult]],
    recordings: Mapping[str, Recording] | None = None,
    title: str | None = None,
) -> Figure:
    """Outputs and σ* of several recordings side by side (Figs 7.3/7.4, 7.5/7.6, 8.7/8.8): one
    column per recording (labelled by its key; more than five wrap into further rows),
    recorded vs replayed output above, σ of every method against the truth (grey) below."""
    labels = list(results)
    cols = min(len(labels), 5)
    blocks = -(-len(labels) // cols)
    fig = Figure(figsize=(2.5 * cols + 2.4, 5.0 * blocks + 0.4), constrained_layout=True)
    axs = fig.subplots(2 * blocks, cols, sharex=False, squeeze=False)
    for j, label in enumerate(labels):
        b, c0 = divmod(j, cols)
        top, low = axs[2 * b, c0], axs[2 * b + 1, c0]
        res = list(results[label])
        r0 = res[0]
        scale, unit = (1.0, "F_MTC [N]") if r0.output_name == "force_N" else (1e3, "l_MTC [mm]")
        top.plot(r0.t, r0.target * scale, color=DATA_COLOR, lw=2.0, label="recorded")
        if recordings is not None and recordings[label].sigma is not None:
            low.plot(r0.t, recordings[label].sigma, color=DATA_COLOR, lw=2.0, label="σ̄ (true)")
        band_of = next((r for r in res if r.band is not None), None)
        if band_of is not None:
            low.fill_between(r0.t, band_of.band.lower, band_of.band.upper, color=method_style(band_of.method)[0],
                             alpha=0.18, lw=0, label=f"{band_of.method}: {100 * band_of.band.level:.0f} % band")  # fmt: skip
        for r in res:
            c, ls, lw = method_style(r.method)
            top.plot(r.t, r.output * scale, color=c, ls=ls, lw=lw, label=r.method)
            low.plot(r.t, r.sigma, color=c, ls=ls, lw=lw, label=r.method)
        top.set_title(label, fontsize=8)
        top.set_ylabel(unit, fontsize=8)
        low.set_ylim(-0.05, 1.1)
        low.set_xlabel("t [s]", fontsize=8)
        if c0 == 0:
            low.set_ylabel("σ [-]")
        for ax in (top, low):
            ax.tick_params(labelsize=7)
    for j in range(len(labels), blocks * cols):  # the empty places of the last row
        b, c0 = divmod(j, cols)
        axs[2 * b, c0].set_visible(False)
        axs[2 * b + 1, c0].set_visible(False)
    # one legend per row kind with every method of any column (a column may lack one)
    for row in (0, 1):
        entries = {}
        for b in range(blocks):
            for ax in axs[2 * b + row]:
                for h, lab in zip(*ax.get_legend_handles_labels()):
                    entries.setdefault(lab, h)
        legend_outside(axs[row, cols - 1], list(entries.values()), list(entries))
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def plot_activation_comparison(
    plateaus: Mapping[str, Sequence[float]], lengths: Sequence[float], variants: Mapping[str, str]
) -> Figure:
    """Plateau σ* over the MTC length per activation model (``plateaus["zajac"]``,
    ``plateaus["hatze"]``; ``variants`` names each model's variant), against the true σ = 1."""
    fig = Figure(figsize=(8.5, 3.6), constrained_layout=True)
    ax = fig.subplots()
    for key, marker in (("zajac", "o"), ("hatze", "s")):
        ax.plot(lengths, plateaus[key], marker=marker, label=f"{key} ({variants[key]})")
    ax.axhline(1.0, color="0.6", ls="--", label="σ̄ (true)")
    ax.set_xlabel("l_MTC / l_ref [-]")
    ax.set_ylabel("plateau σ* (0.3-0.7 s) [-]")
    ax.set_ylim(0, 1.1)
    legend_outside(ax, fontsize=8)
    ax.set_title("Reconstructed stimulation by activation model (artefact recordings)", fontsize=9)
    return fig
