"""Optimal control (adjoint and direct collocation) and aggressive space mapping (thesis Ch 6-9).

Recover the neural stimulation σ(t) from a recorded MTC force (isometric) or MTC length
(concentric lift). The three reconstructions share one signature and one result type::

    from hillmj.control import Recording, reconstruct_ocp, reconstruct_direct, reconstruct_asm
    result = reconstruct_ocp(muscle, hillmj.Isometric(l_mtc=0.0615), recording, alpha=0.1)
    result.sigma, result.output, result.objective.total, result.sigma_rmse, result.status

Modules: :mod:`.ocp` (the general tracking-problem solver with discrete adjoints),
:mod:`.muscle_ocp` (Eqs 7.18-7.23 on the reference model), :mod:`.reconstruct` (recordings,
results, synthetic data, input checks, the indirect method), :mod:`.direct` (CasADi/IPOPT
collocation), :mod:`.asm` (Algorithm 3), :mod:`.toy` (Ch 6 examples), :mod:`.dengue` (Ch 8),
:mod:`.plots` (figures).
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
    InvalidRegularisationError,
    MissingDependencyError,
    ReconstructionError,
    RecordingError,
    RecordingTooShortError,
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
    Recording,
    ReferenceForwardModel,
    reconstruct_ocp,
    synthetic_recording,
)

__all__ = [
    "Recording",
    "ReconstructionResult",
    "ObjectiveTerms",
    "AchievableRange",
    "ForwardModel",
    "ReferenceForwardModel",
    "RECONSTRUCTORS",
    "reconstruct_ocp",
    "reconstruct_direct",
    "reconstruct_asm",
    "synthetic_recording",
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
    "RecordingError",
    "RecordingTooShortError",
    "InvalidRegularisationError",
    "MissingDependencyError",
    "TargetOutOfReachWarning",
]
