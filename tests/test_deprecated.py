"""The names and modules that moved in issue 13 still resolve at their old place, each with a
DeprecationWarning naming its new home, and are the very objects of the new home."""

import importlib
import subprocess
import sys

import pytest

from hillmj._deprecated import FORWARDS, MOVED_MODULES

# the modules that register forwards when imported
OLD_PLACES = ("hillmj.control", "hillmj.control.asm", "hillmj.control.errors", "hillmj.sensitivity.global_sa",
              "hillmj.reconstruct", "hillmj.plotting")  # fmt: skip


def _forwards():
    for name in OLD_PLACES:
        importlib.import_module(name)
    return sorted((old, name, new) for old, homes in FORWARDS.items() for name, new in homes.items())


def test_every_forward_warns_and_is_the_new_object():
    forwards = _forwards()
    assert len(forwards) > 100
    for old, name, new in forwards:
        module = importlib.import_module(old)
        with pytest.warns(DeprecationWarning, match=f"{old}.{name} moved to {new}.{name}"):
            value = getattr(module, name)
        assert value is getattr(importlib.import_module(new), name), (old, name)


def test_former_modules_import_and_warn():
    _forwards()
    assert {"hillmj.control.reconstruct", "hillmj.control.toy", "hillmj.control.plots"} <= set(MOVED_MODULES)
    with pytest.warns(DeprecationWarning, match="hillmj.control.reconstruct.reconstruct_ocp moved"):
        from hillmj.control.reconstruct import reconstruct_ocp
    from hillmj.reconstruction import reconstruct_ocp as new

    assert reconstruct_ocp is new
    with pytest.warns(DeprecationWarning, match="hillmj.control.toy moved to hillmj.examples.toy"):
        from hillmj.control import toy
    with pytest.warns(DeprecationWarning, match="solve_example_6_2_2 moved"):
        assert toy.solve_example_6_2_2 is importlib.import_module("hillmj.examples.toy").solve_example_6_2_2
    with pytest.raises(AttributeError, match="has no attribute 'nope'"):
        toy.nope  # noqa: B018


def test_old_places_import_nothing_of_the_new_homes():
    code = ("import sys, hillmj.control, hillmj.control.asm, hillmj.reconstruct, hillmj.plotting, hillmj.sensitivity.global_sa; "
            "print(sorted(m for m in sys.modules if m.startswith(('hillmj.reconstruction', 'hillmj.examples', "
            "'mujoco'))))")  # fmt: skip
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.strip() == "[]"
