"""A model's muscles at its own timestep, against the same run at a fraction of it.

:func:`compare_timesteps` steps a compiled model twice under the same seeded random
piecewise-constant stimulation of its muscles (a level per muscle, drawn uniformly from [0, 1],
every ``hold`` seconds): once at the model's own timestep h and once at h / ``factor``, sampled at
the same times. A step that does not resolve a muscle's fast modes makes its force chatter from
step to step, which the total variation of the force shows (the sum of its changes between
samples: near equal for two runs that resolve the force, many times larger for one that
chatters); where the runs part, the joint angles show it. The muscles are the model's Hill
muscles (``hillmj.muscle`` actuators) or, in a model without them, MuJoCo's own muscles, so a
converted model and its source are measured alike.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import mujoco
import numpy as np

from . import plugin as P
from .actuator import HillMuscles

__all__ = ["TimestepComparison", "compare_timesteps"]


@dataclass(frozen=True)
class TimestepComparison:
    """A run at the model's timestep against a run at a fraction of it (:func:`compare_timesteps`).

    Attributes:
        names: the muscles (actuator names), in actuator order.
        timestep: the first run's timestep h (by default the model's) [s].
        fine_timestep: the fine run's timestep h / factor [s].
        variation: per muscle, the total variation of F_MTC / F_max over the run at h, sampled
            at every step of h [-].
        fine_variation: the same for the fine run, sampled at the same times [-].
        min_variation: the floor of the fine variation in :attr:`ratio` [-].
        angle_difference: the largest difference of a hinge joint's angle between the runs, over
            the samples and the hinge joints [deg] (0 for a model without hinges).
        angle_joint: the joint where it occurs ("" for none).
        finite: whether both runs kept every position, velocity, activation state and force finite.
        warnings: MuJoCo's warnings of both runs (``MjData.warning`` counts, summed).
        invalid: the Hill muscles whose plugin status recorded an invalid state in either run.
    """

    names: tuple[str, ...]
    timestep: float
    fine_timestep: float
    variation: np.ndarray
    fine_variation: np.ndarray
    min_variation: float
    angle_difference: float
    angle_joint: str
    finite: bool
    warnings: int
    invalid: tuple[str, ...]

    @property
    def ratio(self) -> np.ndarray:
        """Per muscle, :attr:`variation` over :attr:`fine_variation`, the latter floored at
        :attr:`min_variation`: a muscle that hardly varies at the fine step (slack or silent all
        along) is rated against the floor, since a ratio of two near-zero variations says nothing
        about chatter [-]."""
        return self.variation / np.maximum(self.fine_variation, self.min_variation)

    @property
    def median_ratio(self) -> float:
        """The median of :attr:`ratio` over the muscles [-]."""
        return float(np.median(self.ratio))

    @property
    def worst_ratio(self) -> float:
        """The largest :attr:`ratio` [-]."""
        return float(np.max(self.ratio))

    @property
    def worst_muscle(self) -> str:
        """The muscle with the largest :attr:`ratio`."""
        return self.names[int(np.argmax(self.ratio))]


def _muscles(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray, HillMuscles | None]:
    """(actuator ids, F_max per muscle, the Hill muscles or None): the Hill muscles, or MuJoCo's."""
    slot = P.plugin_slot()
    if any(model.actuator_plugin[i] >= 0 and model.plugin[model.actuator_plugin[i]] == slot for i in range(model.nu)):
        muscles = HillMuscles(model)
        return muscles.actuator_ids, np.array([muscles.muscle(n).ce.f_max for n in muscles.names]), muscles
    native = [i for i in range(model.nu) if model.actuator_dyntype[i] == mujoco.mjtDyn.mjDYN_MUSCLE]
    if not native:
        raise ValueError("the model has no muscles to compare: expected hillmj.muscle actuators or MuJoCo muscles")
    # MuJoCo's peak active force: gainprm[2], or scale / acc0 where force is -1
    f_max = np.array(
        [g[2] if g[2] > 0 else g[3] / model.actuator_acc0[i] for i, g in zip(native, model.actuator_gainprm[native])]
    )
    return np.array(native), f_max, None


