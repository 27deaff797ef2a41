"""``hillmj stability``: the Chapter 2 figures and tables."""

from __future__ import annotations

import argparse

from ..io import OutputDir
from ..presets import load_muscle
from ..report import STABILITY_FIGURES, STABILITY_TABLES, write_stability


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
    if args.l_see0 is not None:
        overrides["l_see0"] = args.l_see0
    hatze = load_muscle(args.preset, activation=args.hatze or "hatze", **overrides)
    zajac = load_muscle(args.preset, activation=args.zajac, **overrides)

    write_stability(out, hatze, zajac)
    print(f"wrote {len(STABILITY_FIGURES)} figures and {len(STABILITY_TABLES)} tables to {out.root}")
    return 0
