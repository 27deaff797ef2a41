"""``hillmj ocp``: reconstruct σ(t) from a recording by optimal control (thesis Ch 6-8).

The indirect (adjoint) method always runs; ``--direct`` adds the CasADi/IPOPT collocation
comparator. ``--thesis-lengths`` runs synthetic isometric recordings at the ten thesis lengths
and writes the Table 7.1 comparison; ``--examples`` writes the Ch 6 toy problems and the Ch 8
dengue trade-off.
"""

from __future__ import annotations

import argparse
import sys

from ..examples.report import write_chapter_examples
from ..io import OutputDir
from ..progress import progress_bar
from ..protocols import ISOMETRIC_LENGTHS
from ..reconstruction.comparison import adjoint_and_direct, thesis_lengths
from ..reconstruction.report import TABLE_7_1_FILES, write_method_comparison, write_table_7_1
from . import UsageError
from .common import (
    add_recording_options,
    engine_from_args,
    engine_options,
    muscle_from_args,
    number_or,
    recording_from_args,
    synthetic_options,
)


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
    with OutputDir(args.out, force=args.force) as out:
        return _run(args, out)


def _run(args: argparse.Namespace, out: OutputDir) -> int:
    if args.examples:
        names, tables = write_chapter_examples(out)
        print(tables)
        print(f"wrote {', '.join(str(out.root / n) for n in names)}")
        return 0
    ocp_options = {"sigma0": args.sigma0, "method": args.optimizer, "max_iterations": args.max_iterations}
    direct_options = {"sigma0": args.sigma0, "n_nodes": args.direct_nodes} if args.direct else None
    if args.thesis_lengths:
        muscle = muscle_from_args(args)
        out.check(TABLE_7_1_FILES)
        with progress_bar(total=len(ISOMETRIC_LENGTHS), desc="Table 7.1", unit="length") as bar:

            def done(line: str) -> None:
                bar.write(line)  # the per-length result stays in the output, bar or not
                bar.update(1)

            study = _direct_only_isometric(thesis_lengths, muscle, alpha=args.alpha, ocp_options=ocp_options,
                                           direct_options=direct_options, synthetic=synthetic_options(args),
                                           engine=args.engine, engine_options=engine_options(args),
                                           through_rig=args.through_rig, warn=_warn, progress=done)  # fmt: skip
        names = write_table_7_1(out, study)
        print(f"wrote {', '.join(str(out.root / n) for n in names)}")
        return 0
    methods = ["ocp"] + (["direct"] if args.direct else [])
    out.check([f"{m}.csv" for m in methods] + ["summary.json", "reconstruction.png", "report.md"])
    muscle, protocol, recording = recording_from_args(args)
    engine = engine_from_args(args, muscle, protocol, recording.t)
    results = _direct_only_isometric(adjoint_and_direct, muscle, protocol, recording, alpha=args.alpha,
                                     ocp_options=ocp_options, direct_options=direct_options, engine=engine,
                                     through_rig=args.through_rig, warn=_warn)  # fmt: skip
    names = write_method_comparison(out, results, recording, muscle, protocol,
                                    title=f"Optimal control reconstruction ({protocol.mode}, {muscle.name}/{muscle.variant})")  # fmt: skip
    for r in results:
        print(f"{r.method}: J = {r.objective.total:.6g}, output RMSE = {r.output_rmse:.4g}, {r.iterations} iterations, "
              f"{r.wall_time_s:.2f} s, {r.status}")  # fmt: skip
    print(f"wrote {', '.join(str(out.root / n) for n in names)}")
    return 0


def _warn(text: str) -> None:
    print(f"hillmj: warning: {text}", file=sys.stderr)


def _direct_only_isometric(fn, *args, **kwargs):
    """``fn``, with the direct method's refusal of a concentric recording as a usage error."""
    try:
        return fn(*args, **kwargs)
    except NotImplementedError as exc:
        raise UsageError(str(exc)) from None
