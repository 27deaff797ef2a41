"""Figures of the sensitivity, estimation and design analyses (thesis Figs 3.1-3.5, 4.1-4.5, 5.6-5.9).

Each function takes result objects and returns a :class:`matplotlib.figure.Figure`; nothing
here writes files or touches pyplot's global state.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure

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


def plot_closed_forms(t: np.ndarray, curves: Mapping[str, np.ndarray], tau: float) -> Figure:
    """Fig 3.1: S̃_σ, |S̃_τ| and S̃_q0 of the simplified Zajac model (Eqs 3.19-3.21)."""
    fig = Figure(figsize=(6, 3.5), constrained_layout=True)
    ax = fig.subplots()
    ax.plot(t / tau, curves["sigma"], label="S̃_σ (3.19)")
    ax.plot(t / tau, np.abs(curves["tau"]), "--", label="|S̃_τ| (3.20)")
    ax.plot(t / tau, curves["q_init"], "-.", label="S̃_qZ,0 (3.21)")
    ax.set_xlabel("t / τ")
    ax.set_ylabel("relative sensitivity")
    ax.legend()
    return fig


def plot_activation_panels(panels: Mapping[str, Sequence[ActivationSensitivity]], title: str) -> Figure:
    """Figs 3.2/3.3: rows (i)-(iv), one column per variant, S̃_λ(t) of every parameter."""
    variants = list(panels)
    fig = Figure(figsize=(4.5 * len(variants), 9), constrained_layout=True)
    axs = fig.subplots(len(CH3_ROWS), len(variants), sharex=True, squeeze=False)
    for c, var in enumerate(variants):
        for r, res in enumerate(panels[var]):
            ax = axs[r, c]
            s = res.S_rel
            for j, name in enumerate(res.parameter_names):
                ax.plot(res.t, np.clip(s[:, j], -5, 5), lw=1, label=name)
            q_init, sigma = CH3_ROWS[r]
            ax.set_title(f"{var}, ({_ROMAN[r]}) q_init = {q_init:g}, σ = {sigma:g}", fontsize=8)
            ax.axhline(0, color="0.7", lw=0.5)
        axs[-1, c].set_xlabel("t [s]")
    axs[0, 0].legend(fontsize=6, ncol=2)
    fig.suptitle(title + " (clipped to ±5)", fontsize=10)
    return fig


def plot_vbs_tsi(result: SobolResult, t: np.ndarray, title: str) -> Figure:
    """Figs 3.4/3.5: VBS_i(t) with their sum (left) and TSI_i(t) (right)."""
    fig = Figure(figsize=(10, 4), constrained_layout=True)
    ax1, ax2 = fig.subplots(1, 2, sharey=True)
    for i, name in enumerate(result.names):
        ax1.plot(t, result.first[i], label=name)
        ax2.plot(t, result.total[i], label=name)
    ax1.plot(t, np.nansum(result.first, axis=0), "k:", label="Σ VBS")
    ax1.set_title("VBS_i(t)")
    ax2.set_title("TSI_i(t)")
    for ax in (ax1, ax2):
        ax.set_xlabel("t [s]")
    ax1.legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    return fig


def plot_local_sensitivity(result: LocalSensitivity, output: str = "F_MTC", *, floor: float = 0.0) -> Figure:
    """S̃_λ(t) of one output for every parameter, with the output itself."""
    fig = Figure(figsize=(9, 6), constrained_layout=True)
    ax0, ax1 = fig.subplots(2, 1, sharex=True, height_ratios=(1, 2))
    ax0.plot(result.t, result.values[output], "k")
    ax0.set_ylabel(output)
    s = result.normalised(output, floor=floor)
    for j, name in enumerate(result.parameter_names):
        ax1.plot(result.t, s[:, j], lw=1, label=name)
    ax1.set_yscale("symlog", linthresh=0.1)
    ax1.set_ylabel(f"S̃ of {output}")
    ax1.set_xlabel("t [s]")
    ax1.legend(fontsize=6, ncol=4)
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
        ax.set_title(f"{mode}\n{t.column_label}", fontsize=8)
        ax.set_yticks(range(len(t.parameter_names)),
                      [f"{group_of(n)}: {n}" for n in t.parameter_names] if ax is axs[0] else [""] * len(t.parameter_names),
                      fontsize=7)  # fmt: skip
    fig.colorbar(image, ax=list(axs), shrink=0.6)
    fig.suptitle(title, fontsize=10)
    return fig


def plot_comparison(comparison: TableComparison, title: str) -> Figure:
    """hillmj against a reference table (the thesis, another engine): ours vs theirs, log-log."""
    fig = Figure(figsize=(5.5, 5), constrained_layout=True)
    ax = fig.subplots()
    ours, ref = comparison.ours.ravel(), comparison.reference.ravel()
    ok = comparison.agree.ravel()
    good = np.isfinite(ours) & np.isfinite(ref) & (ours > 0) & (ref > 0)
    ax.loglog(ref[good & ok], ours[good & ok], "o", ms=3, label=f"within {comparison.rel_tol:.0%}")
    ax.loglog(ref[good & ~ok], ours[good & ~ok], "x", ms=4, color="tab:red", label="outside")
    lim = [min(ref[good].min(), ours[good].min()), max(ref[good].max(), ours[good].max())]
    ax.loglog(lim, lim, "k", lw=0.6)
    ax.set_xlabel("reference")
    ax.set_ylabel("hillmj")
    ax.legend()
    ax.set_title(title, fontsize=9)
    return fig


_AXES = {
    "force_length": ("l_MTC / l_MTC,ref", "F_MTC [N]"),
    "force_velocity": ("v_CE [m/s]", "F_MTC [N]"),
    "force_see": ("l_SEE / l_MTC,ref", "F_MTC [N]"),
    "sde": ("F_MTC [N]", "F_SDE [N]"),
}


def plot_phase_portraits(sets: Mapping[str, PortraitSet], kind: str) -> Figure:
    """Figs 5.6-5.9: one phase portrait per mode with the thesis' reference curve."""
    if kind not in PORTRAITS:
        raise ValueError(f"kind = {kind!r} is invalid: expected one of {', '.join(PORTRAITS)}")
    modes = list(sets)
    fig = Figure(figsize=(10, 8), constrained_layout=True)
    axs = np.atleast_1d(fig.subplots(2, 2).ravel())
    muscle = next(iter(sets.values())).results[0].muscle
    ref = reference_curves(muscle, kind)
    for ax, mode in zip(axs, modes):
        for r, lab in zip(sets[mode].results, sets[mode].labels):
            lref = r.muscle.l_mtc_ref
            x, y = {
                "force_length": (r.l_MTC / lref, r.F_MTC),
                "force_velocity": (r.v_CE, r.F_MTC),
                "force_see": ((r.l_MTC - r.l_CE) / lref, r.F_MTC),
                "sde": (r.F_MTC, r.F_SDE),
            }[kind]
            ax.plot(x, y, lw=1, label=lab)
        if kind == "force_length":
            ax.plot(ref["x"], ref["passive"], "--", color="0.5", label="passive")
            ax.plot(ref["x"], ref["active"], "-", color="0.5", label="active")
        else:
            ax.plot(ref["x"], ref["y"], "--", color="0.5", label="reference")
        if kind == "force_see":
            ax.axvline(muscle.see.l_see0 / muscle.l_mtc_ref, color="0.6", ls=":")
        ax.set_title(mode, fontsize=9)
        ax.set_xlabel(_AXES[kind][0])
        ax.set_ylabel(_AXES[kind][1])
        ax.legend(fontsize=6, ncol=2)
    return fig


