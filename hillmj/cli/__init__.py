"""The ``hillmj`` command line.

Each subcommand lives in its own module exposing ``register(subparsers)``, which adds an
argparse parser whose ``func`` default takes the parsed arguments and returns an exit code.
Argument parsing stays here and in those modules; the numerics they call never print.
Errors a user can fix (bad values, existing outputs, missing optional dependencies) end the
program with a one-line message and exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from collections.abc import Sequence

from ..io import OutputExistsError

# the order of ``hillmj --help``; modules named ``<name>_cmd`` not listed here follow alphabetically
_ORDER = ("simulate", "stability", "video", "sensitivity", "estimate", "ocp", "asm", "rl", "reconstruct")


def _subcommands() -> list[str]:
    found = {m.name[: -len("_cmd")] for m in pkgutil.iter_modules(__path__) if m.name.endswith("_cmd")}
    return [n for n in _ORDER if n in found] + sorted(found - set(_ORDER))


class UsageError(Exception):
    """A problem with the user's input, reported as one line with exit code 2."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hillmj",
        description="Hill-type muscle-tendon model (Günther/Haeufle/Rockenfeller) for simulation, MuJoCo and Gymnasium.",
    )
    from .. import __version__

    parser.add_argument("--version", action="version", version=f"hillmj {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in _subcommands():
        importlib.import_module(f"{__name__}.{name}_cmd").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except (UsageError, OutputExistsError, ValueError, KeyError, FileNotFoundError, ImportError) as exc:
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
        print(f"hillmj {args.command}: error: {msg}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
