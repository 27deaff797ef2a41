"""``hillmj ocp``: reconstruct σ(t) from a recording by optimal control (thesis Ch 6-8).

The indirect (adjoint) method always runs; ``--direct`` adds the CasADi/IPOPT collocation
comparator. ``--thesis-lengths`` runs synthetic isometric recordings at the ten thesis lengths
and writes the Table 7.1 comparison; ``--examples`` writes the Ch 6 toy problems and the Ch 8
dengue trade-off. The helpers for reading recordings and describing the experiment are shared
with ``hillmj asm``.
"""

from __future__ import annotations

import argparse
import dataclasses
import warnings

import numpy as np

from ..io import OutputDir
from .common import add_muscle_options, muscle_from_args, number_or

# ------------------------------------------------------------------------------------------
# shared with asm_cmd


def add_recording_options(p: argparse.ArgumentParser) -> None:
    """The recording and experiment options of ``ocp`` and ``asm``."""
    from ..control.reconstruct import ENGINES

    p.add_argument(
        "recording", nargs="?", help="CSV with time_s and force_N (isometric) or l_mtc_m (concentric); optional sigma"
    )
    g = p.add_argument_group("experiment (default for a recording: its sidecar)")
    g.add_argument("--mode", default=None, choices=("isometric", "concentric"), help="default isometric")
    g.add_argument(
        "--l-mtc", type=float, default=None, help="MTC length [m] (isometric) or initial length (concentric)"
    )
    g.add_argument("--l-mtc-rel", type=float, default=None,
                   help="the same in units of l_mtc_ref (synthetic default 1.0 isometric, 0.97 concentric)")  # fmt: skip
    g.add_argument("--mass-kg", type=float, default=None, help="lifted mass for --mode concentric (synthetic: 0.1)")
    g.add_argument("--engine", default="reference", choices=ENGINES,
                   help="forward model for the replay (default: %(default)s)")  # fmt: skip
    g.add_argument("--timestep", type=float, default=None, help="MuJoCo timestep [s] for --engine mujoco")
    s = p.add_argument_group("synthetic recording (twin experiment, MODEL.md §5)")
    s.add_argument("--synthetic", action="store_true",
                   help="generate the recording from the model: σ = 1 on [0.1, 1.1) s in [0, 1.6] s (isometric) or "
                        "σ = 1 from 0.034 s in [0, 0.5] s (concentric)")  # fmt: skip
    s.add_argument("--noise", type=float, default=None, help="noise std (default 0.05 N or 5 µm)")
    s.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    s.add_argument("--rate-hz", type=float, default=500.0, help="sampling rate (default 500)")
    add_muscle_options(p, from_recording=True)


def experiment_from_args(args: argparse.Namespace, muscle):
    """The Isometric/Concentric protocol of a synthetic recording (with its true stimulation)."""
    import hillmj

    if args.mode in (None, "isometric"):
        opts = {"l_mtc": args.l_mtc} if args.l_mtc is not None else {"l_mtc_rel": args.l_mtc_rel or 1.0}
        return hillmj.Isometric(**opts)
    opts = {"l_mtc": args.l_mtc} if args.l_mtc is not None else {"l_mtc_rel": args.l_mtc_rel or 0.97}
    mass = 0.1 if args.mass_kg is None else args.mass_kg
    return hillmj.Concentric(mass=mass, t_stim=0.034, t_span=(0.0, 0.5), **opts)


def synthetic_from_args(args: argparse.Namespace, muscle, protocol):
    """The twin-experiment recording of the options."""
    from ..targets import synthesize

    noise = {} if args.noise is None else {"force_noise": args.noise, "length_noise": args.noise}
    return synthesize(muscle, protocol, args.seed, sample_rate=args.rate_hz, **noise)


def recording_from_args(args: argparse.Namespace):
    """(muscle, protocol, recording): read (experiment from the options, else the sidecar) or
    synthesised."""
    from ..reconstruct import setup_for
    from ..recordings import read_recording

    if args.synthetic == (args.recording is not None):
        raise ValueError("give either a RECORDING.csv or --synthetic")
    if args.synthetic:
        muscle = muscle_from_args(args)
        protocol = experiment_from_args(args, muscle)
        return muscle, protocol, synthetic_from_args(args, muscle, protocol)
    rec = read_recording(args.recording)
    muscle = muscle_from_args(args, rec)
    l_mtc = (
        args.l_mtc
        if args.l_mtc is not None
        else (None if args.l_mtc_rel is None else args.l_mtc_rel * muscle.l_mtc_ref)
    )
    setup = setup_for(rec, muscle, mode=args.mode, l_mtc=l_mtc, mass=args.mass_kg)
    return muscle, setup.protocol, rec