def plot_recordings(recordings: Sequence[Recording], models: Mapping[str, Sequence[np.ndarray]]) -> Figure:
    """Recordings (grey) and model forces (one colour per model) as in Fig 4.4."""
    n = len(recordings)
    cols = min(n, 5)
    rows = int(np.ceil(n / cols))
    fig = Figure(figsize=(3 * cols, 2.6 * rows), constrained_layout=True)
    axs = np.atleast_1d(fig.subplots(rows, cols, squeeze=False).ravel())
    for k, rec in enumerate(recordings):
        ax = axs[k]
        ax.plot(rec.t, rec.force, color="0.6", lw=0.8, label="data")
        for name, forces in models.items():
            ax.plot(rec.t, forces[k], lw=1, label=name)
        ax.set_title(rec.label, fontsize=8)
        ax.set_xlabel("t [s]", fontsize=7)
    axs[0].legend(fontsize=6)
    for ax in axs[n:]:
        ax.set_visible(False)
    return fig


def plot_switching_times(t: np.ndarray, force: np.ndarray, st: SwitchingTimes) -> Figure:
    """A recording with its curvature-method switching times and EMD windows (Figs 4.1/4.2)."""
    fig = Figure(figsize=(8, 3.5), constrained_layout=True)
    ax = fig.subplots()
    ax.plot(t, force, "k", lw=1)
    for t0, emd, lab in ((st.t_on, st.emd_on, "EMD_CC"), (st.t_off, st.emd_off, "EMD_EC")):
        ax.axvline(t0, color="tab:blue", ls="--", lw=0.8)
        ax.axvspan(t0, t0 + emd, color="tab:orange", alpha=0.3, label=f"{lab} = {emd * 1e3:.0f} ms")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("F_MTC [N]")
    ax.set_title(f"t*_start = {st.t_on:.3f} s, t*_end = {st.t_off:.3f} s", fontsize=9)
    ax.legend(fontsize=7)
    return fig


def plot_se_traces(traces: Mapping[str, tuple[np.ndarray, np.ndarray, np.ndarray]]) -> Figure:
    """Fig 4.5: S̃_Se(t) (top) and the stimulations (bottom): label -> (t, S̃, σ)."""
    fig = Figure(figsize=(8, 5), constrained_layout=True)
    ax1, ax2 = fig.subplots(2, 1, sharex=True, height_ratios=(2, 1))
    for lab, (t, s, sig) in traces.items():
        line = ax1.plot(t, s, lw=1, label=lab)[0]
        ax2.plot(t, sig, lw=1, color=line.get_color())
    ax1.set_ylabel("S̃_Se of F_MTC")
    ax2.set_ylabel("σ")
    ax2.set_xlabel("t [s]")
    ax1.legend(fontsize=7)
    return fig
