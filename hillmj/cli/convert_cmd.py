"""``hillmj convert``: a MuJoCo model's ``<muscle>`` actuators become ``hillmj.muscle`` Hill muscles."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..io import OutputDir, read_parameter_table


def register(sub) -> None:
    p = sub.add_parser(
        "convert",
        help="replace a MuJoCo model's <muscle> actuators by hillmj.muscle plugin actuators",
        description=(
            "Convert every MuJoCo muscle on a tendon of an MJCF model into a hillmj.muscle actuator with parameters "
            "mapped from the native ones (docs/mujoco.md), keeping everything else. Writes OUT and, next to it, "
            "OUT's stem + '.muscles.csv': every muscle's parameters with the source of each value. OUT loads in any "
            "MuJoCo process that has the plugin as the converted model; the command loads it back to check, and warns "
            "where it does not."
        ),
    )
    p.add_argument("model", metavar="IN.xml", help="the MJCF model to convert")
    p.add_argument("--out", required=True, metavar="OUT.xml", help="the converted model")
    p.add_argument(
        "--activation", choices=("hatze", "zajac"), default="hatze", help="activation dynamics (default %(default)s)"
    )
    p.add_argument(
        "--tendon",
        choices=("auto", "elastic", "rigid"),
        default="auto",
        help="tendon form of every muscle: auto (default) makes it rigid where the elastic one is beyond the model's "
        "timestep and says why in the table's tendon row; elastic or rigid for all (a --params tendon row wins)",
    )
    p.add_argument(
        "--integrator",
        choices=("auto", "keep"),
        default="auto",
        help="auto (default): implicitfast for a model integrated by Euler where a rigid muscle's force-velocity "
        "damping is beyond explicit Euler; keep: the model's own integrator",
    )
    p.add_argument(
        "--params", metavar="FILE", default=None,
        help="per-muscle values that replace mapped ones: CSV (actuator,parameter,value - the table this command "
        "writes reads back - or an actuator column and one column per parameter) or JSON {actuator: {parameter: "
        "value}}; flat parameter names, l_mtc_ref, tendon (elastic or rigid), OpenSim's max_isometric_force, "
        "optimal_fiber_length, tendon_slack_length, pennation_angle_at_optimal [rad]",
    )  # fmt: skip
    p.add_argument("--force", action="store_true", help="overwrite OUT.xml and its table")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..mujoco.converter import conversion

    out = Path(args.out)
    if out.suffix.lower() != ".xml":
        raise ValueError(f"--out {args.out!r} is invalid: expected a path ending in .xml")
    table_name = out.stem + ".muscles.csv"
    directory = OutputDir(out.parent if str(out.parent) else ".", force=args.force)
    directory.check([out.name, table_name])
    overrides = None
    if args.params is not None:
        table = read_parameter_table(args.params)
        overrides = {}
        for name, values in table.items():
            kind = values.pop("activation", args.activation)
            if kind != args.activation:
                raise ValueError(
                    f"--params {args.params}: muscle {name!r} has activation {kind!r} but --activation is "
                    f"{args.activation!r}: expected the same (or no activation row)"
                )
            overrides[name] = values
    result = conversion(args.model, activation=args.activation, tendon=args.tendon, integrator=args.integrator,
                        overrides=overrides,
                        overrides_origin=f"--params {Path(args.params).name}" if args.params else "override")  # fmt: skip
    xml = result.to_xml(out.parent)
    rows = result.table()
    columns = {key: [row[key] for row in rows] for key in ("actuator", "parameter", "value", "source")}
    written = directory.write_text(out.name, xml)
    directory.write_csv(table_name, columns)
    for warning in result.warnings:
        print(f"warning: {warning}")
    reloaded = _reload_warning(result, written)
    if reloaded:
        print(f"warning: {reloaded}")
    rigid = sum(m.muscle.tendon == "rigid" for m in result.muscles)
    print(f"converted {len(result.muscles)} muscles ({args.activation} activation, {rigid} rigid tendons): {out}, "
          f"{out.with_name(table_name)}")  # fmt: skip
    return 0


def _reload_warning(result, path: Path) -> str | None:
    """What is wrong with the written file, loaded as MuJoCo loads it, if it is not the conversion."""
    import mujoco

    try:
        model = mujoco.MjModel.from_xml_path(str(path))
    except ValueError as exc:
        message = " ".join(str(exc).split())  # MuJoCo's spans lines
        return f"{path} does not load in MuJoCo ({message}): the converted spec (hillmj.mujoco.conversion) does"
    differences = result.differences(model)
    if not differences:
        return None
    listed = ", ".join(f"{name} (by {value:.3g})" for name, value in list(differences.items())[:6])
    more = f" and {len(differences) - 6} more" if len(differences) > 6 else ""
    return (
        f"{path} compiles to another model than the conversion, in {listed}{more}: MuJoCo's XML writer does not "
        "write this model exactly; the converted spec (hillmj.mujoco.conversion) is exact"
    )
