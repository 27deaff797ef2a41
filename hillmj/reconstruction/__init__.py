"""The main job: recover the neural stimulation σ(t) behind a recorded MTC force (isometric) or
MTC length (a concentric lift), by four methods scored alike (thesis Ch 7-9).

One signature and one result type::

    from hillmj.reconstruction import reconstruct_ocp
    from hillmj.recordings import read_recording
    recording = read_recording("my_recording.csv")      # time_s, force_N [, sigma]
    result = reconstruct_ocp(muscle, hillmj.Isometric(l_mtc=0.0615), recording, alpha=1e-3)
    result.sigma, result.output, result.objective.total, result.sigma_rmse, result.status

Modules, in the order data flows through them:

* :mod:`.errors` — the named input errors and the out-of-reach warning.
* :mod:`.muscle_ocp` — the muscle OCP discretised (Eqs 7.18-7.23, RK4 with its exact discrete
  adjoint): :class:`MuscleSystem`, the system the adjoint method optimises.
* :mod:`.engines` — the forward models σ is replayed and scored on, and the one switch between
  the reference model and the MuJoCo rig (:func:`forward_model`); :mod:`.mujoco_engine` is the
  rig as engine, ASM fine model and OCP system (MuJoCo is imported only when it is used).
* :mod:`.problem` — inputs checked once, the objective (Eq 7.18), :class:`ReconstructionResult`.
* :mod:`.coarse` — ASM's coarse models (Ch 9.2) and the coarse-model start σ̂.
* :mod:`.methods` — ``ocp``, ``asm``, ``direct``, ``rl``; :mod:`.registry` names them.
* :mod:`.experiment` — the experiment behind a recording (arguments, else its sidecar).
* :mod:`.job` — all methods on one recording, and on several (``hillmj reconstruct``).
* :mod:`.comparison` — the adjoint and direct methods side by side, and at the thesis lengths.
* :mod:`.scoring` — what a reconstructed σ shows (the thesis' features, the quality bar).
* :mod:`.report`, :mod:`.plots`, :mod:`.video` — what is written, drawn and filmed.
"""

from .coarse import ConcentricCoarseModel, GridCoarseModel, IsometricCoarseModel, coarse_sigma
from .engines import ENGINES, ForwardModel, ReferenceForwardModel, forward_model
from .errors import (
    EngineError,
    InvalidRegularisationError,
    MissingDependencyError,
    ReconstructionError,
    RecordingTooShortError,
    TargetOutOfReachError,
    TargetOutOfReachWarning,
)
from .experiment import ReconstructionSetup, muscle_for, setup_for
from .job import DEFAULT_ALPHA, METHOD_DEFAULTS, ReconstructionRun, check_inputs, reconstruct
from .methods import (
    AlphaChoice,
    discrepancy_alpha,
    reconstruct_asm,
    reconstruct_direct,
    reconstruct_ocp,
    reconstruct_rl,
)
from .muscle_ocp import MuscleSystem
from .problem import AchievableRange, ObjectiveTerms, ReconstructionResult
from .registry import METHOD_NAMES, RECONSTRUCTORS, method_available
from .scoring import StimulationFeatures, saturation_sigma, stimulation_features, stimulation_gain

__all__ = [
    "reconstruct_ocp",
    "reconstruct_asm",
    "reconstruct_direct",
    "reconstruct_rl",
    "ReconstructionResult",
    "ObjectiveTerms",
    "AchievableRange",
    "ForwardModel",
    "ReferenceForwardModel",
    "MujocoForwardModel",
    "MujocoSystem",
    "ENGINES",
    "forward_model",
    "MuscleSystem",
    "IsometricCoarseModel",
    "GridCoarseModel",
    "ConcentricCoarseModel",
    "coarse_sigma",
    "AlphaChoice",
    "discrepancy_alpha",
    "RECONSTRUCTORS",
    "METHOD_NAMES",
    "method_available",
    "ReconstructionSetup",
    "setup_for",
    "muscle_for",
    "check_inputs",
    "reconstruct",
    "ReconstructionRun",
    "DEFAULT_ALPHA",
    "METHOD_DEFAULTS",
    "StimulationFeatures",
    "stimulation_features",
    "saturation_sigma",
    "stimulation_gain",
    "ReconstructionError",
    "RecordingTooShortError",
    "InvalidRegularisationError",
    "EngineError",
    "MissingDependencyError",
    "TargetOutOfReachError",
    "TargetOutOfReachWarning",
]

_MUJOCO_ENGINE = ("MujocoForwardModel", "MujocoSystem")


def __getattr__(name: str):
    # the MuJoCo engine on first use: importing hillmj.reconstruction must not import mujoco
    if name in _MUJOCO_ENGINE:
        from . import mujoco_engine

        return getattr(mujoco_engine, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
