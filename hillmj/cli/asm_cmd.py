"""``hillmj asm``: reconstruct σ(t) by aggressive space mapping (thesis Ch 9).

Isometric force recordings use the linear-scaling + EMD coarse model (Fig 9.2), concentric
MTC-length recordings the linear Hill model (Fig 9.3). ``--compare-ocp`` adds the adjoint
method to the figure and table; ``--linear-example`` writes the iteration counts of the random
linear system of Example 9.1.9 over several seeds instead.
"""

from __future__ import annotations

import argparse
import sys

from ..examples.report import write_linear_system_study
from ..io import OutputDir
from ..reconstruction.errors import reach_warnings
from ..reconstruction.methods import reconstruct_asm, reconstruct_ocp
from ..reconstruction.methods.asm import COARSE_MODELS
from ..reconstruction.report import write_method_comparison
from . import UsageError
from .common import add_recording_options, engine_from_args, number_or, recording_from_args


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
    a.add_argument("--coarse", default=None, choices=COARSE_MODELS,
                   help="coarse model: the thesis' linear scalings, the static equilibrium curve (isometric), or "
                        "the reference model on a coarser grid (model); default linear, model for --mode prescribed "
                        "(the thesis' coarse models have no moving length)")  # fmt: skip
    a.add_argument("--fine-tol", type=number_or("noise"), default=None,
                   help="stop when the fine output's RMS misfit is below this (N or m), or noise: 1.5× the estimated "
                        "noise (default: noise with --coarse model, else the thesis' test on the coarse residual)")  # fmt: skip
    a.add_argument("--alpha", type=float, default=0.1,
                   help="α of the reported objective (Eq 7.18), and of the extraction with --coarse model")  # fmt: skip
    a.add_argument("--compare-ocp", action="store_true", help="also run the adjoint method (Fig 9.2's σ_OC*)")
    x = p.add_argument_group("Example 9.1.9")
    x.add_argument("--linear-example", action="store_true", help="random linear systems A x = y, n = 10 and 100")
    x.add_argument("--seeds", type=int, default=20, help="seeds per size for --linear-example (default 20)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--force", action="store_true", help="overwrite existing files")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    with OutputDir(args.out, force=args.force) as out:
        return _run(args, out)


def _run(args: argparse.Namespace, out: OutputDir) -> int:
    if args.linear_example:
        names, table = write_linear_system_study(out, args.seeds)
        print(table)
        print(f"wrote {', '.join(str(out.root / n) for n in names)}")
        return 0
    methods = ["asm"] + (["ocp"] if args.compare_ocp else [])
    out.check([f"{m}.csv" for m in methods] + ["summary.json", "reconstruction.png", "report.md"])
    muscle, protocol, recording = recording_from_args(args)
    engine = engine_from_args(args, muscle, protocol, recording.t)
    coarse = args.coarse or ("model" if protocol.mode == "prescribed" else "linear")
    fine_tol = args.fine_tol if args.fine_tol is not None else ("noise" if coarse == "model" else None)
    runs = [(reconstruct_asm, {"tol": args.tol, "max_iterations": args.max_iterations, "delay": args.delay_ms * 1e-3,
                               "coarse": coarse, "fine_tol": fine_tol})]  # fmt: skip
    if args.compare_ocp:
        runs.append((reconstruct_ocp, {}))
    results = []
    for method, options in runs:
        try:
            result, texts = reach_warnings(method, muscle, protocol, recording, alpha=args.alpha, engine=engine,
                                           **options)  # fmt: skip
        except NotImplementedError as exc:  # a coarse model this experiment does not have
            raise UsageError(str(exc)) from None
        for text in texts:
            print(f"hillmj: warning: {text}", file=sys.stderr)
        results.append(result)
    names = write_method_comparison(out, results, recording, muscle, protocol,
                                    title=f"Aggressive space mapping ({protocol.mode}, {muscle.name}/{muscle.variant})")  # fmt: skip
    for r in results:
        extra = f", L2 misfit {r.details['fine_l2_misfit']:.3g}" if r.method == "asm" else ""
        print(f"{r.method}: J = {r.objective.total:.6g}, output RMSE = {r.output_rmse:.4g}{extra}, "
              f"{r.iterations} iterations, {r.wall_time_s:.2f} s, {r.status}")  # fmt: skip
    print(f"wrote {', '.join(str(out.root / n) for n in names)}")
    return 0
