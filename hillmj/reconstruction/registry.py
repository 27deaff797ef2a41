"""The methods by name, and whether a method can run here (its optional dependency installed)."""

from __future__ import annotations

import importlib.util
from collections.abc import Callable, Mapping

from .errors import MissingDependencyError
from .methods import asm, direct, ocp, rl
from .problem import ReconstructionResult

__all__ = ["METHOD_NAMES", "DEFAULT_METHODS", "RECONSTRUCTORS", "method_available"]

METHOD_NAMES = ("ocp", "asm", "direct", "rl", "ocp_tv")
"""Every method; ``all`` of ``hillmj reconstruct`` is :data:`DEFAULT_METHODS`."""

DEFAULT_METHODS = ("ocp", "asm", "direct", "rl")
"""The methods the main job compares by default (the issue's four; ``ocp_tv``, the adjoint
method with a total-variation penalty, on request)."""

_ENTRY_POINTS = {"ocp": (ocp, "reconstruct_ocp"), "asm": (asm, "reconstruct_asm"),
                 "direct": (direct, "reconstruct_direct"), "rl": (rl, "reconstruct_rl"),
                 "ocp_tv": (ocp, "reconstruct_ocp_tv")}  # fmt: skip


class _Registry(Mapping):
    """The methods looked up in their modules at each access (so that a replaced function,
    e.g. a test's stand-in, is the one that runs)."""

    def __getitem__(self, key: str) -> Callable[..., ReconstructionResult]:
        module, name = _ENTRY_POINTS[key]
        return getattr(module, name)

    def __iter__(self):
        return iter(METHOD_NAMES)

    def __len__(self) -> int:
        return len(METHOD_NAMES)


RECONSTRUCTORS: Mapping[str, Callable[..., ReconstructionResult]] = _Registry()
"""Method name -> ``f(muscle, protocol, recording, *, alpha=..., engine=..., ...) -> ReconstructionResult``
(:mod:`hillmj.reconstruction.methods`)."""

_EXTRAS = {"direct": (("casadi",), "direct"), "rl": (("stable_baselines3", "torch"), "rl")}


def method_available(name: str) -> None:
    """Raise if ``name`` is not a method, or its optional dependency is not installed.

    Raises:
        ValueError: unknown method.
        MissingDependencyError: the extra to install is named in the message.
    """
    if name not in METHOD_NAMES:
        raise ValueError(f"unknown method {name!r}: expected one of {', '.join(METHOD_NAMES)} or 'all'")
    modules, extra = _EXTRAS.get(name, ((), ""))
    missing = [m for m in modules if importlib.util.find_spec(m) is None]
    if missing:
        raise MissingDependencyError(
            f"method {name!r} needs the {extra!r} extra ({', '.join(missing)} not installed): "
            f"pip install 'hillmj[{extra}]'" + ("  (install torch==2.13.0 first)" if extra == "rl" else "")
        )
