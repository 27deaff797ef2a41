"""What ``hillmj sensitivity`` and ``hillmj estimate`` write: the analyses of thesis Ch 3-5 run,
tabulated and drawn. The analyses themselves return result objects and never write files; the
functions here write through :class:`hillmj.io.OutputDir`, check every name they will write
before any work starts, and return the names written."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ..equilibrium import find_equilibrium
from ..io import OutputDir
from ..params import Muscle
from ..presets import parameter_values
from ..protocols import Isometric
from ..recordings import Recording, write_recording
from ..simulate import simulate
from ..stimulation import Stimulation
from . import activation as A
from . import global_sa as G
from . import tables as T
from .design import rectangle_wave, se_design_search
from .estimation import (
    bundled_experiments,
    experiment_from_recording,
    fit_parameters,
    switching_times,
    twin_experiment,
    twin_recordings,
)
from .local import finite_difference_sensitivities, forward_sensitivities
from .plots import (
    plot_activation_panels,
    plot_closed_forms,
    plot_comparison,
    plot_heatmap,
    plot_local_sensitivity,
    plot_phase_portraits,
    plot_recordings,
    plot_se_traces,
    plot_switching_times,
    plot_vbs_tsi,
)
from .portraits import PORTRAITS, chapter5_simulations, damping_deviation
from .rig import engine_columns, engine_comparison, rig_sensitivity_table
from .thesis_values import CH3

__all__ = [
    "write_local",
    "write_tables",
    "write_portraits",
    "write_activation",
    "write_global",
    "write_switching_times",
    "write_fit",
    "write_twin",
    "write_se_design",
]

TABLE_NUMBERS = {"isometric": "5_2", "isotonic": "5_3", "quick_release": "5_4", "concentric": "5_5"}
"""The thesis table of each contraction mode."""


# ------------------------------------------------------------------------------------------
# hillmj sensitivity


def write_local(
    out: OutputDir,
    muscle: Muscle,
    protocol,
    parameters: Sequence[str] | None,
    *,
    method: str = "forward",
    initial: str = "equilibrium",
    output: str = "F_MTC",
    dt: float = 1e-3,
) -> list[str]:
    """S̃_λ(t) of one experiment (forward sensitivities or central differences): normalised and
    raw columns, max_t |S̃| per parameter and the figure. The normalisation floor is F_max/100
    outside the isometric mode (a slack SEE makes S̃ unbounded there)."""
    names = ["local_sensitivity.csv", "local_sensitivity_raw.csv", "local_linf.csv", "local_sensitivity.png"]
    out.check(names)
    run = forward_sensitivities if method == "forward" else finite_difference_sensitivities
    res = run(muscle, protocol, parameters, initial=initial, dt=dt)
    floor = 0.0 if protocol.mode == "isometric" else muscle.ce.f_max / 100
    out.write_csv(names[0], res.as_columns(output, floor=floor))
    out.write_csv(names[1], res.as_columns(output, normalised=False))
    out.write_csv(names[2], {"parameter": list(res.parameter_names), "linf": res.linf(output, floor=floor)})
    out.write_figure(names[3], plot_local_sensitivity(res, output, floor=floor, title=_experiment(muscle, protocol)))
    return names


def _experiment(muscle: Muscle, protocol) -> str:
    """A figure title's experiment: mode, its set-up and the muscle."""
    setup = f"l_MTC = {protocol.l_mtc_rel:g} l_ref"
    if protocol.mode == "isotonic":
        setup += f", load {protocol.load:g} N"
    elif protocol.mode in ("quick_release", "concentric"):
        setup += f", mass {protocol.mass * 1e3:g} g"
    return f"{protocol.mode} ({setup}), {muscle.name}/{muscle.variant}"


