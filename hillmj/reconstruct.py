"""Deprecated since issue 13: the main job is :mod:`hillmj.reconstruction` (its job in
:mod:`hillmj.reconstruction.job`). Every name this module had still resolves here, with a
:class:`DeprecationWarning` naming its new home."""

from __future__ import annotations

from ._deprecated import forward_names

__getattr__ = forward_names(__name__, {
    "hillmj.reconstruction": ("ReconstructionSetup", "setup_for", "muscle_for", "method_available", "check_inputs",
                              "reconstruct", "ReconstructionRun", "METHOD_DEFAULTS", "DEFAULT_ALPHA",
                              "StimulationFeatures", "stimulation_features", "saturation_sigma", "stimulation_gain"),
})  # fmt: skip
