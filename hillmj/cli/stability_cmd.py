"""``hillmj stability``: the Chapter 2 figures and tables."""

from __future__ import annotations

import argparse

from ..io import OutputDir
from ..params import HATZE_PARAMETER_NAMES, ZAJAC_PARAMETER_NAMES
from ..presets import apply_parameters, load_muscle
from ..report import STABILITY_FIGURES, STABILITY_TABLES, write_stability
from .common import PARAMETER_FILE_HELP, parameter_file

# the named set-ups: (parameter overrides, what they are)
SETUPS = {
    "reference": ({}, "the preset as Ch 5 and Ch 7 use it; does not give Ch 2's equilibrium numbers"),
    "ch2": ({"l_see0": 0.040}, "the tendon slack length Ch 2's equilibrium numbers imply, MODEL.md §4G"),
}


def register(sub) -> None:
    p = sub.add_parser(
        "stability",
        help="equilibria and stability (thesis Ch 2): slope fields, Phi, equilibrium map, Jacobians",
        description="Write the Chapter 2 figures (Figs 2.1, 2.3, 2.5-2.8) and tables into a directory.",
    )
    p.add_argument("--preset", default=None, choices=("piglet_soleus", "mus01"),
                   help="base muscle (default: the --params file's, else piglet_soleus)")  # fmt: skip
    p.add_argument("--hatze", default=None,
                   help="Hatze variant (default: the --params file's activation if it is a Hatze one, else start for "
                        "the piglet, haeufle for mus01)")  # fmt: skip
    p.add_argument(
        "--zajac",
        default=None,
        help="Zajac variant (default: the --params file's activation if it is a Zajac one, else ch7_zajac)",
    )
    p.add_argument("--params", metavar="FILE", default=None,
                   help=PARAMETER_FILE_HELP + "; its MTC values set both muscles, its activation values the muscle "
                        "of their kind")  # fmt: skip
    p.add_argument("--l-mtc-ref", type=float, default=None,
                   help="reference MTC length [m]; Ch 2 implies 0.06155 (the default for the piglet unless the "
                        "--params file gives one)")  # fmt: skip
    p.add_argument("--setup", choices=tuple(SETUPS), default="reference",
                   help="reference: the preset as Ch 5/7 use it (l_SEE,0 = 0.045 m); ch2: l_SEE,0 = 0.040 m, the value "
                        "Ch 2's equilibria imply (0.67/0.95 l_CE,opt at 0.9 l_ref, MODEL.md §4G) (default %(default)s)")  # fmt: skip
    p.add_argument("--l-see0", type=float, default=None,
                   help="SEE slack length [m]; Ch 2's equilibrium numbers imply 0.040 (MODEL.md §4G), Ch 5/7 use 0.045")  # fmt: skip
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--force", action="store_true", help="overwrite existing files")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    with OutputDir(args.out, force=args.force) as out:
        return _run(args, out)


def _run(args: argparse.Namespace, out: OutputDir) -> int:
    out.check(STABILITY_FIGURES + STABILITY_TABLES)
    base, values, origin = parameter_file(args)
    preset = args.preset or base.get("preset", "piglet_soleus")
    overrides: dict = {}
    if args.l_mtc_ref is not None:
        overrides["l_mtc_ref"] = args.l_mtc_ref
    elif preset == "piglet_soleus" and "l_mtc_ref" not in values:
        overrides["l_mtc_ref"] = 0.06155
    if args.setup != "reference" and args.l_see0 is not None:
        raise ValueError(f"--setup {args.setup} and --l-see0 both set l_SEE,0: expected one of them")
    overrides.update(SETUPS[args.setup][0])
    if args.l_see0 is not None:
        overrides["l_see0"] = args.l_see0
    chosen = base.get("activation")
    kind = load_muscle(preset, activation=chosen).activation_kind if chosen else None
    variants = {"hatze": args.hatze or (chosen if kind == "hatze" else "hatze"),
                "zajac": args.zajac or (chosen if kind == "zajac" else "ch7_zajac")}  # fmt: skip
    other = {"hatze": set(ZAJAC_PARAMETER_NAMES) - set(HATZE_PARAMETER_NAMES),
             "zajac": set(HATZE_PARAMETER_NAMES) - set(ZAJAC_PARAMETER_NAMES)}  # fmt: skip
    muscles = {}
    for k, variant in variants.items():
        m = load_muscle(preset, activation=variant)
        if m.activation_kind != k:
            raise ValueError(f"--{k} {variant!r} is invalid: it is a {m.activation_kind} variant, expected a {k} one")
        m = apply_parameters(m, {n: v for n, v in values.items() if n not in other[k]}, origin)
        muscles[k] = m.with_parameters(**overrides)
    hatze, zajac = muscles["hatze"], muscles["zajac"]
    setup = f"{args.setup} ({SETUPS[args.setup][1]}; l_SEE,0 = {hatze.see.l_see0:g} m)"
    write_stability(out, hatze, zajac, setup=setup)
    print(f"set-up: {setup}")
    print(f"wrote {len(STABILITY_FIGURES)} figures and {len(STABILITY_TABLES)} tables to {out.root}")
    return 0