def write_tables(
    out: OutputDir,
    muscle: Muscle,
    modes: Sequence[str],
    *,
    parameters: Sequence[str] | None = None,
    initial: str = "equilibrium",
    method: str = "forward",
    dt: float = 1e-3,
    engine: str = "reference",
    rel_step: float = 1e-4,
    rig_timestep: float | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    store: str | None = None,
) -> list[str]:
    """Tables 5.2-5.6 of ``modes`` (some of :data:`hillmj.sensitivity.tables.MODES`) with the
    thesis' values, the heat map and (isometric) the Table 5.2 verdict; with
    ``engine="mujoco"`` also the same tables through the MuJoCo rigs next to the reference."""
    names = [f"table_{TABLE_NUMBERS[m]}.csv" for m in modes] + ["table_5_6.csv", "tables.md", "heatmap.png"]
    if "isometric" in modes:
        names += ["table_5_2_vs_thesis.csv", "table_5_2_vs_thesis.png"]
    out.check(names)
    from ..progress import progress_bar

    tables = {}
    for mode in progress_bar(modes, desc="Ch 5 tables", unit="mode"):
        tables[mode] = T.sensitivity_table(muscle, mode, parameters=parameters, initial=initial, dt=dt,
                                           method=method)  # fmt: skip
        out.write_csv(f"table_{TABLE_NUMBERS[mode]}.csv", tables[mode].as_columns())
    t56 = T.row_maxima(tables)
    out.write_csv("table_5_6.csv", t56.as_columns())
    md = ["# Chapter 5 sensitivity tables (hillmj; the thesis' value in parentheses, * outside 10 %)", ""]
    for mode in modes:
        title = f"Table {TABLE_NUMBERS[mode].replace('_', '.')} ({mode}, columns {tables[mode].column_label})"
        md += [T.table_markdown(tables[mode], T.compare_with_thesis(tables[mode]), title=title), ""]
    md += [T.table_markdown(t56, digits=4, title="Table 5.6 (row maxima)"), ""]
    out.write_text("tables.md", "\n".join(md))
    out.write_figure("heatmap.png", plot_heatmap(tables))
    if "isometric" in modes:
        comp = T.compare_with_thesis(tables["isometric"])
        rows = comp.cells()
        region = set(T.TABLE_5_2_ACCEPTANCE)
        tab = tables["isometric"]
        out.write_csv("table_5_2_vs_thesis.csv", {
            "parameter": [r[0] for r in rows],
            "l_mtc_rel": np.array([r[1] for r in rows]),
            "hillmj": np.array([r[2] for r in rows]),
            "thesis": np.array([r[3] for r in rows]),
            "within_10pct": np.array([bool(comp.agree[tab.parameter_names.index(r[0]), tab.columns.index(r[1])])
                                      for r in rows]),
            "acceptance_region": np.array([(r[0], r[1]) in region for r in rows]),
            "t_max_s": np.array([tab.argmax_time[tab.parameter_names.index(r[0]), tab.columns.index(r[1])]
                                 for r in rows]),
            "reason": [T.TABLE_5_2_DEVIATIONS.get((r[0], r[1]), "") for r in rows],
        })  # fmt: skip
        out.write_figure(
            "table_5_2_vs_thesis.png",
            plot_comparison(
                comp, "Table 5.2 (isometric, every parameter and length): hillmj vs the thesis (reference)"
            ),
        )
    if engine == "mujoco":
        names += _rig_tables(out, muscle, modes, tables, parameters=parameters, rel_step=rel_step,
                             timestep=rig_timestep, dt=dt, workers=workers, scheduler=scheduler, store=store)  # fmt: skip
    return names


def _rig_tables(out: OutputDir, muscle: Muscle, modes, tables, *, parameters, rel_step, timestep, dt, workers,
                scheduler, store) -> list[str]:  # fmt: skip
    """The same tables through the MuJoCo rigs, and one table of both engines."""
    names = [f"table_{TABLE_NUMBERS[m]}_mujoco.csv" for m in modes] + ["engines.csv", "engines.md"]
    out.check(names)
    comparisons = []
    for mode in modes:
        rig = rig_sensitivity_table(muscle, mode, parameters=parameters, rel_step=rel_step, timestep=timestep, dt=dt,
                                    workers=workers, scheduler=scheduler, store=store, progress=True)  # fmt: skip
        out.write_csv(f"table_{TABLE_NUMBERS[mode]}_mujoco.csv", rig.as_columns())
        comparisons.append(engine_comparison(tables[mode], rig))
    out.write_csv("engines.csv", engine_columns(comparisons))
    md = ["# Ch 5 sensitivities: MuJoCo rigs (central differences of the transducer force) vs the reference",
          "", "Cells read `mujoco (reference)`; * marks a difference above 10 %.", ""]  # fmt: skip
    for mode, comp in zip(modes, comparisons):
        rig_table = T.SensitivityTable(mode, comp.columns, comp.parameter_names, comp.ours, comp.ours * 0,
                                       tables[mode].floor, "central_difference", "equilibrium", "mujoco")  # fmt: skip
        md += [T.table_markdown(rig_table, comp, title=f"{mode}: {int(comp.agree.sum())}/{comp.agree.size} cells within 10 %"),
               ""]  # fmt: skip
    out.write_text("engines.md", "\n".join(md))
    return names