def _run(model, ids, f_max, factor, steps, per_hold, seed):
    """Forces / F_max and hinge angles at every factor-th step, finiteness, warnings, the data."""
    data = mujoco.MjData(model)
    rng = np.random.default_rng(seed)
    hinges = np.flatnonzero(model.jnt_type == mujoco.mjtJoint.mjJNT_HINGE)
    qadr = model.jnt_qposadr[hinges]
    ctrl = model.actuator_ctrladr[ids]
    forces, angles, finite = [], [], True
    for k in range(steps * factor):
        if k % (per_hold * factor) == 0:
            data.ctrl[ctrl] = rng.uniform(0.0, 1.0, len(ids))
        mujoco.mj_step(model, data)
        if (k + 1) % factor == 0:
            forces.append(-data.actuator_force[ids] / f_max)
            angles.append(data.qpos[qadr].copy())
            finite = finite and bool(np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()
                                     and np.isfinite(data.act).all() and np.isfinite(forces[-1]).all())  # fmt: skip
    warnings = int(sum(w.number for w in data.warning))
    return np.array(forces), np.array(angles), finite, warnings, data, hinges


def compare_timesteps(
    model: mujoco.MjModel,
    *,
    timestep: float | None = None,
    factor: int = 20,
    seconds: float = 1.0,
    hold: float = 0.2,
    seed: int = 0,
    min_variation: float = 0.01,
) -> TimestepComparison:
    """Run ``model`` at its own timestep and at 1/``factor`` of it under the same stimulation.

    Args:
        model: a compiled model with Hill muscles or MuJoCo muscles (not modified: each run steps
            a copy, from ``MjData``'s initial state).
        timestep: the step of the first run [s] (default: the model's own).
        factor: how much finer the second run steps (an integer, so that it samples at the same times).
        seconds: the length of each run [s].
        hold: how long each random stimulation level is held [s] (a multiple of the timestep).
        seed: the seed of the stimulation levels (the same levels at the same times in both runs).
        min_variation: the floor of the fine run's variation in :attr:`TimestepComparison.ratio`,
            in F_max over the run (default 1 %).

    Raises:
        ValueError: for a model without muscles, a timestep that is not positive, a ``factor`` below 1,
            or ``seconds`` or ``hold`` that are not positive multiples of the timestep.
    """
    h = float(model.opt.timestep if timestep is None else timestep)
    if not (math.isfinite(h) and h > 0.0):
        raise ValueError(f"timestep = {timestep!r} is invalid: expected a positive time in s")
    if not (isinstance(factor, int) and factor >= 1):
        raise ValueError(f"factor = {factor!r} is invalid: expected an integer >= 1")
    steps, per_hold = round(seconds / h), round(hold / h)
    for name, value, count in (("seconds", seconds, steps), ("hold", hold, per_hold)):
        if not (count >= 1 and abs(count * h - value) <= 1e-9 * max(value, h)):
            raise ValueError(f"{name} = {value!r} s is invalid: expected a positive multiple of the timestep {h:g} s")
    ids, f_max, muscles = _muscles(model)
    runs = []
    for k in (1, factor):
        m = copy.copy(model)
        m.opt.timestep = h / k
        runs.append(_run(m, ids, f_max, k, steps, per_hold, seed))
    (coarse, q_coarse, ok_coarse, w_coarse, d_coarse, hinges), (fine, q_fine, ok_fine, w_fine, d_fine, _) = runs
    names = tuple(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, int(i)) or f"actuator{i}" for i in ids)
    invalid: list[str] = []
    if muscles is not None:
        invalid = [n for n in muscles.names if not (muscles.status(d_coarse, n).ok and muscles.status(d_fine, n).ok)]
    difference = np.degrees(np.abs(q_coarse - q_fine)) if hinges.size else np.zeros((1, 1))
    worst = int(np.argmax(difference.max(axis=0)))
    return TimestepComparison(
        names=names,
        timestep=h,
        fine_timestep=h / factor,
        variation=np.abs(np.diff(coarse, axis=0)).sum(axis=0),
        fine_variation=np.abs(np.diff(fine, axis=0)).sum(axis=0),
        min_variation=float(min_variation),
        angle_difference=float(difference.max()),
        angle_joint=mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, int(hinges[worst])) if hinges.size else "",
        finite=ok_coarse and ok_fine,
        warnings=w_coarse + w_fine,
        invalid=tuple(invalid),
    )
