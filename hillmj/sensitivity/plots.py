"""Figures of the sensitivity, estimation and design analyses (thesis Figs 3.1-3.5, 4.1-4.5, 5.6-5.9).

Each function takes result objects and returns a :class:`matplotlib.figure.Figure`; nothing
here writes files or touches pyplot's global state.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure

from ..plotstyle import (
    DATA_COLOR,
    bar_legend_handles,
    draw_ranked,
    draw_ranked_bars,
    guide_line,
    legend_below,
    legend_outside,
    parameter_styles,
    quantity_label,
    sequential_colors,
    series_styles,
)
from .activation import CH3_ROWS, ActivationSensitivity
from .estimation import Recording, SwitchingTimes
from .global_sa import SobolResult
from .local import LocalSensitivity
from .portraits import PORTRAITS, PortraitSet, reference_curves
from .tables import SensitivityTable, TableComparison, group_of

__all__ = [
    "plot_closed_forms",
    "plot_activation_panels",
    "plot_vbs_tsi",
    "plot_local_sensitivity",
    "plot_heatmap",
    "plot_comparison",
    "plot_phase_portraits",
    "plot_recordings",
    "plot_switching_times",
    "plot_se_traces",
]

_ROMAN = ("i", "ii", "iii", "iv")

TOP_K = 6
"""How many parameters the time-course figures draw as lines; the rest are a grey band."""


def _time_mean(a: np.ndarray) -> np.ndarray:
    """Mean over time (the last axis) of the finite values (0 where there is none)."""
    finite = np.isfinite(a)
    return np.where(finite, a, 0.0).sum(axis=-1) / np.maximum(finite.sum(axis=-1), 1)


def plot_closed_forms(t: np.ndarray, curves: Mapping[str, np.ndarray], tau: float) -> Figure:
    """Fig 3.1: S̃_σ, |S̃_τ| and S̃_q0 of the simplified Zajac model (Eqs 3.19-3.21)."""
    fig = Figure(figsize=(7, 3.5), constrained_layout=True)
    ax = fig.subplots()
    styles = series_styles(3)
    ax.plot(t / tau, curves["sigma"], label="S̃_σ (Eq 3.19)", **styles[0])
    ax.plot(t / tau, np.abs(curves["tau"]), label="|S̃_τ| (Eq 3.20)", **styles[1])
    ax.plot(t / tau, curves["q_init"], label="S̃_qZ,0 (Eq 3.21)", **styles[2])
    ax.set_xlabel("t / τ [-]")
    ax.set_ylabel("relative sensitivity of q [-]")
    legend_outside(ax)
    ax.set_title("Fig 3.1: simplified Zajac activation q' = (σ - q)/τ from q(0) = q_Z,0, closed forms", fontsize=9)
    return fig


def plot_activation_panels(panels: Mapping[str, Sequence[ActivationSensitivity]], title: str) -> Figure:
    """Figs 3.2/3.3: rows (i)-(iv), one column per variant, S̃_λ(t) of every parameter (each in
    its :mod:`hillmj.plotstyle` style, one legend beside the grid)."""
    variants = list(panels)
    fig = Figure(figsize=(4.2 * len(variants) + 1.6, 9), constrained_layout=True)
    axs = fig.subplots(len(CH3_ROWS), len(variants), sharex=True, squeeze=False)
    names = next(iter(panels.values()))[0].parameter_names
    styles = parameter_styles(names)
    for c, var in enumerate(variants):
        for r, res in enumerate(panels[var]):
            ax = axs[r, c]
            s = res.S_rel
            guide_line(ax)
            for j, name in enumerate(res.parameter_names):
                ax.plot(res.t, np.clip(s[:, j], -5, 5), lw=1.2, label=name, **styles[name])
            q_init, sigma = CH3_ROWS[r]
            ax.set_title(f"{var}, ({_ROMAN[r]}) q_init = {q_init:g}, σ = {sigma:g}", fontsize=8)
        axs[-1, c].set_xlabel("t [s]")
    for r in range(len(CH3_ROWS)):
        axs[r, 0].set_ylabel("S̃_λ(t) of q [-]")
    legend_outside(axs[0, -1], title="parameter λ")
    fig.suptitle(title + " (clipped to ±5)", fontsize=10)
    return fig


def plot_vbs_tsi(result: SobolResult, t: np.ndarray, title: str, *, k: int = TOP_K) -> Figure:
    """Figs 3.4/3.5: VBS_i(t) with their sum (left), TSI_i(t) (middle), each drawn for the ``k``
    parameters of largest time-averaged index with the rest as a grey band, and the
    time-averaged VBS and TSI of every parameter as a ranked bar chart (right)."""
    n = len(result.names)
    fig = Figure(figsize=(14, 5.2 + 0.1 * max(n - 10, 0)), constrained_layout=True)
    ax1, ax2, ax3 = fig.subplots(1, 3, width_ratios=(1, 1, 0.75))
    first, total = np.asarray(result.first, dtype=float), np.asarray(result.total, dtype=float)
    draw_ranked(ax1, t, first.T, result.names, k=k, measure=_time_mean(first))
    ax1.plot(t, np.nansum(first, axis=0), color="k", lw=1.0, ls=":",
             label="Σ_i VBS_i (below 1: interactions)")  # fmt: skip
    draw_ranked(ax2, t, total.T, result.names, k=k, measure=_time_mean(total))
    ax1.set_title(f"first-order index VBS_i(t), top {min(k, n)} by time average", fontsize=9)
    ax2.set_title(f"total index TSI_i(t), top {min(k, n)} by time average", fontsize=9)
    ax1.set_ylabel("VBS_i [-]")
    ax2.set_ylabel("TSI_i [-]")
    for ax in (ax1, ax2):
        ax.set_xlabel("t [s]")
        guide_line(ax)
        legend_below(ax, ncol=2)
    draw_ranked_bars(ax3, _time_mean(first), result.names, second=_time_mean(total), xlabel="time-averaged index [-]")
    ax3.set_title("all parameters, ranked", fontsize=9)
    legend_below(ax3, bar_legend_handles(("VBS_i, time average", "TSI_i, time average")), ncol=1)
    fig.suptitle(f"{title} (N = {result.n_used} base samples)", fontsize=10)
    return fig


def plot_local_sensitivity(
    result: LocalSensitivity, output: str = "F_MTC", *, floor: float = 0.0, title: str | None = None,
    k: int = TOP_K,
) -> Figure:  # fmt: skip
    """The output itself (top), S̃_λ(t) of the ``k`` parameters of largest max_t |S̃| with the
    rest as a grey band (bottom), and max_t |S̃| of every parameter as a ranked bar chart
    (right, the entries of Tables 5.2-5.5)."""
    fig = Figure(figsize=(12, 6.5), constrained_layout=True)
    grid = fig.add_gridspec(2, 2, height_ratios=(1, 2), width_ratios=(2.2, 1))
    ax0 = fig.add_subplot(grid[0, 0])
    ax1 = fig.add_subplot(grid[1, 0], sharex=ax0)
    ax2 = fig.add_subplot(grid[:, 1])
    ax0.plot(result.t, result.values[output], "k")  # the y label names it
    ax0.set_ylabel(quantity_label(output))
    ax0.tick_params(labelbottom=False)
    s = result.normalised(output, floor=floor)
    linf = result.linf(output, floor=floor)
    names = list(result.parameter_names)
    guide_line(ax1)
    draw_ranked(ax1, result.t, s, names, k=k, measure=linf)
    ax1.set_yscale("symlog", linthresh=0.1)
    ax1.set_ylabel(f"S̃_λ(t) of {output} [-]")
    ax1.set_xlabel("t [s]")
    ax1.set_title(f"top {min(k, len(names))} parameters by max_t |S̃_λ|", fontsize=9)
    legend_below(ax1, ncol=4)
    draw_ranked_bars(ax2, linf, names, xlabel=f"max_t |S̃_λ(t)| of {output} [-]")
    ax2.set_xscale("log")
    ax2.set_title("all parameters, ranked", fontsize=9)
    floor_note = f", normalised by max(|{output}|, {floor:g})" if floor > 0 else ""
    head = f"Local sensitivities S̃_λ = λ/{output}·∂{output}/∂λ (Eq 3.13){floor_note}"
    fig.suptitle(f"{title}: {head}" if title else head, fontsize=10)
    return fig


def plot_heatmap(tables: Mapping[str, SensitivityTable], title: str = "max_t |S̃_λ(t)| of F_MTC") -> Figure:
    """Tables 5.2-5.5 side by side as a heat map (log colour scale)."""
    modes = list(tables)
    widths = [len(tables[m].columns) for m in modes]
    fig = Figure(figsize=(3 + 0.55 * sum(widths), 8), constrained_layout=True)
    axs = fig.subplots(1, len(modes), squeeze=False, width_ratios=widths)[0]
    vals = np.concatenate([tables[m].values.ravel() for m in modes])
    pos = vals[np.isfinite(vals) & (vals > 0)]
    norm = LogNorm(vmin=max(pos.min(), 1e-3), vmax=pos.max())
    image = None
    for ax, mode in zip(axs, modes):
        t = tables[mode]
        image = ax.imshow(np.where(t.values > 0, t.values, np.nan), aspect="auto", cmap="viridis", norm=norm)
        ax.set_xticks(range(len(t.columns)), [f"{c:g}" if not isinstance(c, str) else c for c in t.columns],
                      rotation=90, fontsize=7)  # fmt: skip
        ax.set_xlabel(t.column_label if "[" in t.column_label or t.column_label == "contraction mode"
                      else f"{t.column_label} [-]", fontsize=8)  # fmt: skip
        ax.set_title(mode, fontsize=9)
        ax.set_yticks(range(len(t.parameter_names)),
                      [f"{group_of(n)}: {n}" for n in t.parameter_names] if ax is axs[0] else [""] * len(t.parameter_names),
                      fontsize=7)  # fmt: skip
    axs[0].set_ylabel("parameter λ (group: name)")
    bar = fig.colorbar(image, ax=list(axs), shrink=0.6)
    bar.set_label(f"{title} [-] (white: 0; darkest: ≤ {norm.vmin:.1e})", fontsize=8)
    fig.suptitle(f"Tables 5.2-5.5 as a heat map: {title} per experiment", fontsize=10)
    return fig


def plot_comparison(comparison: TableComparison, title: str) -> Figure:
    """hillmj against a reference table (the thesis, another engine): ours vs theirs, log-log."""
    fig = Figure(figsize=(7, 5), constrained_layout=True)
    ax = fig.subplots()
    ours, ref = comparison.ours.ravel(), comparison.reference.ravel()
    ok = comparison.agree.ravel()
    good = np.isfinite(ours) & np.isfinite(ref) & (ours > 0) & (ref > 0)
    ax.loglog(ref[good & ok], ours[good & ok], "o", ms=3, color="tab:blue",
              label=f"within {comparison.rel_tol:.0%} ({int((good & ok).sum())} cells)")  # fmt: skip
    ax.loglog(ref[good & ~ok], ours[good & ~ok], "x", ms=4, color="tab:red",
              label=f"outside ({int((good & ~ok).sum())} cells)")  # fmt: skip
    lim = [min(ref[good].min(), ours[good].min()), max(ref[good].max(), ours[good].max())]
    ax.loglog(lim, lim, "k", lw=0.6, label="equal (y = x)")
    ax.set_xlabel("reference: max_t |S̃_λ(t)| [-]")
    ax.set_ylabel("hillmj: max_t |S̃_λ(t)| [-]")
    legend_outside(ax, title="table cells")
    ax.set_title(title, fontsize=9)
    return fig


_AXES = {
    "force_length": ("l_MTC / l_MTC,ref [-]", "F_MTC [N]"),
    "force_velocity": ("v_CE [m/s]", "F_MTC [N]"),
    "force_see": ("l_SEE / l_MTC,ref [-]", "F_MTC [N]"),
    "sde": ("F_MTC [N]", "F_SDE [N]"),
}
_PORTRAIT_TITLES = {
    "force_length": "Fig 5.6: force-length phase portraits",
    "force_velocity": "Fig 5.7: force-velocity phase portraits",
    "force_see": "Fig 5.8: F_MTC over the SEE length",
    "sde": "Fig 5.9: SDE force over F_MTC",
}
_EXPERIMENT = {"isometric": "l_MTC / l_ref", "isotonic": "load", "quick_release": "mass", "concentric": "mass"}


def plot_phase_portraits(sets: Mapping[str, PortraitSet], kind: str) -> Figure:
    """Figs 5.6-5.9: one phase portrait per mode (each experiment of the mode's protocol set in
    a colour of a sequential map, named beside the panel) with the thesis' reference curve."""
    if kind not in PORTRAITS:
        raise ValueError(f"kind = {kind!r} is invalid: expected one of {', '.join(PORTRAITS)}")
    modes = list(sets)
    fig = Figure(figsize=(12, 8), constrained_layout=True)
    axs = np.atleast_1d(fig.subplots(2, 2).ravel())
    muscle = next(iter(sets.values())).results[0].muscle
    ref = reference_curves(muscle, kind)
    for ax, mode in zip(axs, modes):
        colors = sequential_colors(len(sets[mode].results))
        for r, lab, c in zip(sets[mode].results, sets[mode].labels, colors):
            lref = r.muscle.l_mtc_ref
            x, y = {
                "force_length": (r.l_MTC / lref, r.F_MTC),
                "force_velocity": (r.v_CE, r.F_MTC),
                "force_see": ((r.l_MTC - r.l_CE) / lref, r.F_MTC),
                "sde": (r.F_MTC, r.F_SDE),
            }[kind]
            ax.plot(x, y, lw=1, color=c, label=lab)
        if kind == "force_length":
            ax.plot(ref["x"], ref["passive"], "--", color=DATA_COLOR, lw=1.6, label="isometric equilibrium, σ = 0")
            ax.plot(ref["x"], ref["active"], "-", color=DATA_COLOR, lw=1.6, label="isometric equilibrium, σ = 1")
        else:
            ax.plot(ref["x"], ref["y"], "--", color=DATA_COLOR, lw=1.6, label="reference")
        if kind == "force_see":
            ax.axvline(muscle.see.l_see0 / muscle.l_mtc_ref, color="0.4", ls=":", lw=1.0, label="l_SEE,0 (slack)")
        ax.set_title(mode, fontsize=9)
        ax.set_xlabel(_AXES[kind][0])
        ax.set_ylabel(_AXES[kind][1])
        legend_outside(ax, title=_EXPERIMENT.get(mode, "experiment"))
    for ax in axs[len(modes) :]:
        ax.set_visible(False)
    fig.suptitle(f"{_PORTRAIT_TITLES[kind]} of the Ch 5 experiments ({muscle.name}/{muscle.variant})", fontsize=10)
    return fig


