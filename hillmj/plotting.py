"""Deprecated since issue 13: the figures of simulations and stability are :mod:`hillmj.plots`,
named as every package's figures are. Every name this module had still resolves here, with a
:class:`DeprecationWarning` naming its new home."""

from __future__ import annotations

from ._deprecated import forward_names

__getattr__ = forward_names(__name__, {
    "hillmj.plots": ("plot_simulation", "plot_simulations", "plot_slope_fields", "plot_phi_curves",
                     "plot_equilibrium_map"),
})  # fmt: skip