def write_portraits(out: OutputDir, muscle: Muscle, modes: Sequence[str], *, dt: float = 1e-3) -> list[str]:
    """Figs 5.6-5.9 (the phase portraits of the force-length, force-velocity, SEE and SDE
    relations over the Ch 5 experiments) and Table 5.1 (the damping's deviation)."""
    figs = {"force_length": "fig5_6", "force_velocity": "fig5_7", "force_see": "fig5_8", "sde": "fig5_9"}
    names = [f"{figs[k]}_{k}.png" for k in PORTRAITS] + ["table_5_1.csv"]
    out.check(names)
    sets = chapter5_simulations(muscle, list(modes), dt=dt)
    for k in PORTRAITS:
        out.write_figure(f"{figs[k]}_{k}.png", plot_phase_portraits(sets, k))
    dev = damping_deviation(sets)
    out.write_csv("table_5_1.csv", {"mode": list(dev), "linf_N": np.array([v[0] for v in dev.values()]),
                                    "mean_l1_N": np.array([v[1] for v in dev.values()])})  # fmt: skip
    return names


def write_activation(out: OutputDir) -> list[str]:
    """Ch 3 on the activation ODEs alone: Fig 3.1 (closed forms), Figs 3.2/3.3 (Zajac's and
    Hatze's relative sensitivities), the second-order extremes and Hatze's ratios."""
    names = ["fig3_1.png", "fig3_2_zajac.png", "fig3_3_hatze.png", "closed_forms.csv",
             "second_order_extremes.csv", "hatze_ratios.csv"]  # fmt: skip
    out.check(names)
    tau = 1 / 40
    t = np.linspace(0, 6 * tau, 601)
    cf = A.simplified_zajac(t, 1.0, tau, 0.05)
    out.write_figure("fig3_1.png", plot_closed_forms(t, cf, tau))
    out.write_csv("closed_forms.csv", {"time_s": t, **{f"S_rel_{k}" if k != "q" else "q": v for k, v in cf.items()}})
    for model, sets, fname, head in (
        ("zajac", A.CH3_ZAJAC, "fig3_2_zajac.png", "Fig 3.2: Zajac activation (Λ_Z, Eq 3.22)"),
        ("hatze", A.CH3_HATZE, "fig3_3_hatze.png", "Fig 3.3: Hatze activation (Λ_H, Eq 3.23)"),
    ):
        panels = {v: [A.chapter3_sensitivities(model, v, r) for r in range(4)] for v in sets}
        out.write_figure(fname, plot_activation_panels(panels, f"{head}: relative sensitivities S̃_λ(t) of q"))
    rows = []
    for model in ("zajac", "hatze"):
        for (i, j), (lo, arg_lo, hi, arg_hi) in A.second_order_extremes(model).items():
            rows.append(
                (model, f"{i},{j}", lo, f"{arg_lo[0]} row {arg_lo[1] + 1}", hi, f"{arg_hi[0]} row {arg_hi[1] + 1}")
            )
    out.write_csv("second_order_extremes.csv", {
        "model": [r[0] for r in rows], "pair": [r[1] for r in rows], "min": np.array([r[2] for r in rows]),
        "argmin": [r[3] for r in rows], "max": np.array([r[4] for r in rows]), "argmax": [r[5] for r in rows],
    })  # fmt: skip
    ratios = []
    for lrel in (1.0, 0.5):
        params = dict(A.CH3_HATZE["nu=3"], l_ce_rel=lrel, q_init=0.2, sigma=0.4)
        res = A.activation_sensitivities("hatze", params, np.linspace(0, 0.5, 51))
        s = res.S_rel[-1]
        ratios.append((lrel, s[res.index("l_ce_rel")] / s[res.index("sigma")], s[res.index("l_ce_rel")] /
                       s[res.index("l_rho")] if abs(s[res.index("l_rho")]) > 1e-12 else np.inf))  # fmt: skip
    out.write_csv("hatze_ratios.csv", {
        "l_ce_rel": np.array([r[0] for r in ratios]),
        "S_l_over_S_sigma": np.array([r[1] for r in ratios]),
        "S_l_over_S_l_rho": np.array([r[2] for r in ratios]),
        "thesis_S_l_over_S_sigma": np.full(2, CH3["hatze_ratio_l_over_sigma"]),
        "thesis_S_l_over_S_l_rho": np.full(2, CH3["hatze_ratio_l_over_l_rho"]),
    })  # fmt: skip
    return names


