"""``hillmj stability``: the Chapter 2 figures and tables."""

from __future__ import annotations

import argparse

from ..io import OutputDir
from ..presets import load_muscle
from ..report import STABILITY_FIGURES, STABILITY_TABLES, write_stability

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
    p.add_argument("--preset", default="piglet_soleus", choices=("piglet_soleus", "mus01"))
    p.add_argument("--hatze", default=None, help="Hatze variant (default: start for the piglet, haeufle for mus01)")
    p.add_argument("--zajac", default="ch7_zajac", help="Zajac variant (default %(default)s)")
    p.add_argument("--l-mtc-ref", type=float, default=0.06155,
                   help="reference MTC length [m]; Ch 2 implies 0.06155 (default) for the piglet")  # fmt: skip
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
    overrides: dict = {}
    if args.preset == "piglet_soleus":
        overrides["l_mtc_ref"] = args.l_mtc_ref
    if args.setup != "reference" and args.l_see0 is not None:
        raise ValueError(f"--setup {args.setup} and --l-see0 both set l_SEE,0: expected one of them")
    overrides.update(SETUPS[args.setup][0])
    if args.l_see0 is not None:
        overrides["l_see0"] = args.l_see0
    hatze = load_muscle(args.preset, activation=args.hatze or "hatze", **overrides)
    zajac = load_muscle(args.preset, activation=args.zajac, **overrides)
    setup = f"{args.setup} ({SETUPS[args.setup][1]}; l_SEE,0 = {hatze.see.l_see0:g} m)"
    write_stability(out, hatze, zajac, setup=setup)
    print(f"set-up: {setup}")
    print(f"wrote {len(STABILITY_FIGURES)} figures and {len(STABILITY_TABLES)} tables to {out.root}")
    return 0
