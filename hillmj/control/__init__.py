"""Optimal control (adjoint and direct collocation) and aggressive space mapping (thesis Ch 6-9).

Recover the neural stimulation σ(t) from a recorded MTC force (isometric) or MTC length
(concentric lift). The three reconstructions share one signature and one result type::

    from hillmj.control import reconstruct_ocp, reconstruct_direct, reconstruct_asm
    from hillmj.recordings import read_recording
    recording = read_recording("my_recording.csv")      # time_s, force_N [, sigma]
    result = reconstruct_ocp(muscle, hillmj.Isometric(l_mtc=0.0615), recording, alpha=1e-3)
    result.sigma, result.output, result.objective.total, result.sigma_rmse, result.status

Modules: :mod:`.ocp` (the general tracking-problem solver with discrete adjoints),
:mod:`.muscle_ocp` (Eqs 7.18-7.23 on the reference model), :mod:`.reconstruct` (forward
models, results, input checks, the indirect method), :mod:`.direct` (CasADi/IPOPT
collocation), :mod:`.asm` (Algorithm 3), :mod:`.toy` (Ch 6 examples), :mod:`.dengue` (Ch 8),
:mod:`.plots` (figures), :mod:`.mujoco_engine` (the MuJoCo rig as engine, fine model and OCP
system; ``MujocoForwardModel`` and ``MujocoSystem`` are importable from here, and MuJoCo is
imported only when they are first used).
"""

from .asm import (
    ASMSolution,
    ConcentricCoarseModel,
    IsometricCoarseModel,
    aggressive_space_mapping,
    linear_system_example,
    reconstruct_asm,
)
from .direct import reconstruct_direct
from .errors import (
    EngineError,
    InvalidRegularisationError,
    MissingDependencyError,
    ReconstructionError,
    RecordingTooShortError,
    TargetOutOfReachError,
    TargetOutOfReachWarning,
)
from .muscle_ocp import MuscleSystem
from .ocp import OptimizerStatus, RK4System, TrackingProblem, TrackingSolution, solve_tracking
from .reconstruct import (
    RECONSTRUCTORS,
    AchievableRange,
    ForwardModel,
    ObjectiveTerms,
    ReconstructionResult,
    ReferenceForwardModel,
    reconstruct_ocp,
)

__all__ = [
    "ReconstructionResult",
    "ObjectiveTerms",
    "AchievableRange",
    "ForwardModel",
    "ReferenceForwardModel",
    "RECONSTRUCTORS",
    "reconstruct_ocp",
    "reconstruct_direct",
    "reconstruct_asm",
    "RK4System",
    "MuscleSystem",
    "TrackingProblem",
    "TrackingSolution",
    "OptimizerStatus",
    "solve_tracking",
    "aggressive_space_mapping",
    "ASMSolution",
    "linear_system_example",
    "IsometricCoarseModel",
    "ConcentricCoarseModel",
    "ReconstructionError",
    "RecordingTooShortError",
    "InvalidRegularisationError",
    "EngineError",
    "MissingDependencyError",
    "TargetOutOfReachError",
    "TargetOutOfReachWarning",
    "MujocoForwardModel",
    "MujocoSystem",
]

_MUJOCO_ENGINE = ("MujocoForwardModel", "MujocoSystem")


def __getattr__(name: str):
    # the MuJoCo engine on first use: importing hillmj.control must not import mujoco
    if name in _MUJOCO_ENGINE:
        from . import mujoco_engine

        return getattr(mujoco_engine, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
