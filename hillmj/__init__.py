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

from .dynamics import Jacobian, Model
from .equilibrium import Equilibrium, NoEquilibriumError, find_equilibrium
from .forces import MTCForces, mtc_force_gradients, mtc_forces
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
from .protocols import Concentric, Isometric, Isotonic, QuickRelease, thesis_protocols
from .simulate import SimulationError, SimulationResult, SolverStatus, simulate
from .stimulation import Stimulation

__version__ = "0.1.0"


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
    "thesis_protocols",
    "simulate",
    "SimulationResult",
    "SimulationError",
    "SolverStatus",
    "__version__",
]