def write_global(
    out: OutputDir,
    model: str,
    *,
    muscle: Muscle | None = None,
    protocol=None,
    parameters: Sequence[str] | None = None,
    fraction: float = 0.1,
    dt: float = 1e-3,
    n: int = 256,
    scheme: str = "thesis",
    seed: int = 0,
    bootstrap: int = 0,
    workers: int | None = None,
    scheduler: str | None = None,
    store: str | None = None,
) -> list[str]:
    """VBS/TSI (Eq 3.15) of the activation ODEs (``model`` ``"zajac"``/``"hatze"``, Table 3.1's
    box) or of the muscle (``"muscle"``: ``muscle`` on ``protocol``, ±``fraction`` around its
    parameters, F_MTC sampled every max(dt, 10 ms))."""
    names = ["vbs_tsi.csv", "vbs_tsi.png", "global_setup.json"]
    out.check(names)
    if model == "muscle":
        problem = G.muscle_problem(muscle, parameters, fraction=fraction)
        t = np.arange(protocol.t_span[0], protocol.t_span[1] + 1e-9, max(dt, 0.01))
        response = G.MuscleResponse(muscle, problem.names, protocol, tuple(t))
        title = f"VBS/TSI of F_MTC, {_experiment(muscle, protocol)}, parameters uniform in ±{fraction:g} of nominal"
    else:
        problem = G.table_3_1_problem(model)
        t = np.linspace(0.0, 0.3, 61)
        response = G.ActivationResponse(model, tuple(t))
        title = f"VBS/TSI of q, {model} activation alone (Figs 3.4/3.5), parameters uniform in Table 3.1's box"
    res, design, _ = G.sobol_analysis(
        response, problem, n, seed=seed, scheme=scheme, n_bootstrap=bootstrap,
        workers=workers, scheduler=scheduler, store=store, progress=True,
    )  # fmt: skip
    out.write_csv("vbs_tsi.csv", res.as_columns(t))
    out.write_figure("vbs_tsi.png", plot_vbs_tsi(res, t, title))
    out.write_json("global_setup.json", {
        "model": model, "parameters": list(problem.names), "lower": problem.lower, "upper": problem.upper,
        "n": n, "scheme": scheme, "evaluations": design.n_evaluations, "seed": seed,
        "base_samples_used": res.n_used,
    })  # fmt: skip
    return names


# ------------------------------------------------------------------------------------------
# hillmj estimate


def write_switching_times(
    out: OutputDir, recordings: Sequence[tuple[Path, Recording]], *, f_max: float, smooth: float | None = None
) -> list[str]:
    """t*_start, t*_end and the EMDs of force recordings (curvature method, §4.2.2), each
    given with the file it was read from, and a figure per recording."""
    if not recordings:
        raise ValueError("no recordings given: pass --recording FILE")
    names = ["switching_times.csv"] + [f"switching_{path.stem}.png" for path, _ in recordings]
    out.check(names)
    rows = []
    for (path, rec), fig_name in zip(recordings, names[1:]):
        st = switching_times(rec.t, rec.force, f_max=f_max, smooth=smooth)
        rows.append((path.name, st))
        out.write_figure(fig_name, plot_switching_times(rec.t, rec.force, st, title=path.name))
    out.write_csv("switching_times.csv", {
        "recording": [r[0] for r in rows],
        "t_start_s": np.array([r[1].t_on for r in rows]), "t_end_s": np.array([r[1].t_off for r in rows]),
        "emd_cc_s": np.array([r[1].emd_on for r in rows]), "emd_ec_s": np.array([r[1].emd_off for r in rows]),
        "threshold_N": np.array([r[1].threshold for r in rows]),
    })  # fmt: skip
    return names


