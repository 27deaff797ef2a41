"""hillmj: a physiological Hill-type muscle-tendon model for MuJoCo and Gymnasium.

The reference model is the four-element MTC of Günther et al. (2007) / Haeufle et al. (2014)
as analysed in Rockenfeller's thesis (stability, sensitivity, optimal control): contractile
element with bell-shaped force-length and double-hyperbolic force-velocity relation,
parallel elastic element, non-linear/linear serial elastic element and force-dependent
serial damping, driven by Zajac or Hatze activation dynamics.

Quick start::

    import hillmj
    muscle = hillmj.load_muscle("piglet_soleus", activation="start")
    result = hillmj.simulate(muscle, "isometric", l_mtc_rel=1.0)
    result.t, result.F_MTC
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import TYPE_CHECKING

__version__ = "0.1.0"

# The public names, by the module that defines them. They are imported on first use (PEP 562), so
# that `import hillmj` - which MuJoCo also does, through the mujoco.plugins entry point that loads
# the hillmj.muscle plugin into every `import mujoco` - costs only the environment registration.
_EXPORTS = {
    ".dynamics": ("Jacobian", "Model"),
    ".equilibrium": ("Equilibrium", "NoEquilibriumError", "find_equilibrium"),
    ".forces": ("MTCForces", "mtc_force_gradients", "mtc_forces", "rigid_tendon_forces"),
    ".params": (
        "ContractileElement",
        "HatzeActivation",
        "Muscle",
        "ParallelElastic",
        "SerialDamping",
        "SerialElastic",
        "ZajacActivation",
    ),
    ".presets": ("list_presets", "load_muscle"),
    ".protocols": ("Concentric", "Isometric", "Isotonic", "Prescribed", "QuickRelease", "thesis_protocols"),
    ".simulate": ("SimulationError", "SimulationResult", "SolverStatus", "simulate"),
    ".stimulation": ("Stimulation",),
}
_MODULE_OF = {name: module for module, names in _EXPORTS.items() for name in names}

if TYPE_CHECKING:
    from .dynamics import Jacobian, Model
    from .equilibrium import Equilibrium, NoEquilibriumError, find_equilibrium
    from .forces import MTCForces, mtc_force_gradients, mtc_forces, rigid_tendon_forces
    from .params import (
        ContractileElement,
        HatzeActivation,
        Muscle,
        ParallelElastic,
        SerialDamping,
        SerialElastic,
        ZajacActivation,
    )
    from .presets import list_presets, load_muscle
    from .protocols import Concentric, Isometric, Isotonic, Prescribed, QuickRelease, thesis_protocols
    from .simulate import SimulationError, SimulationResult, SolverStatus, simulate
    from .stimulation import Stimulation


def __getattr__(name: str):
    module = _MODULE_OF.get(name)
    if module is None:
        # a subpackage (hillmj.models, hillmj.mujoco, ...), as if it had been imported
        try:
            return importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"{__name__}.{name}":
                raise
            raise AttributeError(f"module 'hillmj' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_MODULE_OF))


class _Package(types.ModuleType):
    """``hillmj.simulate`` is the function: importing the submodule of that name must not replace it."""

    def __setattr__(self, name: str, value) -> None:
        if name == "simulate" and isinstance(value, types.ModuleType):
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


def _register_envs() -> None:
    from .envs.registration import register_envs

    register_envs()


_register_envs()

__all__ = [
    "ContractileElement",
    "ParallelElastic",
    "SerialElastic",
    "SerialDamping",
    "ZajacActivation",
    "HatzeActivation",
    "Muscle",
    "load_muscle",
    "list_presets",
    "mtc_forces",
    "rigid_tendon_forces",
    "mtc_force_gradients",
    "MTCForces",
    "Model",
    "Jacobian",
    "find_equilibrium",
    "Equilibrium",
    "NoEquilibriumError",
    "Stimulation",
    "Isometric",
    "Isotonic",
    "QuickRelease",
    "Concentric",
    "Prescribed",
    "thesis_protocols",
    "simulate",
    "SimulationResult",
    "SimulationError",
    "SolverStatus",
    "__version__",
]
