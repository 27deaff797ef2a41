"""The ``hillmj`` command line.

Each subcommand lives in its own module exposing ``register(subparsers)``, which adds an
argparse parser whose ``func`` default takes the parsed arguments and returns an exit code.
Argument parsing stays here and in those modules; the numerics they call never print.
One error boundary for every command: an error a user can fix (bad values, existing or
unwritable outputs, missing optional dependencies, hillmj's named errors such as a simulation
that fails for the given parameters) ends the program with a one-line message and exit code 2;
anything else with a one-line message, a request to report it and exit code 1; Ctrl-C with one
line and exit code 130 (also where the interruption surfaces as another error raised while it
unwound, such as a broken pipe to a worker process the same Ctrl-C ended). ``hillmj --debug ...``
(or ``HILLMJ_DEBUG=1``) shows the traceback instead.
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys
import warnings
from collections.abc import Sequence

from ..io import OutputExistsError, interrupted, remember_interrupts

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
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error instead of one line")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in _subcommands():
        importlib.import_module(f"{__name__}.{name}_cmd").register(sub)
    return parser


_INPUT_ERRORS = (UsageError, OutputExistsError, OSError, ValueError, KeyError, TypeError, ImportError)


def _is_input_error(exc: BaseException) -> bool:
    # hillmj's own named errors (SimulationError, HillStateError, InvalidStateError, ...) come from
    # the parameters, data or options a user gave
    return isinstance(exc, _INPUT_ERRORS) or type(exc).__module__.split(".")[0] == "hillmj"


def _during_ctrl_c(exc: BaseException) -> bool:
    """Whether ``exc`` was raised while a KeyboardInterrupt unwound: e.g. the pipe of a worker
    process that the same Ctrl-C ended breaking under a clean-up. What the user did, and is told
    about, is the Ctrl-C."""
    seen = set()
    cause = exc.__context__
    while cause is not None and id(cause) not in seen:
        if isinstance(cause, KeyboardInterrupt):
            return True
        seen.add(id(cause))
        cause = cause.__context__
    return False


def _one_line(exc: BaseException) -> str:
    msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
    return " ".join(str(msg).split()) or type(exc).__name__


def _one_line_warning(command: str):
    def show(message, category, filename, lineno, file=None, line=None) -> None:
        print(f"hillmj {command}: warning: {_one_line(message)}", file=sys.stderr if file is None else file)

    return show


def _debug_from_environment() -> bool:
    return os.environ.get("HILLMJ_DEBUG", "") not in ("", "0")


def main(argv: Sequence[str] | None = None) -> int:
    remember_interrupts()
    try:
        parser = build_parser()  # imports every subcommand: a second or more of the start
    except KeyboardInterrupt:
        if _debug_from_environment() or "--debug" in (sys.argv[1:] if argv is None else argv):
            raise
        print("hillmj: interrupted", file=sys.stderr)
        return 130
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    debug = args.debug or _debug_from_environment()
    try:
        with warnings.catch_warnings():
            if not debug:  # a warning is one line too, not Python's file:line and source echo
                warnings.showwarning = _one_line_warning(args.command)
            code = int(args.func(args) or 0)
        if interrupted():  # a Ctrl-C whose KeyboardInterrupt a finaliser dropped
            raise KeyboardInterrupt
        return code
    except KeyboardInterrupt:
        if debug:
            raise
        print(f"hillmj {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        if debug:
            raise
        if _during_ctrl_c(exc):
            print(f"hillmj {args.command}: interrupted", file=sys.stderr)
            return 130
        if _is_input_error(exc):
            print(f"hillmj {args.command}: error: {_one_line(exc)}", file=sys.stderr)
            return 2
        print(
            f"hillmj {args.command}: internal error: {type(exc).__name__}: {_one_line(exc)} "
            "(please report it; hillmj --debug shows the traceback)",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