def engine_from_args(args: argparse.Namespace, muscle, protocol, t):
    """The replay engine (None: the methods' default, the reference model)."""
    from ..control.reconstruct import forward_model

    if args.engine == "reference":
        if args.timestep is not None:
            raise ValueError("--timestep needs --engine mujoco")
        return None
    opts = {} if args.timestep is None else {"timestep": args.timestep}
    return forward_model(args.engine, muscle, protocol, t, **opts)


def run_quietly(fn, *a, **kw):
    """Call a reconstruction, turning TargetOutOfReachWarning into one stderr line."""
    import sys

    from ..control import TargetOutOfReachWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", TargetOutOfReachWarning)
        result = fn(*a, **kw)
    for w in caught:
        if issubclass(w.category, TargetOutOfReachWarning):
            print(f"hillmj: warning: {w.message}", file=sys.stderr)
    return result


def table_row(res, reference=None) -> str:
    """One Markdown row: method, J, its terms, output RMSE, σ RMSE, iterations, time, status."""
    sig = "–" if res.sigma_rmse is None else f"{res.sigma_rmse:.3f}"
    diff = ""
    if reference is not None:
        diff = f" | {np.sqrt(np.mean((res.sigma - reference.sigma) ** 2)):.3f}"
    unit = "N" if res.output_name == "force_N" else "mm"
    scale = 1.0 if unit == "N" else 1e3
    return (
        f"| {res.method} | {res.objective.total:.5g} | {res.objective.tracking:.4g} | {res.objective.regularisation:.4g} "
        f"| {res.output_rmse * scale:.4g} {unit} | {sig}{diff} | {res.iterations} | {res.wall_time_s:.2f} s | {res.status} |"
    )


TABLE_HEADER = (
    "| method | J (Eq 7.18) | ½∫(y-ȳ)² | α/2∫σ² | output RMSE | σ RMSE vs truth | iterations | wall time | status |\n"
    "|---|---|---|---|---|---|---|---|---|"
)


def write_results(out: OutputDir, results, recording, muscle, protocol, title: str) -> list[str]:
    """CSV per method, summary.json, reconstruction.png, report.md."""
    from ..control.plots import plot_reconstruction

    written = []
    for r in results:
        out.write_csv(f"{r.method}.csv", r.columns())
        written.append(f"{r.method}.csv")
    out.write_json(
        "summary.json",
        {
            "recording": recording.source,
            "muscle": {"name": muscle.name, "variant": muscle.variant},
            "experiment": {k: v for k, v in dataclasses.asdict(protocol).items() if k != "stimulation"},
            "methods": {r.method: r.summary() for r in results},
            "logs": {r.method: [dataclasses.asdict(x) for x in r.log] for r in results},
        },
    )
    out.write_figure("reconstruction.png", plot_reconstruction(results, recording, title=title))
    lines = [f"# {title}", "", f"Recording: {recording.source}", "", TABLE_HEADER]
    lines += [table_row(r) for r in results]
    lines += ["", "J is evaluated for every method by replaying σ on the reference model (trapezoidal rule)."]
    out.write_text("report.md", "\n".join(lines) + "\n")
    return written + ["summary.json", "reconstruction.png", "report.md"]


# ------------------------------------------------------------------------------------------
# hillmj ocp


