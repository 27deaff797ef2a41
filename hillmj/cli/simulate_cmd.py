"""``hillmj simulate``: run one contraction experiment, write CSV, JSON and a PNG plot."""

from __future__ import annotations

import argparse

from ..io import OutputDir
from ..report import write_simulation
from ..simulate import ENGINES, simulate
from .common import (
    add_mujoco_options,
    add_muscle_options,
    add_protocol_options,
    muscle_from_args,
    protocol_from_args,
    rig_from_args,
)


def register(sub) -> None:
    p = sub.add_parser(
        "simulate",
        help="simulate a contraction experiment (isometric, isotonic, quick_release, concentric, prescribed)",
        description="Simulate one thesis contraction experiment and write <name>.csv, <name>.json and <name>.png.",
    )
    p.add_argument("--mode", default="isometric",
                   choices=("isometric", "isotonic", "quick_release", "concentric", "prescribed"),
                   help="prescribed: the MTC follows the length trajectory of --length FILE")  # fmt: skip
    p.add_argument("--engine", default="reference", choices=ENGINES, help="simulation engine (default: %(default)s)")
    add_muscle_options(p)
    add_mujoco_options(p)
    add_protocol_options(p)
    s = p.add_argument_group("solver and output")
    s.add_argument("--dt", type=float, default=1e-3, help="output sample interval [s] (default %(default)s)")
    s.add_argument("--rtol", type=float, default=1e-8, help="relative tolerance (default %(default)s)")
    s.add_argument("--out", required=True, help="output directory")
    s.add_argument("--name", default="simulation", help="base name of the files (default %(default)s)")
    s.add_argument("--force", action="store_true", help="overwrite existing files")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.engine not in ENGINES:
        raise ValueError(f"--engine {args.engine!r} is not available: expected one of {', '.join(ENGINES)}")
    if args.engine == "mujoco" and args.mode == "prescribed":
        raise ValueError("--mode prescribed runs on --engine reference: the MuJoCo rigs have no length servo")
    if args.engine != "mujoco" and (args.rig or args.timestep or args.integrator or args.apparatus != "ideal"):
        raise ValueError("--rig, --apparatus, --timestep and --integrator need --engine mujoco")
    with OutputDir(args.out, force=args.force) as out:
        return _run(args, out)


def _run(args: argparse.Namespace, out: OutputDir) -> int:
    names = [f"{args.name}.csv", f"{args.name}.json", f"{args.name}.png"]
    out.check(names)
    muscle = muscle_from_args(args)
    protocol = protocol_from_args(args)
    if args.engine == "mujoco":
        from ..mujoco import run as run_mujoco

        result = run_mujoco(rig_from_args(args, muscle, protocol), protocol, dt=args.dt)
    else:
        result = simulate(muscle, protocol, dt=args.dt, rtol=args.rtol)
    write_simulation(out, args.name, result)
    print(f"wrote {', '.join(str(out.root / n) for n in names)}")
    return 0
