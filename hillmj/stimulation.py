"""Neural stimulation σ(t) ∈ [0, 1]: piecewise constant, piecewise linear, or a callable.

Piecewise signals are what the compiled integrator consumes: their breakpoints are
integration breakpoints, so a switch is never stepped across. A Python callable is sampled
on a grid you choose (``Stimulation.from_callable(f, dt=...)``) into a piecewise-linear or
piecewise-constant signal; its value range is checked on that grid.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np

__all__ = ["Stimulation"]


def _as_1d(name: str, x) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim != 1:
        raise ValueError(f"Stimulation {name} must be one-dimensional, got shape {arr.shape}")
    return arr


def _check_values(values: np.ndarray) -> None:
    bad = ~np.isfinite(values) | (values < 0.0) | (values > 1.0)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"stimulation value {float(values[i])!r} at index {i} is invalid: expected a number in [0, 1]")


def _check_times(times: np.ndarray) -> None:
    if not np.all(np.isfinite(times)):
        i = int(np.flatnonzero(~np.isfinite(times))[0])
        raise ValueError(f"stimulation time {float(times[i])!r} at index {i} is invalid: expected a finite number")
    d = np.diff(times)
    if (d <= 0).any():
        i = int(np.flatnonzero(d <= 0)[0])
        raise ValueError(
            f"stimulation times must be strictly increasing: times[{i}] = {float(times[i])!r} >= times[{i + 1}] = {float(times[i + 1])!r}"
        )


@dataclass(frozen=True, eq=False)
class Stimulation:
    """A stimulation signal.

    Use the constructors: :meth:`constant`, :meth:`pulse`, :meth:`piecewise_constant`,
    :meth:`piecewise_linear`, :meth:`from_callable`.

    Attributes:
        kind: ``"constant"`` (piecewise constant) or ``"linear"`` (piecewise linear).
        times: breakpoints (piecewise constant) or knots (piecewise linear) [s].
        values: σ on each piece (len(times)+1 values: before the first breakpoint, between,
            after the last), or σ at the knots (len(times) values; constant outside).
    """

    kind: Literal["constant", "linear"]
    times: np.ndarray
    values: np.ndarray

    def __post_init__(self) -> None:
        times = _as_1d("times", self.times)
        values = _as_1d("values", self.values)
        _check_times(times)
        _check_values(values)
        if self.kind == "constant":
            if values.shape[0] != times.shape[0] + 1:
                raise ValueError(
                    f"piecewise-constant stimulation needs len(values) = len(times) + 1, got {values.shape[0]} values "
                    f"for {times.shape[0]} breakpoints"
                )
        elif self.kind == "linear":
            if values.shape[0] != times.shape[0] or times.shape[0] < 1:
                raise ValueError(
                    f"piecewise-linear stimulation needs as many values as knots (>= 1), got {values.shape[0]} values "
                    f"for {times.shape[0]} knots"
                )
        else:
            raise ValueError(f"Stimulation.kind = {self.kind!r} is invalid: expected 'constant' or 'linear'")
        times.setflags(write=False)
        values.setflags(write=False)
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "values", values)

    # -- constructors ---------------------------------------------------------------------

    @classmethod
    def constant(cls, value: float) -> Stimulation:
        """σ(t) = value for all t."""
        return cls("constant", np.empty(0), np.array([value], dtype=float))

    @classmethod
    def pulse(cls, t_on: float = 0.1, t_off: float = 1.1, amplitude: float = 1.0, baseline: float = 0.0) -> Stimulation:
        """σ = amplitude on [t_on, t_off), baseline elsewhere (thesis Eq 7.17 by default)."""
        return cls(
            "constant", np.array([t_on, t_off], dtype=float), np.array([baseline, amplitude, baseline], dtype=float)
        )

    @classmethod
    def step(cls, t_on: float, amplitude: float = 1.0, baseline: float = 0.0) -> Stimulation:
        """σ = baseline before t_on, amplitude from t_on on."""
        return cls("constant", np.array([t_on], dtype=float), np.array([baseline, amplitude], dtype=float))

    @classmethod
    def piecewise_constant(cls, times, values) -> Stimulation:
        """σ = values[i] on [times[i-1], times[i]); len(values) = len(times) + 1."""
        return cls("constant", _as_1d("times", times), _as_1d("values", values))

    @classmethod
    def samples(cls, t, sigma, *, hold: Literal["zero_order", "linear"] = "linear") -> Stimulation:
        """A sampled signal σ(t[i]) = sigma[i], held (zero order) or linearly interpolated."""
        t = _as_1d("times", t)
        sigma = _as_1d("values", sigma)
        if t.shape != sigma.shape:
            raise ValueError(f"samples: t has {t.shape[0]} entries but sigma has {sigma.shape[0]}")
        if hold == "linear":
            return cls("linear", t, sigma)
        if hold == "zero_order":
            return cls("constant", t[1:], sigma)
        raise ValueError(f"samples: hold = {hold!r} is invalid: expected 'zero_order' or 'linear'")

    @classmethod
    def piecewise_linear(cls, times, values) -> Stimulation:
        """Linear interpolation between knots, constant outside."""
        return cls("linear", _as_1d("times", times), _as_1d("values", values))

    @classmethod
    def from_callable(
        cls,
        func: Callable[[np.ndarray], np.ndarray],
        t_span: tuple[float, float],
        dt: float = 1e-3,
        hold: Literal["zero_order", "linear"] = "linear",
        breakpoints: tuple[float, ...] = (),
    ) -> Stimulation:
        """Sample a vectorised callable on a grid of step ``dt`` (plus ``breakpoints``)."""
        t0, t1 = float(t_span[0]), float(t_span[1])
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"from_callable: dt = {dt!r} is invalid: expected a positive step in s")
        grid = np.union1d(np.linspace(t0, t1, int(np.ceil((t1 - t0) / dt)) + 1), np.asarray(breakpoints, float))
        vals = np.broadcast_to(np.asarray(func(grid), dtype=float), grid.shape).copy()
        return cls.samples(grid, vals, hold=hold)

    # -- evaluation -----------------------------------------------------------------------

    def __call__(self, t) -> np.ndarray:
        """σ(t), right-continuous at breakpoints."""
        t = np.asarray(t, dtype=float)
        if self.kind == "constant":
            return self.values[np.searchsorted(self.times, t, side="right")]
        return np.interp(t, self.times, self.values)

    @property
    def code(self) -> int:
        """Kind code of the compiled integrator (0 constant, 1 linear)."""
        return 0 if self.kind == "constant" else 1

    def breakpoints(self, t0: float = -np.inf, t1: float = np.inf) -> np.ndarray:
        """Breakpoints/knots strictly inside (t0, t1)."""
        return self.times[(self.times > t0) & (self.times < t1)]

    def __repr__(self) -> str:
        return f"Stimulation(kind={self.kind!r}, times={self.times.tolist()}, values={self.values.tolist()})"
