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

from ..io import OutputDir
from ..reconstruction.experiment import muscle_for
from ..sensitivity import report as R
from ..sensitivity.tables import MODES
from ..simulate import ENGINES
from .common import add_muscle_options, add_protocol_options, check_params_option, muscle_choices, protocol_from_args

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
    s.add_argument(
        "--names", default="all", help="parameters to analyse: comma-separated names or groups (default: all)"
    )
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
    p.set_defaults(func=run, params_renamed_to="--names")


def _names(args) -> list[str] | None:
    items = [x.strip() for x in args.names.split(",") if x.strip()]
    if args.names.strip() == "all":
        return None
    if not items:
        raise ValueError(f"--names {args.names!r} is invalid: empty parameter subset")
    return items


def _muscle(args):
    """The muscle of the options; l_mtc_ref defaults to the Ch 2/5 value 0.06155 m unless --set or
    the --params file gives one."""
    choices = muscle_choices(args)
    if "l_mtc_ref" not in choices and "l_mtc_ref" not in choices["parameters"]:
        choices["l_mtc_ref"] = 0.06155
    return muscle_for(None, **choices)


def _modes(args) -> list[str]:
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    if not modes or any(m not in MODES for m in modes):
        raise ValueError(f"--modes {args.modes!r} is invalid: expected some of {', '.join(MODES)}")
    return modes


def run(args: argparse.Namespace) -> int:
    check_params_option(args)
    with OutputDir(args.out, force=args.force) as out:
        return _run(args, out)


def _run(args: argparse.Namespace, out: OutputDir) -> int:
    if args.analysis == "local":
        written = R.write_local(out, _muscle(args), protocol_from_args(args), _names(args), method=args.method,
                                initial=args.initial, output=args.output, dt=args.dt)  # fmt: skip
    elif args.analysis == "tables":
        modes = _modes(args)
        written = R.write_tables(out, _muscle(args), modes, parameters=_names(args), initial=args.initial,
                                 method=args.method, dt=args.dt, engine=args.engine, rel_step=args.rel_step,
                                 rig_timestep=args.rig_timestep, workers=args.workers, scheduler=args.scheduler,
                                 store=args.store)  # fmt: skip
    elif args.analysis == "portraits":
        modes = [m.strip() for m in args.modes.split(",") if m.strip()]
        written = R.write_portraits(out, _muscle(args), modes, dt=args.dt)
    elif args.analysis == "activation":
        written = R.write_activation(out)
    else:
        muscle = protocol = None
        if args.model == "muscle":
            muscle, protocol = _muscle(args), protocol_from_args(args)
        written = R.write_global(out, args.model, muscle=muscle, protocol=protocol, parameters=_names(args),
                                 fraction=args.fraction, dt=args.dt, n=args.n, scheme=args.scheme, seed=args.seed,
                                 bootstrap=args.bootstrap, workers=args.workers, scheduler=args.scheduler,
                                 store=args.store)  # fmt: skip
    print("wrote " + ", ".join(str(out.root / n) for n in written))
    return 0