def register(sub) -> None:
    p = sub.add_parser(
        "ocp",
        help="reconstruct the stimulation from a force/length recording by optimal control (thesis Ch 6-8)",
        description=(
            "Recover sigma(t) from a recording by the adjoint method (Eqs 7.18-7.23) and optionally the direct "
            "CasADi/IPOPT collocation; writes <method>.csv, summary.json, reconstruction.png, report.md. "
            "--thesis-lengths and --examples write the Table 7.1 comparison and the Ch 6/8 examples instead."
        ),
    )
    add_recording_options(p)
    o = p.add_argument_group("optimal control")
    o.add_argument("--alpha", type=float, default=0.1, help="regularisation weight α of Eq 7.18 (default 0.1)")
    o.add_argument("--sigma0", type=number_or("coarse"), default=0.5,
                   help="initial guess: a number (default 0.5, the thesis') or coarse (read off the recording)")  # fmt: skip
    o.add_argument("--optimizer", default="gauss_newton", choices=("gauss_newton", "lbfgsb", "projected_gradient"))
    o.add_argument("--max-iterations", type=int, default=200)
    o.add_argument("--through-rig", action="store_true",
                   help="optimise through the MuJoCo rig itself (needs --engine mujoco): J and line searches on the "
                        "rig's outputs, gradients from the reference Jacobians along the rig's trajectory")  # fmt: skip
    o.add_argument("--direct", action="store_true", help="also run the direct method (CasADi + IPOPT)")
    o.add_argument("--direct-nodes", type=int, default=None,
                   help="collocation nodes of the direct method (default: every sample)")  # fmt: skip
    x = p.add_argument_group("thesis runs")
    x.add_argument("--thesis-lengths", action="store_true",
                   help="synthetic isometric recordings at the ten thesis lengths: Table 7.1 and Figs 7.3-7.6")  # fmt: skip
    x.add_argument("--examples", action="store_true", help="the Ch 6 toy problems and the Ch 8 dengue model")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--force", action="store_true", help="overwrite existing files")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    out = OutputDir(args.out, force=args.force)
    if args.examples:
        return _examples(out)
    if args.thesis_lengths:
        return _thesis_lengths(out, args, muscle_from_args(args))
    methods = ["ocp"] + (["direct"] if args.direct else [])
    out.check([f"{m}.csv" for m in methods] + ["summary.json", "reconstruction.png", "report.md"])
    muscle, protocol, recording = recording_from_args(args)
    engine = engine_from_args(args, muscle, protocol, recording.t)
    results = [_ocp(args, muscle, protocol, recording, engine)]
    if args.direct:
        results.append(_direct(args, muscle, protocol, recording, engine))
    names = write_results(out, results, recording, muscle, protocol,
                          title=f"Optimal control reconstruction ({protocol.mode}, {muscle.name}/{muscle.variant})")  # fmt: skip
    for r in results:
        print(f"{r.method}: J = {r.objective.total:.6g}, output RMSE = {r.output_rmse:.4g}, {r.iterations} iterations, "
              f"{r.wall_time_s:.2f} s, {r.status}")  # fmt: skip
    print(f"wrote {', '.join(str(out.root / n) for n in names)}")
    return 0


def _ocp(args, muscle, protocol, recording, engine):
    from ..control import reconstruct_ocp

    system = None
    if args.through_rig:
        if engine is None:
            raise ValueError("--through-rig needs --engine mujoco")
        from ..control.mujoco_engine import MujocoSystem

        system = MujocoSystem(muscle, protocol, recording.t, forward=engine)
    return run_quietly(reconstruct_ocp, muscle, protocol, recording, alpha=args.alpha, sigma0=args.sigma0,
                       method=args.optimizer, max_iterations=args.max_iterations, engine=engine,
                       system=system)  # fmt: skip


def _direct(args, muscle, protocol, recording, engine):
    from ..control import reconstruct_direct
    from . import UsageError

    try:
        return run_quietly(reconstruct_direct, muscle, protocol, recording, alpha=args.alpha, sigma0=args.sigma0,
                           n_nodes=args.direct_nodes, engine=engine)  # fmt: skip
    except NotImplementedError as exc:
        raise UsageError(str(exc)) from None


