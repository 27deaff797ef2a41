"""Named errors and warnings of the reconstruction (all errors are ValueErrors, so the command
line reports them as one line with exit code 2). Malformed recordings raise
:class:`hillmj.recordings.RecordingError`; a bad regularisation weight raises the solvers'
:class:`~hillmj.control.errors.InvalidRegularisationError`."""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import TypeVar

from ..control.errors import InvalidRegularisationError, ReconstructionError
from ..recordings import RecordingError

__all__ = [
    "ReconstructionError",
    "RecordingTooShortError",
    "InvalidRegularisationError",
    "EngineError",
    "TargetOutOfReachError",
    "TargetOutOfReachWarning",
    "MissingDependencyError",
    "reach_warnings",
]

T = TypeVar("T")


class RecordingTooShortError(RecordingError):
    """The recording is shorter than the time the model needs to respond to a stimulation
    step (its settling time), so the stimulation cannot be identified from it."""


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


def reach_warnings(fn: Callable[..., T], *args, **kwargs) -> tuple[T, list[str]]:
    """Call ``fn`` and return ``(its value, the texts of the TargetOutOfReachWarning it raised,
    each once, in order)``: the caller reports them in its own way. Other warnings raised inside
    are recorded with them and dropped."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", TargetOutOfReachWarning)
        value = fn(*args, **kwargs)
    texts = [str(w.message) for w in caught if issubclass(w.category, TargetOutOfReachWarning)]
    return value, list(dict.fromkeys(texts))