def _length_title(label: str) -> str:
    try:
        return f"l_MTC = {float(label):.2f} l_ref"
    except ValueError:
        return label


def plot_recordings(
    recordings: Sequence[Recording], models: Mapping[str, Sequence[np.ndarray]], title: str | None = None
) -> Figure:
    """Recordings (thick grey) and model forces (one style per model, one legend beside the
    grid) per recording, as in Fig 4.4; panels are titled by the MTC length."""
    n = len(recordings)
    cols = min(n, 5)
    rows = int(np.ceil(n / cols))
    fig = Figure(figsize=(3 * cols + 1.8, 2.6 * rows + 0.6), constrained_layout=True)
    axs = fig.subplots(rows, cols, squeeze=False)
    flat = axs.ravel()
    styles = series_styles(len(models))
    for k, rec in enumerate(recordings):
        ax = flat[k]
        ax.plot(rec.t, rec.force, color=DATA_COLOR, lw=2.2, label="recording")
        for (name, forces), st in zip(models.items(), styles):
            ax.plot(rec.t, forces[k], lw=1.1, label=name, **st)
        ax.set_title(_length_title(rec.label), fontsize=8)
        ax.tick_params(labelsize=7)
    for k in range(n):
        r, c = divmod(k, cols)
        if c == 0:
            flat[k].set_ylabel("F_MTC [N]", fontsize=8)
        if k + cols >= n:  # the lowest panel of its column
            flat[k].set_xlabel("t [s]", fontsize=8)
    legend_outside(flat[cols - 1], title="model")
    for ax in flat[n:]:
        ax.set_visible(False)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def plot_switching_times(t: np.ndarray, force: np.ndarray, st: SwitchingTimes, title: str | None = None) -> Figure:
    """A recording with its curvature-method switching times and EMD windows (Figs 4.1/4.2)."""
    fig = Figure(figsize=(9, 3.5), constrained_layout=True)
    ax = fig.subplots()
    ax.plot(t, force, "k", lw=1, label="recorded F_MTC")
    for k, (t0, emd, lab) in enumerate(((st.t_on, st.emd_on, "EMD_CC"), (st.t_off, st.emd_off, "EMD_EC"))):
        ax.axvline(t0, color="tab:blue", ls="--", lw=0.8, label="switching times t*_start, t*_end" if k == 0 else None)
        ax.axvspan(t0, t0 + emd, color=("tab:orange", "tab:purple")[k], alpha=0.3, label=f"{lab} = {emd * 1e3:.0f} ms")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("F_MTC [N]")
    head = (f"Curvature method (§4.2.2): t*_start = {st.t_on:.3f} s, t*_end = {st.t_off:.3f} s; EMD: time until "
            f"F_MTC has changed by {st.threshold:.3g} N")  # fmt: skip
    ax.set_title(f"{title}\n{head}" if title else head, fontsize=9)
    legend_outside(ax)
    return fig


def plot_se_traces(traces: Mapping[str, tuple[np.ndarray, np.ndarray, np.ndarray]]) -> Figure:
    """Fig 4.5: S̃_Se(t) (top) and the stimulations (bottom): label -> (t, S̃, σ)."""
    fig = Figure(figsize=(10, 5), constrained_layout=True)
    ax1, ax2 = fig.subplots(2, 1, sharex=True, height_ratios=(2, 1))
    for (lab, (t, s, sig)), st in zip(traces.items(), series_styles(len(traces))):
        ax1.plot(t, s, lw=1.1, label=lab, **st)
        ax2.plot(t, sig, lw=1.1, **st)
    guide_line(ax1)
    ax1.set_ylabel("S̃_Se(t) of F_MTC [-]")
    ax2.set_ylabel("σ [-]")
    ax2.set_xlabel("t [s]")
    legend_outside(ax1, title="stimulation (isometric)")
    ax1.set_title("Fig 4.5: sensitivity of F_MTC to the eccentric slope ratio S_e under three stimulations", fontsize=9)
    return fig
