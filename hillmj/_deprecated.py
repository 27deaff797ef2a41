"""Names and modules that moved (issue 13) still resolve at their old place, with a
:class:`DeprecationWarning` naming the new home.

The new home is given by its module name and imported only when an old name is used, so an
old place (``hillmj.control``) does not import the packages its names moved to (a forward is
not an import of the old module's own code: the import graph of ``tests/test_import_graph.py``
leaves it out, and ``tests/test_deprecated.py`` checks every forward against its new home).
This module imports nothing of hillmj.
"""

from __future__ import annotations

import importlib
import sys
import types
import warnings
from collections.abc import Callable, Iterable, Mapping

FORWARDS: dict[str, dict[str, str]] = {}
"""old module -> {old public name -> the module it lives in now}, every forward registered."""

MOVED_MODULES: dict[str, str] = {}
"""former module -> its new home (the module most of its names moved to)."""


def _resolve(old: str, name: str):
    homes = FORWARDS.get(old, {})
    if name not in homes:
        raise AttributeError(f"module {old!r} has no attribute {name!r}")
    target = homes[name]
    warnings.warn(f"{old}.{name} moved to {target}.{name}", DeprecationWarning, stacklevel=3)
    return getattr(importlib.import_module(target), name)


def _register(old: str, homes: Mapping[str, Iterable[str]]) -> None:
    forwards = FORWARDS.setdefault(old, {})
    for module, names in homes.items():
        forwards.update(dict.fromkeys(names, module))


def forward_names(
    old: str, homes: Mapping[str, Iterable[str]], former_modules: Iterable[str] = ()
) -> Callable[[str], object]:
    """A module ``__getattr__`` (PEP 562) for ``old``, a module that still exists, resolving
    the names that left it (``homes``: new module -> the names it now holds) and, for a
    package, its ``former_modules`` (registered with :func:`moved_module`)."""
    _register(old, homes)
    submodules = frozenset(former_modules)

    def module_getattr(name: str):
        if name in submodules:
            module = f"{old}.{name}"
            warnings.warn(f"{module} moved to {MOVED_MODULES[module]}", DeprecationWarning, stacklevel=2)
            return sys.modules[module]
        return _resolve(old, name)

    return module_getattr


class _MovedModule(types.ModuleType):
    """A former module: every name of it warns and resolves in its new home."""

    def __getattr__(self, name: str):
        if name.startswith("__"):
            raise AttributeError(name)
        return _resolve(self.__name__, name)

    def __dir__(self) -> list[str]:
        return sorted(FORWARDS.get(self.__name__, {}))


def moved_module(old: str, homes: Mapping[str, Iterable[str]]) -> types.ModuleType:
    """Register the former module ``old``: ``import old`` and ``from old import name`` keep
    working, each name with a warning (``homes``: new module -> the names it now holds; the
    first is the module's new home)."""
    _register(old, homes)
    new = next(iter(homes))
    MOVED_MODULES[old] = new
    module = sys.modules.get(old)
    if not isinstance(module, _MovedModule):
        module = _MovedModule(old, f"Deprecated: moved to {new}.")
        sys.modules[old] = module
    return module
