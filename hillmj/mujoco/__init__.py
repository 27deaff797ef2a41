"""The Hill muscle inside MuJoCo: the ``hillmj.muscle`` engine plugin, rigs, protocols, videos.

Quick start::

    import hillmj
    from hillmj.mujoco import IsometricRig, run

    muscle = hillmj.load_muscle("piglet_soleus", activation="start")
    result = run(IsometricRig(muscle), hillmj.Isometric(l_mtc_rel=1.0))
    result.F_MTC  # same samples as hillmj.simulate(muscle, hillmj.Isometric(l_mtc_rel=1.0))

Your own model: declare each Hill muscle as a ``hillmj.muscle`` actuator plugin in MJCF (see
:mod:`hillmj.mujoco.actuator` and ``docs/mujoco.md``). Importing this package loads the plugin
into MuJoCo (once per process); any other MuJoCo host loads :data:`PLUGIN_LIBRARY` with
``mj_loadPluginLibrary`` and runs the same models without Python.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from .plugin import PLUGIN_LIBRARY, PLUGIN_NAME, PluginError, load

load()

# the rest on first use (PEP 562): `import mujoco` imports this package through the plugin's entry
# point, and should not pay for numba and the rigs
_EXPORTS = {
    ".actuator": (
        "HillDeclarationError",
        "HillMuscles",
        "HillStateError",
        "MuscleState",
        "MuscleStatus",
        "SafeTimestep",
        "configure",
        "hill_actuators",
        "plugin_config",
        "safe_timesteps",
    ),
    ".converter": ("Conversion", "ConversionError", "MuscleMapping", "conversion", "convert"),
    ".experiments": ("CoContraction", "default_rig_for", "run", "task_for"),
    ".timestep": ("TimestepComparison", "compare_timesteps"),
    ".rigs": (
        "INTEGRATORS",
        "RIGS",
        "AntagonistRig",
        "ArmApparatus",
        "IsometricApparatus",
        "IsometricRig",
        "LeverApparatus",
        "LeverRig",
        "PulleyApparatus",
        "PulleyRig",
        "Rig",
        "apparatus_for",
        "make_rig",
    ),
}
_MODULE_OF = {name: module for module, names in _EXPORTS.items() for name in names}

if TYPE_CHECKING:
    from .actuator import (
        HillDeclarationError,
        HillMuscles,
        HillStateError,
        MuscleState,
        MuscleStatus,
        SafeTimestep,
        configure,
        hill_actuators,
        plugin_config,
        safe_timesteps,
    )
    from .converter import Conversion, ConversionError, MuscleMapping, conversion, convert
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
    from .timestep import TimestepComparison, compare_timesteps


def __getattr__(name: str):
    module = _MODULE_OF.get(name)
    if module is None:
        raise AttributeError(f"module 'hillmj.mujoco' has no attribute {name!r}")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_MODULE_OF))


__all__ = [
    "PLUGIN_LIBRARY",
    "PLUGIN_NAME",
    "PluginError",
    "load",
    *_MODULE_OF,
]