def _thesis_lengths(out: OutputDir, args, muscle) -> int:
    import hillmj

    from ..control import ReferenceForwardModel
    from ..control.ocp import trapezoid_weights
    from ..control.plots import plot_reconstruction_grid
    from ..control.reconstruct import evaluate_truth
    from ..protocols import ISOMETRIC_LENGTHS

    names = ["table_7_1.md", "table_7_1.csv", "fig_7_3_7_4_by_length.png"]
    out.check(names)
    results, recordings = {}, {}
    rows = []
    for rel in ISOMETRIC_LENGTHS:
        proto = hillmj.Isometric(l_mtc_rel=rel)
        rec = synthetic_from_args(args, muscle, proto)
        engine = engine_from_args(args, muscle, proto, rec.t)
        res = [_ocp(args, muscle, proto, rec, engine)]
        if args.direct:
            res.append(_direct(args, muscle, proto, rec, engine))
        results[rel], recordings[rel] = res, rec
        # the thesis' last column: the model driven by the true stimulation σ̄
        _, direct_output = evaluate_truth(ReferenceForwardModel(muscle, proto, rec.t), rec, rec.force, args.alpha, 1.0)
        rows.append((rel, res, direct_output))
        print(
            f"{rel:g} l_ref: "
            + ", ".join(f"{r.method} J = {r.objective.total:.5g} ({r.wall_time_s:.2f} s)" for r in res)
        )
    lines = [
        f"# Table 7.1 layout: synthetic isometric recordings, {muscle.name}/{muscle.variant}, α = {args.alpha:g}",
        "",
        "Objective J of Eq 7.18 (integral form, replayed on the reference model) per MTC length; the true",
        "σ̄ (rectangular, Eq 7.17) is the twin experiment's stimulation.",
        "",
    ]
    head = "| l_MTC/l_ref | adjoint J | adjoint σ RMSE | adjoint time"
    sep = "|---|---|---|---"
    if args.direct:
        head += " | direct J | direct σ RMSE | direct time | ½‖F*-F_P‖² + α/2‖σ*-σ_P‖² | σ* - σ_P RMS"
        sep += "|---|---|---|---|---"
    head += " | direct output J(σ̄) |"
    sep += "|---|"
    lines += [head, sep]
    csv_cols: dict[str, list] = {"l_mtc_rel": [], "J_adjoint": [], "sigma_rmse_adjoint": [], "time_adjoint_s": [],
                                 "J_true_sigma": []}  # fmt: skip
    if args.direct:
        csv_cols.update({"J_direct": [], "sigma_rmse_direct": [], "time_direct_s": [], "J_difference": []})
    for rel, res, jtrue in rows:
        a = res[0]
        w = trapezoid_weights(a.t)
        cells = [f"{rel:g}", f"{a.objective.total:.5g}", f"{a.sigma_rmse:.3f}", f"{a.wall_time_s:.2f} s"]
        csv_cols["l_mtc_rel"].append(rel)
        csv_cols["J_adjoint"].append(a.objective.total)
        csv_cols["sigma_rmse_adjoint"].append(a.sigma_rmse)
        csv_cols["time_adjoint_s"].append(a.wall_time_s)
        csv_cols["J_true_sigma"].append(jtrue.total)
        if args.direct:
            d = res[1]
            jd = 0.5 * float(np.sum(w * (a.output - d.output) ** 2)) + 0.5 * args.alpha * float(
                np.sum(w * (a.sigma - d.sigma) ** 2)
            )
            cells += [f"{d.objective.total:.5g}", f"{d.sigma_rmse:.3f}", f"{d.wall_time_s:.2f} s", f"{jd:.3g}",
                      f"{np.sqrt(np.mean((a.sigma - d.sigma) ** 2)):.3f}"]  # fmt: skip
            csv_cols["J_direct"].append(d.objective.total)
            csv_cols["sigma_rmse_direct"].append(d.sigma_rmse)
            csv_cols["time_direct_s"].append(d.wall_time_s)
            csv_cols["J_difference"].append(jd)
        cells.append(f"{jtrue.total:.5g}")
        lines.append("| " + " | ".join(cells) + " |")
    total = ["Σ", f"{sum(csv_cols['J_adjoint']):.5g}", "", f"{sum(csv_cols['time_adjoint_s']):.2f} s"]
    if args.direct:
        total += [f"{sum(csv_cols['J_direct']):.5g}", "", f"{sum(csv_cols['time_direct_s']):.2f} s",
                  f"{sum(csv_cols['J_difference']):.3g}", ""]  # fmt: skip
    total.append(f"{sum(csv_cols['J_true_sigma']):.5g}")
    lines.append("| " + " | ".join(total) + " |")
    out.write_text("table_7_1.md", "\n".join(lines) + "\n")
    out.write_csv("table_7_1.csv", csv_cols)
    labels = {rel: f"{rel:g} l_ref" for rel in results}
    out.write_figure("fig_7_3_7_4_by_length.png", plot_reconstruction_grid(
        {labels[k]: v for k, v in results.items()}, {labels[k]: v for k, v in recordings.items()},
        title=f"Reconstructions at the thesis lengths ({muscle.name}/{muscle.variant})"))  # fmt: skip
    print(f"wrote {', '.join(str(out.root / n) for n in names)}")
    return 0


