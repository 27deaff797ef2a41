"""Named input errors of the optimal-control solvers (all ValueErrors, so the command line
reports them as one line with exit code 2). The reconstruction's own errors, which derive from
:class:`ReconstructionError`, are in :mod:`hillmj.reconstruction.errors`."""

from __future__ import annotations

from .._deprecated import forward_names

__all__ = ["ReconstructionError", "InvalidRegularisationError"]


class ReconstructionError(ValueError):
    """Base class of the input errors of an optimal-control problem and of the stimulation
    reconstruction built on it (:mod:`hillmj.reconstruction`)."""


class InvalidRegularisationError(ReconstructionError):
    """The regularisation weight α (Eq 6.2, 7.18) is not a positive finite number."""


# deprecated since issue 13: the reconstruction's own errors
__getattr__ = forward_names(__name__, {
    "hillmj.reconstruction.errors": ("RecordingTooShortError", "EngineError", "TargetOutOfReachError",
                                     "TargetOutOfReachWarning", "MissingDependencyError"),
})  # fmt: skip
