"""``hillmj simulate``: run one contraction experiment, write CSV, JSON and a PNG plot."""

from __future__ import annotations

import argparse
import dataclasses

from ..io import OutputDir
from .common import add_muscle_options, add_protocol_options, muscle_from_args, protocol_from_args

ENGINES = ("reference", "mujoco")
RIGS = ("isometric", "lever", "pulley")


def register(sub) -> None:
    p = sub.add_parser(
        "simulate",
        help="simulate a contraction experiment (isometric, isotonic, quick_release, concentric)",
        description="Simulate one thesis contraction experiment and write <name>.csv, <name>.json and <name>.png.",
    )
    p.add_argument("--mode", default="isometric", choices=("isometric", "isotonic", "quick_release", "concentric"))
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


def add_mujoco_options(p: argparse.ArgumentParser, rigs=RIGS) -> None:
    """Options of the MuJoCo engine (shared with ``hillmj video``)."""
    g = p.add_argument_group("MuJoCo engine")
    g.add_argument(
        "--rig",
        default=None,
        choices=rigs,
        help="MJCF rig (default: isometric for isometric, lever for isotonic, pulley for quick_release/concentric)",
    )
    g.add_argument(
        "--apparatus",
        default="ideal",
        choices=("ideal", "realistic"),
        help="apparatus setting: ideal reproduces the reference model (default: %(default)s)",
    )
    g.add_argument("--timestep", type=float, default=None, help="MuJoCo timestep [s] (default: the rig's)")
    g.add_argument(
        "--integrator",
        default=None,
        choices=("euler", "rk4", "implicit", "implicitfast"),
        help="MuJoCo integrator (default: the rig's)",
    )


def rig_from_args(args: argparse.Namespace, muscle, protocol):
    """The MuJoCo rig the options describe, for ``muscle`` (imports MuJoCo lazily)."""
    from ..mujoco import apparatus_for, default_rig_for, make_rig

    name = args.rig or default_rig_for(protocol)
    return make_rig(
        name,
        muscle,
        apparatus_for(name, args.apparatus),
        timestep=args.timestep,
        integrator=args.integrator,
    )


def run(args: argparse.Namespace) -> int:
    from ..simulate import simulate

    if args.engine not in ENGINES:
        raise ValueError(f"--engine {args.engine!r} is not available: expected one of {', '.join(ENGINES)}")
    if args.engine != "mujoco" and (args.rig or args.timestep or args.integrator or args.apparatus != "ideal"):
        raise ValueError("--rig, --apparatus, --timestep and --integrator need --engine mujoco")
    out = OutputDir(args.out, force=args.force)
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


def write_simulation(out: OutputDir, name: str, result) -> None:
    """CSV of the trajectory, JSON of the set-up and events, PNG plot (shared by engines)."""
    from ..plotting import plot_simulation

    out.write_csv(f"{name}.csv", result.columns())
    out.write_json(
        f"{name}.json",
        {
            "engine": result.engine,
            "mode": result.protocol.mode,
            "protocol": {k: v for k, v in dataclasses.asdict(result.protocol).items() if k != "stimulation"},
            "stimulation": repr(result.protocol.get_stimulation()),
            "muscle": {
                "name": result.muscle.name,
                "variant": result.muscle.variant,
                "parameters": dict(zip(result.muscle.parameter_names, result.muscle.to_array().tolist())),
                "l_mtc_ref": result.muscle.l_mtc_ref,
            },  # fmt: skip
            "events": [dataclasses.asdict(e) for e in result.events],
            "status": result.status.value,
            "message": result.message,
            "stats": dataclasses.asdict(result.stats),
            **({"mujoco": _mujoco_setup(result)} if result.engine == "mujoco" else {}),
        },
    )
    out.write_figure(f"{name}.png", plot_simulation(result))


def _mujoco_setup(result) -> dict:
    """The rig, apparatus, timestep and integrator of a MuJoCo result (for the JSON)."""
    extra = result.extra
    app = extra.get("apparatus")
    return {
        "rig": extra.get("rig"),
        "apparatus": {"type": type(app).__name__, **dataclasses.asdict(app)} if app is not None else None,
        "timestep_s": extra.get("timestep_s"),
        "integrator": extra.get("integrator"),
    }
