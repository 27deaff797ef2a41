"""Named errors and warnings of the reconstruction layer (all errors are ValueErrors, so the
command line reports them as one line with exit code 2). Malformed recordings raise
:class:`hillmj.recordings.RecordingError`."""

from __future__ import annotations

from ..recordings import RecordingError

__all__ = [
    "ReconstructionError",
    "RecordingTooShortError",
    "InvalidRegularisationError",
    "EngineError",
    "TargetOutOfReachError",
    "TargetOutOfReachWarning",
    "MissingDependencyError",
]


class ReconstructionError(ValueError):
    """Base class of the input errors of :mod:`hillmj.control`."""


class RecordingTooShortError(RecordingError):
    """The recording is shorter than the time the model needs to respond to a stimulation
    step (its settling time), so the stimulation cannot be identified from it."""


class InvalidRegularisationError(ReconstructionError):
    """The regularisation weight α (Eq 6.2, 7.18) is not a positive finite number."""


class EngineError(ReconstructionError):
    """A forward model (engine, or the system optimised through) cannot run the experiment as
    asked: e.g. a MuJoCo rig whose timestep does not divide the recording's sampling intervals,
    a rig that does not fit the experiment or the muscle, or σ samples of the wrong length."""


class MissingDependencyError(ImportError):
    """An optional dependency of a method is not installed; the message names the extra."""


class TargetOutOfReachError(ReconstructionError):
    """Almost all of the recorded output lies outside what any σ ∈ [0, 1] can produce: the
    experiment (MTC length, mass) or the muscle does not match the recording."""


class TargetOutOfReachWarning(UserWarning):
    """Part of the recorded output lies outside what any σ ∈ [0, 1] can produce; the
    reconstruction then follows the achievable bound (stored in the result) there."""
