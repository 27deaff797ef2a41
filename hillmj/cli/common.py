"""Options shared by several subcommands."""

from __future__ import annotations

import argparse

from ..params import Muscle
from ..presets import list_presets, load_muscle


def add_muscle_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("muscle")
    g.add_argument(
        "--preset", default="piglet_soleus", choices=sorted(list_presets()), help="base muscle (default: %(default)s)"
    )
    g.add_argument(
        "--activation",
        default=None,
        help="activation variant: hatze, zajac, model1..model5b, start, ch7_zajac, ch7_hatze (piglet) or haeufle (mus01)",
    )
    g.add_argument(
        "--hatze-form", choices=("compact", "gamma"), default=None, help="Hatze ODE form (default compact, Eq 3.5)"
    )
    g.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override a parameter by its flat name, e.g. --set l_see0=0.040 --set l_mtc_ref=0.06155",
    )


def muscle_from_args(args: argparse.Namespace) -> Muscle:
    overrides: dict[str, float | str] = {}
    for item in args.set:
        if "=" not in item:
            raise ValueError(f"--set {item!r} is invalid: expected NAME=VALUE")
        name, value = item.split("=", 1)
        try:
            overrides[name.strip()] = float(value)
        except ValueError:
            raise ValueError(f"--set {item!r} is invalid: {value!r} is not a number") from None
    if args.hatze_form:
        overrides["hatze_form"] = args.hatze_form
    return load_muscle(args.preset, activation=args.activation, **overrides)
