"""Test functions of global sensitivity analysis whose indices are known in closed form: the
Ishigami and Sobol' G functions, on which :mod:`hillmj.sensitivity.global_sa`'s estimators are
proven before they are applied to the muscle (as SALib's ``test_functions``)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..sensitivity.global_sa import Problem

__all__ = ["ishigami", "ishigami_indices", "sobol_g", "sobol_g_indices", "problem_for"]


def ishigami(x: np.ndarray, a: float = 7.0, b: float = 0.1) -> np.ndarray:
    """Ishigami function sin x1 + a sin² x2 + b x3⁴ sin x1 on [-π, π]³."""
    x = np.asarray(x)
    return np.sin(x[:, 0]) + a * np.sin(x[:, 1]) ** 2 + b * x[:, 2] ** 4 * np.sin(x[:, 0])


def ishigami_indices(a: float = 7.0, b: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """Analytic first-order and total indices of :func:`ishigami`."""
    v1 = 0.5 * (1 + b * np.pi**4 / 5) ** 2
    v2 = a**2 / 8
    v13 = b**2 * np.pi**8 * (1 / 18 - 1 / 50)
    v = v1 + v2 + v13
    return np.array([v1, v2, 0.0]) / v, np.array([v1 + v13, v2, v13]) / v


def sobol_g(x: np.ndarray, a: Sequence[float] = (0.0, 1.0, 4.5, 9.0, 99.0, 99.0)) -> np.ndarray:
    """Sobol' G function Π (|4x_i - 2| + a_i)/(1 + a_i) on [0, 1]^N."""
    a = np.asarray(a, dtype=float)
    return np.prod((np.abs(4 * np.asarray(x) - 2) + a) / (1 + a), axis=1)


def sobol_g_indices(a: Sequence[float] = (0.0, 1.0, 4.5, 9.0, 99.0, 99.0)) -> tuple[np.ndarray, np.ndarray]:
    """Analytic first-order and total indices of :func:`sobol_g`."""
    a = np.asarray(a, dtype=float)
    vi = 1 / (3 * (1 + a) ** 2)
    v = np.prod(1 + vi) - 1
    total = np.array([vi[i] * np.prod(np.delete(1 + vi, i)) for i in range(a.size)]) / v
    return vi / v, total


def problem_for(function: str) -> Problem:
    """The input box of a test function (``"ishigami"`` or ``"sobol_g"``)."""
    if function == "ishigami":
        return Problem(("x1", "x2", "x3"), np.full(3, -np.pi), np.full(3, np.pi))
    if function == "sobol_g":
        return Problem(tuple(f"x{i + 1}" for i in range(6)), np.zeros(6), np.ones(6))
    raise ValueError(f"unknown test function {function!r}: expected 'ishigami' or 'sobol_g'")