def write_fit(
    out: OutputDir,
    muscle: Muscle,
    recordings: Sequence[Recording],
    parameters: Sequence[str],
    *,
    stimulation: str = "curvature",
    f_max: float,
    smooth: float | None = None,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    max_nfev: int = 60,
) -> list[str]:
    """A least-squares estimate of ``parameters`` from isometric recordings (Eq 4.8), their
    residuals before and after, and the fitted traces."""
    if not recordings:
        raise ValueError("no recordings given: pass --recording FILE[@L_MTC_REL]")
    names = ["fit_parameters.csv", "fit_residuals.csv", "fit.json", "fit.png", "params.json"]
    out.check(names)
    recs = [experiment_from_recording(rec, stimulation=stimulation, f_max=f_max, smooth=smooth) for rec in recordings]
    from ..progress import progress_bar

    with progress_bar(desc="model evaluations", unit="eval") as bar:
        fit = fit_parameters(muscle, recs, list(parameters), bounds=dict(bounds or {}), max_nfev=max_nfev,
                             progress=lambda k, cost: (bar.update(1), bar.set_postfix(cost=f"{cost:.4g}")))  # fmt: skip
    out.write_csv("fit_parameters.csv", fit.as_columns())
    out.write_json("params.json", parameter_values(fit.muscle))  # what --params reads back
    labels = [r.label for r in recs]
    out.write_csv("fit_residuals.csv", {
        "recording": labels, "start_N": np.array([fit.start_residual_norms[k] for k in labels]),
        "fit_N": np.array([fit.residual_norms[k] for k in labels]),
    })  # fmt: skip
    out.write_json("fit.json", {
        "success": fit.success, "message": fit.message, "evaluations": fit.n_evaluations, "rms_N": fit.rms,
        "condition": fit.condition, "active_bounds": list(fit.active_bounds),
        "switching_times": {r.label: list(map(float, r.protocol.get_stimulation().times)) for r in recs},
    })  # fmt: skip
    models = {
        "start": [simulate(muscle, r.protocol, t_eval=r.t).F_MTC for r in recs],
        "fit": [simulate(fit.muscle, r.protocol, t_eval=r.t).F_MTC for r in recs],
    }
    out.write_figure("fit.png", plot_recordings(recs, models, title=(
        f"Least-squares fit of {', '.join(parameters)} (Eq 4.8) to {len(recs)} isometric recordings, "
        f"{muscle.name}/{muscle.variant}: start and fitted model")))  # fmt: skip
    return names


def write_twin(
    out: OutputDir,
    *,
    synthetic: bool = False,
    noise: float = 0.05,
    seed: int = 0,
    artefacts: bool = False,
    quick: bool = False,
) -> list[str]:
    """The twin experiment: Models 1-5b refitted to the bundled Model 5b recordings (or new
    synthetic ones), the Table 4.1 analogue, the recovery of Λ_D,H plus R_SE and ν_des, and
    the recordings used (``quick``: three lengths)."""
    if synthetic:
        recs = twin_recordings(noise=noise, seed=seed, artefacts=artefacts)
    else:
        recs = bundled_experiments("artefact" if artefacts else "clean")
    if quick:
        recs = [r for r in recs if r.label in ("0.91", "1.00", "1.06")]
    names = ["table_4_1.csv", "table_4_1.md", "recovery.csv", "recovery_model5b.csv", "twin_fits.png"]
    names += [f"recordings/recording_{r.label}.{ext}" for r in recs for ext in ("csv", "json")]
    out.check(names)
    from ..progress import progress_bar

    with progress_bar(total=7, desc="twin experiment", unit="model") as bar:
        tw = twin_experiment(recs, progress=lambda name: (bar.set_postfix(model=name), bar.update(1)))
    cols = tw.table_4_1()
    out.write_csv("table_4_1.csv", cols)
    models = [k for k in cols if k != "l_mtc_rel"]
    md = ["| l_MTC/l_ref | " + " | ".join(models) + " |", "|---|" + "---|" * len(models)]
    for i, lab in enumerate(cols["l_mtc_rel"]):
        md.append(f"| {lab} | " + " | ".join(f"{cols[m][i]:.2f}" for m in models) + " |")
    out.write_text("table_4_1.md", "\n".join(md) + "\n")
    out.write_csv("recovery.csv", tw.recovery("recovery"))
    out.write_csv("recovery_model5b.csv", tw.recovery("model5b"))
    for rec in recs:
        write_recording(out, f"recordings/recording_{rec.label}", rec.recording)
    fitted = {k: [simulate(f.muscle, r.protocol, t_eval=r.t).F_MTC for r in recs] for k, f in tw.fits.items()
              if k != "recovery"}  # fmt: skip
    source = "synthetic" if synthetic else "bundled"
    out.write_figure("twin_fits.png", plot_recordings(recs, fitted, title=(
        f"Twin experiment (Table 4.1): {', '.join(fitted)} fitted to {len(recs)} {source} isometric Model 5b "
        f"recordings{' with artefacts' if artefacts else ''}, F_MTC over time")))  # fmt: skip
    return names


