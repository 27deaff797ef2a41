"""The optimal-control solvers of thesis Ch 6-9, independent of the muscle.

* :mod:`.ocp` — tracking-type optimal control, first discretised then optimised consistently:
  the RK4 sweep with its exact discrete adjoint (:func:`~.ocp.rk4_sweep`), any system with box
  bounds on the controls (:class:`RK4System`, :class:`TrackingProblem`), projected
  Gauss-Newton, L-BFGS-B and the thesis' projected gradient method (:func:`solve_tracking`).
* :mod:`.asm` — aggressive space mapping (Algorithm 3, corrected) with the good Broyden update
  and the Sherman-Morrison inverse (:func:`aggressive_space_mapping`).
* :mod:`.errors` — their named input errors.

Applied to the muscle they reconstruct the stimulation behind a recording:
:mod:`hillmj.reconstruction`. The thesis' toy problems, the dengue model and the random linear
system they are proven on are :mod:`hillmj.examples`.

The reconstruction names this package used to export (``reconstruct_ocp``,
``ReconstructionResult``, ``MuscleSystem``, ...) and its former modules (``toy``, ``dengue``,
``reconstruct``, ...) still resolve here, with a :class:`DeprecationWarning` naming their new
home.
"""

from __future__ import annotations

import importlib
import warnings

from .asm import ASMIteration, ASMSolution, aggressive_space_mapping
from .errors import InvalidRegularisationError, ReconstructionError
from .ocp import OptimizerStatus, RK4System, TrackingProblem, TrackingSolution, solve_tracking

__all__ = [
    "RK4System",
    "TrackingProblem",
    "TrackingSolution",
    "OptimizerStatus",
    "solve_tracking",
    "aggressive_space_mapping",
    "ASMSolution",
    "ASMIteration",
    "ReconstructionError",
    "InvalidRegularisationError",
]

# name -> the module it lives in now
_MOVED = {
    **dict.fromkeys(
        (
            "ReconstructionResult", "ObjectiveTerms", "AchievableRange", "ForwardModel", "ReferenceForwardModel",
            "RECONSTRUCTORS", "reconstruct_ocp", "reconstruct_direct", "reconstruct_asm", "MuscleSystem",
            "IsometricCoarseModel", "ConcentricCoarseModel", "RecordingTooShortError", "EngineError",
            "MissingDependencyError", "TargetOutOfReachError", "TargetOutOfReachWarning", "MujocoForwardModel",
            "MujocoSystem",
        ),
        "hillmj.reconstruction",
    ),
    "linear_system_example": "hillmj.examples.linear_system",
}  # fmt: skip

# former module -> its new home
_MOVED_MODULES = {
    "reconstruct": "hillmj.reconstruction",
    "muscle_ocp": "hillmj.reconstruction.muscle_ocp",
    "mujoco_engine": "hillmj.reconstruction.mujoco_engine",
    "direct": "hillmj.reconstruction.methods.direct",
    "policy": "hillmj.reconstruction.methods.rl",
    "plots": "hillmj.reconstruction.plots",
    "toy": "hillmj.examples.toy",
    "dengue": "hillmj.examples.dengue",
}


def __getattr__(name: str):
    # deprecated re-exports, resolved on first use (importing hillmj.control imports neither the
    # reconstruction nor the examples, nor MuJoCo)
    if name in _MOVED_MODULES:
        target = _MOVED_MODULES[name]
        warnings.warn(f"hillmj.control.{name} moved to {target}", DeprecationWarning, stacklevel=2)
        return importlib.import_module(target)
    if name in _MOVED:
        target = _MOVED[name]
        warnings.warn(f"hillmj.control.{name} moved to {target}.{name}", DeprecationWarning, stacklevel=2)
        return getattr(importlib.import_module(target), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