def _examples(out: OutputDir) -> int:
    from ..control import dengue, toy
    from ..control.plots import plot_dengue, plot_toy_solutions

    names = ["example_6_2_2.png", "example_6_2_3.png", "dengue.png", "examples.md", "examples.json"]
    out.check(names)
    ex622 = [toy.example_6_2_2_exact(om) for om in toy.EXAMPLE_6_2_2_OMEGAS]
    adj622 = [toy.solve_example_6_2_2(om, 2000) for om in toy.EXAMPLE_6_2_2_OMEGAS]
    out.write_figure("example_6_2_2.png", plot_toy_solutions(adj622, toy.example_6_2_2_target, exact=ex622,
                     title="Example 6.2.2 (x' = -x + σ): adjoint solver (circles) and exact optimum (red)"))  # fmt: skip
    sol623 = {m: [toy.solve_example_6_2_3(om, m) for om in toy.EXAMPLE_6_2_3_OMEGAS]
              for m in ("shooting", "centred", "solve_bvp")}  # fmt: skip
    out.write_figure("example_6_2_3.png", plot_toy_solutions(sol623["solve_bvp"], toy.example_6_2_3_target,
                     title="Example 6.2.3 (x'' = -x + σ, x(0) = x(2) = 0): solve_bvp; σ* -> -δ(t - 1)"))  # fmt: skip
    den = [dengue.solve_dengue(om) for om in dengue.DENGUE_OMEGAS]
    out.write_figure("dengue.png", plot_dengue(den))
    lines = ["# Thesis Ch 6 and Ch 8 examples (J as integrals; thesis values corrected per MODEL.md §4M)", ""]
    lines += ["## Example 6.2.2", "", "| ω | exact J | adjoint J (RK4, 2000 steps) | iterations | thesis (grid sums) |",
              "|---|---|---|---|---|"]  # fmt: skip
    printed = {10.0: 28.6, 0.1: 20.4, 1e-3: 4.4}
    for e, a in zip(ex622, adj622):
        lines.append(
            f"| {e.omega:g} | {e.objective:.6g} | {a.objective:.6g} | {a.solution.iterations} | {printed[e.omega]} |"
        )
    lines += ["", "## Example 6.2.3", "", "| ω | shooting | centred differences | solve_bvp | ×250 (thesis convention) |",
              "|---|---|---|---|---|"]  # fmt: skip
    for i, om in enumerate(toy.EXAMPLE_6_2_3_OMEGAS):
        s, c, b = (sol623[m][i] for m in ("shooting", "centred", "solve_bvp"))
        lines.append(
            f"| {om:g} | {s.objective:.6g} | {c.objective:.6g} | {b.objective:.6g} | {b.thesis_grid_sum:.4g} |"
        )
    lines += ["", "## Dengue (Ch 8, Tables 8.1/8.2, T = 10 months)", "",
              f"Uncontrolled J^x = {den[0].j_x_uncontrolled:.5g}.", "",
              "| ω | J^x | J^u | J | ‖u‖² | iterations |", "|---|---|---|---|---|---|"]  # fmt: skip
    for d in den:
        lines.append(f"| {d.omega:.0e} | {d.j_x:.5g} | {d.j_u:.5g} | {d.objective:.5g} | {2 * d.j_u / d.omega:.4g} "
                     f"| {d.solution.iterations} |")  # fmt: skip
    out.write_text("examples.md", "\n".join(lines) + "\n")
    out.write_json(
        "examples.json",
        {
            "example_6_2_2": [
                {"omega": e.omega, "J_exact": e.objective, "J_adjoint": a.objective} for e, a in zip(ex622, adj622)
            ],
            "example_6_2_3": {m: [{"omega": s.omega, "J": s.objective} for s in v] for m, v in sol623.items()},
            "dengue": [{"omega": d.omega, "J_x": d.j_x, "J_u": d.j_u} for d in den],
        },
    )
    print("\n".join(lines))
    print(f"wrote {', '.join(str(out.root / n) for n in names)}")
    return 0
