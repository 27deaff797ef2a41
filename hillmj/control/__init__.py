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

from .._deprecated import forward_names, moved_module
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

# Deprecated since issue 13: what this package and its former modules exported at dfbe0ea, by
# the module it lives in now. They resolve on first use: importing hillmj.control imports
# neither the reconstruction nor the examples, nor MuJoCo.
_R, _M = "hillmj.reconstruction", "hillmj.reconstruction.methods"
_PROBLEM = ("settling_time", "achievable_range", "estimate_noise_std", "evaluate_stimulation", "evaluate_truth",
            "objective_terms")  # fmt: skip
_FORMER_MODULES = {
    "reconstruct": {
        _R: ("ObjectiveTerms", "AchievableRange", "ReconstructionResult", "ForwardModel", "ReferenceForwardModel",
             "reconstruct_ocp", "RECONSTRUCTORS", "METHOD_NAMES", "ENGINES", "forward_model", "AlphaChoice",
             "discrepancy_alpha"),
        f"{_R}.problem": _PROBLEM,
    },
    "muscle_ocp": {f"{_R}.muscle_ocp": ("MuscleSystem", "muscle_sweep", "default_output_scale", "DEFAULT_LENGTH_SCALE",
                                        "ISOMETRIC", "CONCENTRIC")},
    "mujoco_engine": {f"{_R}.mujoco_engine": ("MujocoForwardModel", "MujocoSystem", "HOLDS", "LINEARISATIONS")},
    "direct": {f"{_M}.direct": ("reconstruct_direct", "DirectSolution", "smoothed_model", "SMOOTHING_K")},
    "policy": {f"{_M}.rl": ("reconstruct_rl", "BUNDLED_POLICIES")},
    "plots": {f"{_R}.plots": ("plot_reconstruction", "plot_reconstruction_grid"),
              "hillmj.examples.plots": ("plot_toy_solutions", "plot_dengue")},
    "toy": {"hillmj.examples.toy": ("ToySolution", "THESIS_GRID_STEP", "EXAMPLE_6_2_2_OMEGAS", "EXAMPLE_6_2_3_OMEGAS",
                                    "example_6_2_2_system", "example_6_2_2_target", "example_6_2_2_exact",
                                    "example_6_2_3_target", "solve_example_6_2_2", "solve_example_6_2_3")},
    "dengue": {"hillmj.examples.dengue": ("DengueParameters", "DengueSolution", "dengue_system", "solve_dengue",
                                          "DENGUE_OMEGAS", "TABLE_8_1", "TABLE_8_2")},
}  # fmt: skip
for _name, _homes in _FORMER_MODULES.items():
    moved_module(f"{__name__}.{_name}", _homes)
del _name, _homes

__getattr__ = forward_names(__name__, {
    _R: ("ReconstructionResult", "ObjectiveTerms", "AchievableRange", "ForwardModel", "ReferenceForwardModel",
         "RECONSTRUCTORS", "reconstruct_ocp", "reconstruct_direct", "reconstruct_asm", "MuscleSystem",
         "IsometricCoarseModel", "ConcentricCoarseModel", "RecordingTooShortError", "EngineError",
         "MissingDependencyError", "TargetOutOfReachError", "TargetOutOfReachWarning", "MujocoForwardModel",
         "MujocoSystem"),
    "hillmj.examples.linear_system": ("linear_system_example",),
}, former_modules=_FORMER_MODULES)  # fmt: skip