def write_se_design(
    out: OutputDir, muscle: Muscle, *, quick: bool = False, workers: int | None = None, scheduler: str | None = None
) -> list[str]:
    """The rectangle-wave stimulations maximising the S_e sensitivity (§4.3.4) over a grid of
    amplitudes, frequencies, means and lengths (``quick``: a coarse grid), with the norms
    stated and the traces of the best design, the thesis' σ_R* and the pulse."""
    names = ["se_design.csv", "se_design.md", "se_traces.png"]
    out.check(names)
    grid = (
        {"amplitudes": (0.1, 0.2, 0.4), "frequencies": (1.0, 2.0, 4.0), "means": (0.2, 0.5), "lengths": (0.94, 1.03)}
        if quick
        else {"amplitudes": (0.05, 0.1, 0.2, 0.3, 0.4), "frequencies": (1.0, 2.0, 3.0, 4.0, 6.0, 10.0),
              "means": (0.1, 0.2, 0.3, 0.5, 0.7), "lengths": (0.85, 0.88, 0.91, 0.94, 0.97, 1.0, 1.03, 1.06, 1.08, 1.1)}
    )  # fmt: skip
    res = se_design_search(muscle, workers=workers, scheduler=scheduler, progress=True, **grid)
    out.write_csv("se_design.csv", res.as_columns())
    lines = [
        "# S_e experiment design (thesis §4.3.4)", "",
        f"Norms of S̃_Se(t) on [0, 1.6] s sampled every 1 ms ({res.n_samples} samples): L∞ = max |S̃|, "
        "L2 = (∫ S̃² dt)^½ (continuous), L2_discrete = (Σ S̃(t_k)²)^½. A continuous L2 cannot exceed "
        f"L∞·√1.6 = {math.sqrt(1.6):.3f}·L∞, so the thesis' 0.76 next to L∞ 0.117 is a discrete norm.", "",
        "| design | a_R | f_R [Hz] | d_R | l_MTC/l_ref | L∞ | L2 | L2_discrete |", "|---|---|---|---|---|---|---|---|",
    ]  # fmt: skip
    for lab, n in (("best L∞", res.best_linf), ("best L2 among best L∞", res.best_l2)):
        lines.append(f"| {lab} | {n.amplitude:g} | {n.frequency:g} | {n.mean:g} | {n.l_mtc_rel:g} | {n.linf:.4f} | "
                     f"{n.l2:.4f} | {n.l2_discrete:.4f} |")  # fmt: skip
    for n in res.reference:
        lines.append(f"| pulse σ̄ | - | - | - | {n.l_mtc_rel:g} | {n.linf:.4f} | {n.l2:.4f} | {n.l2_discrete:.4f} |")
    lines.append("| thesis σ_R* | 0.2 | 2 | 0.5 | 1.03 | 0.117 | 0.76 (?) | - |")
    out.write_text("se_design.md", "\n".join(lines) + "\n")
    traces = {}
    b = res.best_l2
    for lab, stim, rel, s0 in (
        (f"best: a={b.amplitude:g}, f={b.frequency:g} Hz, d={b.mean:g}, at {b.l_mtc_rel:g} l_ref", rectangle_wave(b.amplitude, b.frequency, b.mean), b.l_mtc_rel, b.mean),
        ("thesis σ_R*: a=0.2, f=2 Hz, d=0.5, at 1.03 l_ref", rectangle_wave(0.2, 2.0, 0.5), 1.03, 0.5),
        (f"pulse σ̄ at {b.l_mtc_rel:g} l_ref", Stimulation.pulse(0.1, 1.1), b.l_mtc_rel, 0.0),
    ):  # fmt: skip
        protocol = Isometric(l_mtc_rel=rel, stimulation=stim)
        eq = find_equilibrium(muscle, protocol.initial_length(muscle), s0)
        r = forward_sensitivities(
            muscle, protocol, ["s_e"], initial="fixed", initial_state=(eq.q, eq.l_ce, eq.l_mtc, 0)
        )
        traces[lab] = (r.t, r.normalised("F_MTC")[:, 0], stim(r.t))
    out.write_figure("se_traces.png", plot_se_traces(traces))
    return names
