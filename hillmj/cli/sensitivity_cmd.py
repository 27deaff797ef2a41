"""``hillmj sensitivity``: local and global sensitivity analyses (thesis Ch 3 and 5), CSV/PNG/Markdown out.

Analyses (the first argument):

* ``local``       S̃_λ(t) of one experiment (forward sensitivity equations or central differences)
* ``tables``      Tables 5.2-5.6 with the thesis' values, the heat map, the Table 5.2 verdict;
                  ``--engine mujoco`` adds the same tables through the MuJoCo rigs (central
                  differences of the transducer force) next to the reference in one table
* ``portraits``   Figs 5.6-5.9 and Table 5.1
* ``activation``  Ch 3: Figs 3.1-3.3, the second-order extremes, Hatze's ratios
* ``global``      VBS/TSI (Eq 3.15) of the activation ODEs (Table 3.1) or of the muscle (±range)
"""

from __future__ import annotations

import argparse

import numpy as np

from ..io import OutputDir
from ..simulate import ENGINES
from .common import add_muscle_options, add_protocol_options, muscle_from_args, protocol_from_args

ANALYSES = ("local", "tables", "portraits", "activation", "global")


def register(sub) -> None:
    p = sub.add_parser(
        "sensitivity",
        help="local and global sensitivity analysis (thesis Ch 3 and 5)",
        description=__doc__.split("\n\n", 1)[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("analysis", choices=ANALYSES)
    add_muscle_options(p)
    p.add_argument("--mode", default="isometric", choices=("isometric", "isotonic", "quick_release", "concentric"),
                   help="experiment of local and global (muscle) analyses")  # fmt: skip
    add_protocol_options(p)
    s = p.add_argument_group("analysis")
    s.add_argument("--params", default="all", help="comma-separated parameter names or groups (default: all)")
    s.add_argument("--initial", default="equilibrium", choices=("equilibrium", "fixed"),
                   help="initial state recomputed with the parameters (default) or fixed")  # fmt: skip
    s.add_argument("--output", default="F_MTC", help="output to normalise (local; default F_MTC)")
    s.add_argument("--method", default="forward", choices=("forward", "central_difference"))
    s.add_argument("--modes", default="isometric,isotonic,quick_release,concentric", help="tables/portraits: modes")
    s.add_argument("--engine", default="reference", choices=ENGINES,
                   help="tables: also run the MuJoCo rigs and compare them with the reference")  # fmt: skip
    s.add_argument("--rel-step", type=float, default=1e-4, help="tables, mujoco: relative difference step")
    s.add_argument("--rig-timestep", type=float, default=None, help="tables, mujoco: the rigs' timestep [s]")
    s.add_argument("--dt", type=float, default=1e-3, help="sample interval [s] (default %(default)s)")
    s.add_argument("--model", default="muscle", choices=("muscle", "zajac", "hatze"), help="global: what to analyse")
    s.add_argument("--n", type=int, default=256, help="global: base samples (default %(default)s)")
    s.add_argument("--scheme", default="thesis", choices=("thesis", "saltelli"), help="global: sampling design")
    s.add_argument("--fraction", type=float, default=0.1, help="global muscle: ± relative range (default 0.1)")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--bootstrap", type=int, default=0, help="global: bootstrap resamples for intervals")
    s.add_argument("--workers", type=int, default=None, help="global: local worker processes (default: cores)")
    s.add_argument("--scheduler", default=None, help="global: Dask scheduler address, e.g. tcp://host:8786")
    s.add_argument("--store", default=None, help="global: directory for finished chunks (resume an interrupted run)")
    o = p.add_argument_group("output")
    o.add_argument("--out", required=True, help="output directory")
    o.add_argument("--force", action="store_true", help="overwrite existing files")
    p.set_defaults(func=run)


def _names(args) -> list[str] | None:
    items = [x.strip() for x in args.params.split(",") if x.strip()]
    if args.params.strip() == "all":
        return None
    if not items:
        raise ValueError(f"--params {args.params!r} is invalid: empty parameter subset")
    return items


def _muscle(args):
    """The muscle of the options; l_mtc_ref defaults to the Ch 2/5 value 0.06155 m."""
    if not any(s.split("=", 1)[0].strip() == "l_mtc_ref" for s in args.set):
        args.set = list(args.set) + ["l_mtc_ref=0.06155"]
    return muscle_from_args(args)


def run(args: argparse.Namespace) -> int:
    out = OutputDir(args.out, force=args.force)
    written = {"local": _local, "tables": _tables, "portraits": _portraits, "activation": _activation,
               "global": _global}[args.analysis](args, out)  # fmt: skip
    print("wrote " + ", ".join(str(out.root / n) for n in written))
    return 0


def _local(args, out: OutputDir) -> list[str]:
    from ..sensitivity.local import finite_difference_sensitivities, forward_sensitivities
    from ..sensitivity.plots import plot_local_sensitivity

    names = ["local_sensitivity.csv", "local_sensitivity_raw.csv", "local_linf.csv", "local_sensitivity.png"]
    out.check(names)
    muscle, protocol = _muscle(args), protocol_from_args(args)
    run = forward_sensitivities if args.method == "forward" else finite_difference_sensitivities
    res = run(muscle, protocol, _names(args), initial=args.initial, dt=args.dt)
    floor = 0.0 if args.mode == "isometric" else muscle.ce.f_max / 100
    out.write_csv(names[0], res.as_columns(args.output, floor=floor))
    out.write_csv(names[1], res.as_columns(args.output, normalised=False))
    out.write_csv(names[2], {"parameter": list(res.parameter_names), "linf": res.linf(args.output, floor=floor)})
    out.write_figure(names[3], plot_local_sensitivity(res, args.output, floor=floor))
    return names


def _tables(args, out: OutputDir) -> list[str]:
    from ..sensitivity import tables as T
    from ..sensitivity.plots import plot_comparison, plot_heatmap

    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    bad = [m for m in modes if m not in T.MODES]
    if bad or not modes:
        raise ValueError(f"--modes {args.modes!r} is invalid: expected some of {', '.join(T.MODES)}")
    numbers = {"isometric": "5_2", "isotonic": "5_3", "quick_release": "5_4", "concentric": "5_5"}
    names = [f"table_{numbers[m]}.csv" for m in modes] + ["table_5_6.csv", "tables.md", "heatmap.png"]
    if "isometric" in modes:
        names += ["table_5_2_vs_thesis.csv", "table_5_2_vs_thesis.png"]
    out.check(names)
    muscle = _muscle(args)
    from tqdm.auto import tqdm

    tables = {}
    for mode in tqdm(modes, desc="Ch 5 tables", unit="mode"):
        tables[mode] = T.sensitivity_table(muscle, mode, parameters=_names(args), initial=args.initial, dt=args.dt,
                                           method=args.method)  # fmt: skip
        out.write_csv(f"table_{numbers[mode]}.csv", tables[mode].as_columns())
    t56 = T.row_maxima(tables)
    out.write_csv("table_5_6.csv", t56.as_columns())
    md = ["# Chapter 5 sensitivity tables (hillmj; the thesis' value in parentheses, * outside 10 %)", ""]
    for mode in modes:
        title = f"Table {numbers[mode].replace('_', '.')} ({mode}, columns {tables[mode].column_label})"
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
        out.write_figure("table_5_2_vs_thesis.png", plot_comparison(comp, "Table 5.2: hillmj vs thesis"))
    if args.engine == "mujoco":
        names += _rig_tables(args, out, muscle, modes, numbers, tables)
    return names


def _rig_tables(args, out: OutputDir, muscle, modes, numbers, tables) -> list[str]:
    """The same tables through the MuJoCo rigs, and one table of both engines."""
    from ..sensitivity import tables as T
    from ..sensitivity.rig import engine_columns, engine_comparison, rig_sensitivity_table

    names = [f"table_{numbers[m]}_mujoco.csv" for m in modes] + ["engines.csv", "engines.md"]
    out.check(names)
    comparisons = []
    for mode in modes:
        rig = rig_sensitivity_table(muscle, mode, parameters=_names(args), rel_step=args.rel_step,
                                    timestep=args.rig_timestep, dt=args.dt, workers=args.workers,
                                    scheduler=args.scheduler, store=args.store, progress=True)  # fmt: skip
        out.write_csv(f"table_{numbers[mode]}_mujoco.csv", rig.as_columns())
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


def _portraits(args, out: OutputDir) -> list[str]:
    from ..sensitivity.plots import plot_phase_portraits
    from ..sensitivity.portraits import PORTRAITS, chapter5_simulations, damping_deviation

    figs = {"force_length": "fig5_6", "force_velocity": "fig5_7", "force_see": "fig5_8", "sde": "fig5_9"}
    names = [f"{figs[k]}_{k}.png" for k in PORTRAITS] + ["table_5_1.csv"]
    out.check(names)
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    sets = chapter5_simulations(_muscle(args), modes, dt=args.dt)
    for k in PORTRAITS:
        out.write_figure(f"{figs[k]}_{k}.png", plot_phase_portraits(sets, k))
    dev = damping_deviation(sets)
    out.write_csv("table_5_1.csv", {"mode": list(dev), "linf_N": np.array([v[0] for v in dev.values()]),
                                    "mean_l1_N": np.array([v[1] for v in dev.values()])})  # fmt: skip
    return names


def _activation(args, out: OutputDir) -> list[str]:
    from ..sensitivity import activation as A
    from ..sensitivity.plots import plot_activation_panels, plot_closed_forms
    from ..sensitivity.thesis_values import CH3

    names = ["fig3_1.png", "fig3_2_zajac.png", "fig3_3_hatze.png", "closed_forms.csv",
             "second_order_extremes.csv", "hatze_ratios.csv"]  # fmt: skip
    out.check(names)
    tau = 1 / 40
    t = np.linspace(0, 6 * tau, 601)
    cf = A.simplified_zajac(t, 1.0, tau, 0.05)
    out.write_figure("fig3_1.png", plot_closed_forms(t, cf, tau))
    out.write_csv("closed_forms.csv", {"time_s": t, **{f"S_rel_{k}" if k != "q" else "q": v for k, v in cf.items()}})
    for model, sets, fname in (("zajac", A.CH3_ZAJAC, "fig3_2_zajac.png"), ("hatze", A.CH3_HATZE, "fig3_3_hatze.png")):
        panels = {v: [A.chapter3_sensitivities(model, v, r) for r in range(4)] for v in sets}
        out.write_figure(fname, plot_activation_panels(panels, f"{model} activation: relative sensitivities"))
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


def _global(args, out: OutputDir) -> list[str]:
    from ..sensitivity import global_sa as G
    from ..sensitivity.plots import plot_vbs_tsi

    names = ["vbs_tsi.csv", "vbs_tsi.png", "global_setup.json"]
    out.check(names)
    if args.model == "muscle":
        muscle, protocol = _muscle(args), protocol_from_args(args)
        problem = G.muscle_problem(muscle, _names(args), fraction=args.fraction)
        t = np.arange(protocol.t_span[0], protocol.t_span[1] + 1e-9, max(args.dt, 0.01))
        model = G.MuscleResponse(muscle, problem.names, protocol, tuple(t))
        title = f"{protocol.mode}: VBS/TSI of F_MTC, ±{args.fraction:g} box"
    else:
        problem = G.table_3_1_problem(args.model)
        t = np.linspace(0.0, 0.3, 61)
        model = G.ActivationResponse(args.model, tuple(t))
        title = f"{args.model} activation: VBS/TSI of q, Table 3.1 box"
    res, design, _ = G.sobol_analysis(
        model, problem, args.n, seed=args.seed, scheme=args.scheme, n_bootstrap=args.bootstrap,
        workers=args.workers, scheduler=args.scheduler, store=args.store, progress=True,
    )  # fmt: skip
    out.write_csv("vbs_tsi.csv", res.as_columns(t))
    out.write_figure("vbs_tsi.png", plot_vbs_tsi(res, t, title))
    out.write_json("global_setup.json", {
        "model": args.model, "parameters": list(problem.names), "lower": problem.lower, "upper": problem.upper,
        "n": args.n, "scheme": args.scheme, "evaluations": design.n_evaluations, "seed": args.seed,
        "base_samples_used": res.n_used,
    })  # fmt: skip
    return names
