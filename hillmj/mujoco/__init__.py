"""The Hill muscle as a callback-force actuator inside MuJoCo: rigs, protocols, videos.

Quick start::

    import hillmj
    from hillmj.mujoco import IsometricRig, run

    muscle = hillmj.load_muscle("piglet_soleus", activation="start")
    result = run(IsometricRig(muscle), hillmj.Isometric(l_mtc_rel=1.0))
    result.F_MTC  # same samples as hillmj.simulate(muscle, hillmj.Isometric(l_mtc_rel=1.0))

Your own model: declare each Hill actuator in MJCF (see :mod:`hillmj.mujoco.actuator`) and
step it inside ``HillMuscles(model).activate()``.
"""

from .actuator import (
    DECLARATION_PREFIX,
    HillDeclaration,
    HillDeclarationError,
    HillMuscles,
    HillStateError,
    MuscleState,
    callbacks_installed,
    declarations,
)
from .experiments import CoContraction, default_rig_for, run, task_for
from .rigs import (
    INTEGRATORS,
    RIGS,
    AntagonistRig,
    ArmApparatus,
    IsometricApparatus,
    IsometricRig,
    LeverApparatus,
    LeverRig,
    PulleyApparatus,
    PulleyRig,
    Rig,
    apparatus_for,
    make_rig,
)

__all__ = [
    "DECLARATION_PREFIX",
    "HillDeclaration",
    "HillDeclarationError",
    "HillMuscles",
    "HillStateError",
    "MuscleState",
    "callbacks_installed",
    "declarations",
    "run",
    "task_for",
    "default_rig_for",
    "CoContraction",
    "Rig",
    "IsometricRig",
    "LeverRig",
    "PulleyRig",
    "AntagonistRig",
    "IsometricApparatus",
    "LeverApparatus",
    "PulleyApparatus",
    "ArmApparatus",
    "RIGS",
    "INTEGRATORS",
    "make_rig",
    "apparatus_for",
]
