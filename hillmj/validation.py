"""The checks of parameter and protocol fields, with one message style.

Every message names the field, the offending value and what was expected::

    ContractileElement.f_max = -1.0 is invalid: expected a value > 0 (maximum isometric force, N)

``what`` says what the quantity is and its unit. The checks return the value as a float so a
caller can go on with it; they import nothing of hillmj, so any module may use them.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["check", "finite", "positive", "nonnegative", "in_open", "in_closed"]


def check(owner: str, name: str, value, ok: bool, expected: str) -> None:
    """Raise ``ValueError`` naming ``owner.name``, ``value`` and ``expected`` unless ``ok``."""
    if not ok:
        raise ValueError(f"{owner}.{name} = {value!r} is invalid: expected {expected}")


def finite(owner: str, name: str, value) -> float:
    """``value`` as a float; it must be a real number (not a bool), not NaN or infinity."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ValueError(f"{owner}.{name} = {value!r} is invalid: expected a real number")
    v = float(value)
    check(owner, name, value, math.isfinite(v), "a finite number (got NaN or infinity)")
    return v


def positive(owner: str, name: str, value, what: str) -> float:
    """A finite ``value`` > 0."""
    v = finite(owner, name, value)
    check(owner, name, value, v > 0.0, f"a value > 0 ({what})")
    return v


def nonnegative(owner: str, name: str, value, what: str) -> float:
    """A finite ``value`` >= 0."""
    v = finite(owner, name, value)
    check(owner, name, value, v >= 0.0, f"a value >= 0 ({what})")
    return v


def in_open(owner: str, name: str, value, lo: float, hi: float, what: str) -> float:
    """A finite ``value`` in (lo, hi)."""
    v = finite(owner, name, value)
    check(owner, name, value, lo < v < hi, f"a value in ({lo:g}, {hi:g}) ({what})")
    return v


def in_closed(owner: str, name: str, value, lo: float, hi: float, what: str) -> float:
    """A finite ``value`` in [lo, hi]."""
    v = finite(owner, name, value)
    check(owner, name, value, lo <= v <= hi, f"a value in [{lo:g}, {hi:g}] ({what})")
    return v
