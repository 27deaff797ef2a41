"""``hillmj asm``: reconstruct σ(t) by aggressive space mapping (thesis Ch 9).

Isometric force recordings use the linear-scaling + EMD coarse model (Fig 9.2), concentric
MTC-length recordings the linear Hill model (Fig 9.3). ``--compare-ocp`` adds the adjoint
method to the figure and table; ``--linear-example`` writes the iteration counts of the random
linear system of Example 9.1.9 over several seeds instead.
"""

from __future__ import annotations

import argparse

import numpy as np

from ..io import OutputDir
from .ocp_cmd import add_recording_options, engine_from_args, recording_from_args, run_quietly, write_results


def register(sub) -> None:
    p = sub.add_parser(
        "asm",
        help="reconstruct the stimulation by aggressive space mapping (thesis Ch 9)",
        description=(
            "Recover sigma(t) from a recording by Algorithm 3 (good Broyden, Sherman-Morrison, corrected sign and "
            "full step); writes asm.csv, summary.json, reconstruction.png, report.md. --linear-example writes the "
            "random linear system iteration counts instead."
        ),
    )
    add_recording_options(p)
    a = p.add_argument_group("space mapping")
    a.add_argument("--max-iterations", type=int, default=30, help="Broyden steps (default 30; thesis: 8-10)")
    a.add_argument("--tol", type=float, default=None,
                   help="ε on the RMS of P(σ) - σ̂* (default: 1.5× the noise in σ̂ units)")  # fmt: skip
    a.add_argument("--delay-ms", type=float, default=20.0, help="EMD delay δ of the isometric coarse model (20 ms)")
    a.add_argument("--coarse", default="linear", choices=("linear", "static"),
                   help="isometric coarse model: the thesis' linear scaling, or the static equilibrium curve")  # fmt: skip
    a.add_argument("--alpha", type=float, default=0.1, help="α of the reported objective (Eq 7.18)")
    a.add_argument("--compare-ocp", action="store_true", help="also run the adjoint method (Fig 9.2's σ_OC*)")
    x = p.add_argument_group("Example 9.1.9")
    x.add_argument("--linear-example", action="store_true", help="random linear systems A x = y, n = 10 and 100")
    x.add_argument("--seeds", type=int, default=20, help="seeds per size for --linear-example (default 20)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--force", action="store_true", help="overwrite existing files")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..control import reconstruct_asm, reconstruct_ocp

    out = OutputDir(args.out, force=args.force)
    if args.linear_example:
        return _linear_example(out, args.seeds)
    methods = ["asm"] + (["ocp"] if args.compare_ocp else [])
    out.check([f"{m}.csv" for m in methods] + ["summary.json", "reconstruction.png", "report.md"])
    muscle, protocol, recording = recording_from_args(args)
    engine = engine_from_args(args, muscle, protocol, recording.t)
    results = [
        run_quietly(reconstruct_asm, muscle, protocol, recording, alpha=args.alpha, tol=args.tol,
                    max_iterations=args.max_iterations, delay=args.delay_ms * 1e-3, coarse=args.coarse, engine=engine)
    ]  # fmt: skip
    if args.compare_ocp:
        results.append(run_quietly(reconstruct_ocp, muscle, protocol, recording, alpha=args.alpha, engine=engine))
    names = write_results(out, results, recording, muscle, protocol,
                          title=f"Aggressive space mapping ({protocol.mode}, {muscle.name}/{muscle.variant})")  # fmt: skip
    for r in results:
        extra = f", L2 misfit {r.details['fine_l2_misfit']:.3g}" if r.method == "asm" else ""
        print(f"{r.method}: J = {r.objective.total:.6g}, output RMSE = {r.output_rmse:.4g}{extra}, "
              f"{r.iterations} iterations, {r.wall_time_s:.2f} s, {r.status}")  # fmt: skip
    print(f"wrote {', '.join(str(out.root / n) for n in names)}")
    return 0


def _linear_example(out: OutputDir, seeds: int) -> int:
    from ..control import linear_system_example

    if seeds < 1:
        raise ValueError(f"--seeds {seeds} is invalid: expected at least 1")
    names = ["linear_system.md", "linear_system.csv"]
    out.check(names)
    cols: dict[str, list] = {"n": [], "seed": [], "iterations": [], "converged": [], "max_error": [], "wall_time_s": []}
    lines = ["# Example 9.1.9: ASM on A x = y (A ~ U[-50, 50], y ~ U[-5, 5], ε = 1e-2)", "",
             "| n | seeds | median iterations | range | all converged | max abs error vs A⁻¹y | median time |",
             "|---|---|---|---|---|---|---|"]  # fmt: skip
    for n in (10, 100):
        its, errs, times, conv = [], [], [], []
        for seed in range(seeds):
            sol, exact = linear_system_example(n, seed)
            its.append(sol.iterations)
            errs.append(float(np.abs(sol.x - exact).max()))
            times.append(sol.wall_time_s)
            conv.append(sol.converged)
            for k, v in zip(cols, (n, seed, sol.iterations, int(sol.converged), errs[-1], sol.wall_time_s)):
                cols[k].append(v)
        lines.append(f"| {n} | {seeds} | {np.median(its):g} | {min(its)}-{max(its)} | {all(conv)} | {max(errs):.2g} "
                     f"| {np.median(times) * 1e3:.2f} ms |")  # fmt: skip
    lines += ["", "Thesis (one unseeded run): 16 and 102 iterations. Algorithm 3 as printed (unit step +h/‖h‖, h = B⁻¹f) does "
              "not converge; see hillmj.control.asm."]  # fmt: skip
    out.write_text("linear_system.md", "\n".join(lines) + "\n")
    out.write_csv("linear_system.csv", cols)
    print("\n".join(lines))
    print(f"wrote {', '.join(str(out.root / n) for n in names)}")
    return 0
