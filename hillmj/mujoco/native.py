"""MuJoCo's own ``<muscle>`` in place of the Hill actuators: the baseline of speed comparisons.

:func:`native_counterpart` turns a rig's model specification into the same model with each
Hill muscle replaced by a native MuJoCo muscle on the same tendon (rigid tendon, no serial
damping, MuJoCo's piecewise-quadratic force curves, first-order activation). It is not a
physiological equivalent of the Hill muscle, only the same amount of mechanics around it.
"""

from __future__ import annotations

import mujoco

from .plugin import PLUGIN_NAME
from .rigs import Rig

__all__ = ["native_counterpart"]


def native_counterpart(rig: Rig) -> mujoco.MjModel:
    """The rig's model (same apparatus, timestep, integrator) with native muscles.

    Each native muscle gets the Hill muscle's F_max and a length range of 0.8-1.2 times its
    l_MTC,ref (set explicitly, so the compiler does not simulate to find it).
    """
    spec = rig.spec.copy()
    for name in rig.muscle_names:
        muscle = rig.muscle(name)
        old = spec.actuator(name)
        tendon = old.target
        # a new actuator: one that drops its plugin in place does not compile (MuJoCo 4.1)
        spec.delete(old)
        act = spec.add_actuator(name=name, target=tendon, trntype=mujoco.mjtTrn.mjTRN_TENDON)
        act.set_to_muscle(tausmooth=0.0, force=muscle.ce.f_max)
        act.lengthrange = [0.8 * muscle.l_mtc_ref, 1.2 * muscle.l_mtc_ref]
    for instance in list(spec.plugins):
        if instance.plugin_name == PLUGIN_NAME:  # named instances the deleted actuators used
            spec.delete(instance)
    return spec.compile()
