"""MyoSuite's own environments with Hill muscles: ``hillmj.myosuite.make(env_id)``.

``make(env_id)`` builds MyoSuite's environment class for a registered id, converts the model
that environment built (:func:`hillmj.mujoco.conversion`: every MuJoCo muscle becomes a
``hillmj.muscle`` actuator in place, same name, ``ctrl`` index and ``ctrlrange``) and puts the
converted model under the environment. Everything else is MyoSuite's: its action map, its
observations, rewards, resets, wrappers and registration (``max_episode_steps``, the
instability wrapper). Three places of MyoSuite assume MuJoCo muscles and are adapted here:

* the muscle index ``_muscle_act_ind`` (MyoSuite finds muscles by ``mjDYN_MUSCLE``, which a
  plugin actuator is not) is the one computed on the native model, so MyoSuite's sigmoid maps
  normalised actions to the same ``ctrl`` as natively;
* where MyoSuite reads activation (``accessor.muscle_act()`` and ``data.act`` in observations,
  ``norm(act) / model.na`` and ``mean(act**2)`` in rewards), it reads the Hill muscles' activity
  q in [0, 1] in the native layout of ``data.act`` (one value per muscle), not the plugin's two
  states (Hatze's u or Zajac's q, and l_CE);
* the muscle conditions: sarcopenia (``myoSarc*``) scales the native peak forces as MyoSuite
  does and converts the scaled model (so F_max and what the mapping scales with it, the
  tendon's and the PEE's forces, follow); reafferentation (``myoReaf*``) re-routes ``ctrl`` as
  natively; fatigue (``myoFati*``) is refused (:data:`_REFUSED_WRAPPERS` says why).

Importing this module registers every MyoSuite id once more as ``HillMyo/<id>``, so
``gym.make("HillMyo/myoElbowPose1D6MRandom-v0")`` is ``make("myoElbowPose1D6MRandom-v0")``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import inspect
import warnings
from collections.abc import Iterator, Mapping
from typing import Any

import gymnasium as gym
import mujoco
import myosuite  # noqa: F401  (registers MyoSuite's ids with Gymnasium)
import numpy as np
from gymnasium.envs.registration import EnvSpec, load_env_creator
from myosuite.core.muscle_conditions import apply_sarcopenia_to_model, apply_sarcopenia_to_spec
from myosuite.envs.gymnasium_env import CpuEnvAccessor
from myosuite.envs.wrappers import SarcopeniaWrapper as _NativeSarcopeniaWrapper

from .mujoco import HillMuscles
from .mujoco.converter import ACTIVATIONS, Conversion, ConversionError, conversion

__all__ = ["NAMESPACE", "HillSarcopeniaWrapper", "hill_env", "make", "refused", "myosuite_ids"]

NAMESPACE = "HillMyo"

# MyoSuite's condition wrappers that read the MuJoCo muscles of the model, and the ones that
# act on the Hill muscles instead (the others, reafferentation and motor noise, edit ctrl only)
_HILL_WRAPPERS = {"myosuite.envs.wrappers:SarcopeniaWrapper": f"{__name__}:HillSarcopeniaWrapper"}
# refused: MyoSuite's fatigue lowers ctrl, and a Hill muscle's saturating activation turns that
# into far less force loss than MuJoCo's linear one (measured on the elbow, docs/environments.md)
_REFUSED_WRAPPERS = {
    "myosuite.envs.wrappers:FatigueWrapper": (
        "MyoSuite's fatigue (myoFati*) lowers the stimulation, which a Hill muscle's saturating activation "
        "turns into far less force loss than MuJoCo's (elbow, 60 % fatigued: 0.94x against MuJoCo's 0.49x)"
    ),
}


# MyoSuite's environment classes that take MuJoCo's activation states for their muscles in a way
# no view of the activity can answer
_REFUSED_CLASSES = {
    "myosuite.envs.myo.tasks.challenge.run_track:RunTrackEnv": (
        "the OSL running task takes model.na, the number of activation states, as its number of "
        "muscles, and a Hill muscle has two"
    ),
    "myosuite.envs.myo.tasks.mimic.cpu:MuscleMimicFullbodyDirectionalEnv": (
        "the directional mimic task writes data.act = 0.05 at every reset, MuJoCo's activation, "
        "which would set each Hill muscle's CE length to 5 cm"
    ),
}


def myosuite_ids() -> tuple[str, ...]:
    """Every environment id MyoSuite registers (its suite, without ids another package registered
    while MyoSuite was being imported)."""
    ids = myosuite.register_all_envs()["all"]
    return tuple(i for i in ids if str(gym.spec(i).entry_point).startswith("myosuite."))


# -- the converted model ----------------------------------------------------------------------


_CONVERSIONS: dict[tuple[str, str, float], Conversion] = {}


def _converted(spec: mujoco.MjSpec, activation: str, force_scale: float) -> Conversion:
    """The conversion of a native spec, cached by the spec's text: a hand or leg model takes
    seconds to convert, and every environment, copy and unpickle of an id converts the same."""
    key = (spec.modelfiledir + "\n" + spec.to_xml(), activation, force_scale)
    if key not in _CONVERSIONS:
        source = spec.copy()
        if force_scale != 1.0:
            apply_sarcopenia_to_spec(source, force_scale=force_scale)
        _CONVERSIONS[key] = conversion(source, activation=activation)
    return _CONVERSIONS[key]


def _native_spec(env: Any) -> mujoco.MjSpec:
    """The spec the environment compiled its model from."""
    spec = getattr(env, "_mj_spec", None)
    if isinstance(spec, mujoco.MjSpec):
        return spec
    task = getattr(env, "_task_config", None)
    if task is not None:
        # MyoSuite's TaskConfig envs (ModularTaskEnv) drop the spec after compiling; building
        # it again from the task's model (and scene edit) is deterministic
        from myosuite.envs.modular_env import _build_model_from_task_model

        _, spec = _build_model_from_task_model(task.model)
        return task.scene(spec) if callable(task.scene) else spec
    raise TypeError(
        f"{type(env).__name__} keeps no MjSpec of its model (env._mj_spec is {type(spec).__name__}): "
        "hillmj.myosuite converts the spec an environment builds its model from"
    )


def _copy_edits(native: mujoco.MjModel, hill: mujoco.MjModel, spec: mujoco.MjSpec) -> None:
    """Carry what the environment changed on its compiled model (timestep, target sites, masses)
    over to the converted one: MyoSuite edits ``model`` after compiling it, the spec never sees it.
    Only real-valued fields outside the actuators are copied; the conversion changes nothing else
    but the integrator where rigid tendons need an implicit one, which is kept unless the
    environment chose its own (``spec``: the native spec, what the environment compiled)."""
    for name in ("timestep", "gravity", "iterations", "tolerance"):
        setattr(hill.opt, name, getattr(native.opt, name))
    if native.opt.integrator != spec.option.integrator:
        hill.opt.integrator = native.opt.integrator
    for name in dir(native):
        if not name.startswith(("body_", "jnt_", "dof_", "geom_", "site_", "cam_", "light_", "mat_", "eq_", "hfield_")):
            continue
        a = getattr(native, name)
        if isinstance(a, np.ndarray) and np.issubdtype(a.dtype, np.floating):
            b = getattr(hill, name)
            if b.shape == a.shape:
                b[...] = a


class _ActivityView:
    """``data.act`` in the native model's layout, with each Hill muscle's activity q for its
    activation state (where MyoSuite reads activation, it reads this)."""

    def __init__(self, native: mujoco.MjModel, hill: mujoco.MjModel):
        self.muscles = HillMuscles(hill)
        by_actuator = {int(a): s for s, a in enumerate(self.muscles.actuator_ids)}
        self.na = int(native.na)
        self._hill = []  # (native act index, Hill muscle name)
        self._other = []  # (native act index, hill act index): actuators that were not converted
        for i in range(native.nu):
            adr, n = int(native.actuator_actadr[i]), int(native.actuator_actnum[i])
            if n == 0:
                continue
            if i in by_actuator:
                self._hill.append((adr, self.muscles.names[by_actuator[i]]))
            else:
                h = int(hill.actuator_actadr[i])
                self._other.extend((adr + k, h + k) for k in range(n))

    def __call__(self, data: mujoco.MjData) -> np.ndarray:
        out = np.zeros(self.na)
        for adr, name in self._hill:
            out[adr] = self.muscles.state(data, name).q
        for adr, h in self._other:
            out[adr] = data.act[h]
        return out


class _HillAccessor(CpuEnvAccessor):
    """MyoSuite's accessor whose ``muscle_act`` is the activity view (act_reg, muscle_act obs)."""

    def __init__(self, accessor: CpuEnvAccessor, view: _ActivityView):
        super().__init__(accessor.model, accessor.data, accessor.dt())
        self._view = view

    def muscle_act(self) -> np.ndarray:
        return self._view(self._data)


class _HillEnv:
    """Mixed in before MyoSuite's env class by :func:`_hill_class` (see the module docstring)."""

    _hill_view: _ActivityView
    _hill_norm_by_na = False  # set per class by _hill_class

    def _hill_setup(self, activation: str, force_scale: float = 1.0) -> None:
        if activation not in ACTIVATIONS:
            raise ValueError(f"activation = {activation!r} is invalid: expected one of {', '.join(ACTIVATIONS)}")
        if getattr(self, "_scene_models", None):
            raise TypeError(
                f"{type(self).__name__} switches between several models per episode (scene list): "
                "hillmj.myosuite converts one model per environment"
            )
        current_model, current_data = self.model, self.data
        if not hasattr(self, "_hill_native"):
            self._hill_native = current_model  # the MuJoCo-muscle model, for what reads its muscles
            self._hill_native_spec = _native_spec(self)
        spec = self._hill_native_spec
        conv = _converted(spec, activation, float(force_scale))
        model = conv.spec.compile()
        _copy_edits(current_model, model, spec)
        data = mujoco.MjData(model)
        data.qpos[:], data.qvel[:], data.time = current_data.qpos, current_data.qvel, current_data.time
        mujoco.mj_forward(model, data)
        # every reference the env holds to its model and data (renderers, cached pairs)
        for key, value in list(vars(self).items()):
            if key.startswith("_hill_"):
                continue
            if value is current_model:
                setattr(self, key, model)
            elif value is current_data:
                setattr(self, key, data)
        self.hill_activation = activation
        self.hill_conversion = conv
        # the model's own timestep is kept: where it is too large for a muscle, and where the
        # native data did not determine a parameter, the conversion says so
        too_long = [w for w in conv.warnings if "the model's timestep" in w]
        other = len(conv.warnings) - len(too_long)
        n = len(conv.muscles)
        if too_long:
            warnings.warn(
                f"{type(self).__name__}: the model's timestep is too large for {len(too_long)} of its {n} Hill "
                f"muscles (env.unwrapped.hill_conversion.warnings), e.g. {too_long[0]}",
                UserWarning,
                stacklevel=2,
            )
        if other:
            warnings.warn(
                f"{type(self).__name__}: converting its {n} muscles took {other} fallback(s) where the native data "
                "did not determine a parameter (env.unwrapped.hill_conversion.warnings)",
                UserWarning,
                stacklevel=2,
            )
        self._hill_view = _ActivityView(self._hill_native, model)
        self._accessor = CpuEnvAccessor(model, data, self._ctrl_dt)

    @property
    def hill_muscles(self) -> HillMuscles:
        """The Hill muscles of the environment's model."""
        return self._hill_view.muscles

    def hill_activity(self) -> np.ndarray:
        """``data.act`` as MyoSuite reads it: each muscle's activity q, in the native layout."""
        return self._hill_view(self.data)

    # MyoSuite assigns a fresh CpuEnvAccessor after every step and reset; a data descriptor on
    # the class sees each assignment, so every observation and reward term reads the view
    @property
    def _accessor(self) -> CpuEnvAccessor | None:
        return self.__dict__.get("_hill_accessor")

    @_accessor.setter
    def _accessor(self, accessor: CpuEnvAccessor | None) -> None:
        view = self.__dict__.get("_hill_view")
        if accessor is not None and view is not None and not isinstance(accessor, _HillAccessor):
            accessor = _HillAccessor(accessor, view)
        self.__dict__["_hill_accessor"] = accessor

    def _get_obs_dict(self, accessor: CpuEnvAccessor) -> dict[str, np.ndarray]:
        view = self.__dict__.get("_hill_view")
        if view is None:  # during MyoSuite's own __init__, on the native model
            return super()._get_obs_dict(accessor)  # type: ignore[misc]
        if not isinstance(accessor, _HillAccessor):
            accessor = _HillAccessor(accessor, view)
        obs = super()._get_obs_dict(accessor)  # type: ignore[misc]
        # environments that read data.act directly (not through the accessor)
        act = obs.get("act")
        if act is not None and np.shape(act) == (self.model.na,) and self.model.na != view.na:
            obs["act"] = view(self.data)
        return obs

    def get_reward_dict(self, obs_dict: dict[str, np.ndarray]) -> dict[str, Any]:
        view = self.__dict__.get("_hill_view")
        act = obs_dict.get("act")
        if (
            not self._hill_norm_by_na
            or view is None
            or act is None
            or np.shape(act) != (view.na,)
            or self.model.na == view.na
        ):
            return super().get_reward_dict(obs_dict)  # type: ignore[misc]
        # most of MyoSuite's rewards take |act| / model.na, the number of activation states: a Hill
        # muscle has two, so the activity is scaled by their ratio to give |q| / (native na)
        scaled = dict(obs_dict, act=np.asarray(act) * (self.model.na / view.na))
        return super().get_reward_dict(scaled)  # type: ignore[misc]

    def __reduce__(self):
        # as MyoSuite's EzPickle: rebuilt from the constructor arguments (state is not kept)
        return (_rebuild, (self._hill_entry_point, self.hill_activation, self._ezpickle_args, self._ezpickle_kwargs))

    def __deepcopy__(self, memo):
        fn, args = self.__reduce__()
        return fn(*args)


def _rebuild(entry_point: str, activation: str, args: tuple, kwargs: Mapping[str, Any]) -> Any:
    return _hill_class(entry_point)(*args, hill_activation=activation, **kwargs)


@functools.cache
def _hill_class(entry_point: str) -> type:
    """MyoSuite's env class of ``entry_point`` with :class:`_HillEnv` mixed in."""
    native = load_env_creator(entry_point)
    if not isinstance(native, type):
        raise TypeError(f"entry point {entry_point!r} is {type(native).__name__}: expected an environment class")

    def init(self, *args, hill_activation: str = "hatze", **kwargs):
        native.__init__(self, *args, **kwargs)
        self._hill_entry_point = entry_point
        self._hill_setup(hill_activation)

    # whether the class's reward divides |act| by model.na (most do; the soccer task and the
    # TaskConfig terms take mean(act**2), which the view answers as it is)
    reward = getattr(native, "get_reward_dict", None)
    norm_by_na = reward is not None and "/ self.model.na" in inspect.getsource(reward)
    return type(
        f"Hill{native.__name__}",
        (_HillEnv, native),
        {"__init__": init, "__module__": __name__, "_hill_norm_by_na": norm_by_na},
    )


def hill_env(*, native_entry_point: str, activation: str = "hatze", **kwargs: Any) -> Any:
    """Gymnasium entry point of the ``HillMyo/`` ids: MyoSuite's env class with Hill muscles."""
    return _hill_class(native_entry_point)(hill_activation=activation, **kwargs)


# -- muscle conditions --------------------------------------------------------------------------


class HillSarcopeniaWrapper(_NativeSarcopeniaWrapper):
    """MyoSuite's sarcopenia on Hill muscles: the native peak forces scaled by ``force_scale``
    (as MyoSuite scales MuJoCo's), then converted, so F_max and the forces mapped from it scale."""

    def __init__(self, env: gym.Env, force_scale: float = 0.5) -> None:
        host = env.unwrapped
        if not isinstance(host, _HillEnv):
            raise TypeError(f"HillSarcopeniaWrapper wraps a hillmj.myosuite env, got {type(host).__name__}")
        with _native_model(host):
            # MyoSuite's own wrapper on the native model: its checks and flag (forces of the
            # actuators that are not muscles scale as natively, on the model rebuilt below)
            super().__init__(env, force_scale=force_scale)
        host._hill_setup(host.hill_activation, force_scale=force_scale)
        # MyoSuite scales gainprm[2] of every actuator; a Hill muscle's F_max is scaled above, and
        # its gainprm is the plugin's (a rigid tendon's damping gain "0 0 -1", which the plugin
        # checks at every new MjData), so only the other actuators are scaled here
        hill = host.hill_muscles.actuator_ids
        kept = host.model.actuator_gainprm[hill].copy()
        apply_sarcopenia_to_model(host.model, force_scale=force_scale)
        host.model.actuator_gainprm[hill] = kept


@contextlib.contextmanager
def _native_model(host: _HillEnv) -> Iterator[None]:
    """Show MyoSuite's condition wrapper the native model while it reads its muscles."""
    hill = host.model
    host.model = host._hill_native
    try:
        yield
    finally:
        native, host.model = host.model, hill
        if native is not host._hill_native:  # pragma: no cover - the wrapper replaced the model
            raise RuntimeError("a MyoSuite condition wrapper replaced the model")


# -- making and registering ---------------------------------------------------------------------


def _refuse(env_id: str) -> str | None:
    """Why ``env_id`` is not made with Hill muscles, or None."""
    native = gym.spec(env_id)
    if native.entry_point in _REFUSED_CLASSES:
        return f"{env_id}: not made with Hill muscles: {_REFUSED_CLASSES[native.entry_point]}"
    for w in native.additional_wrappers:
        if w.entry_point in _REFUSED_WRAPPERS:
            return f"{env_id}: not made with Hill muscles: {_REFUSED_WRAPPERS[w.entry_point]}"
    return None


def refused(*, reason: str, **kwargs: Any) -> gym.Env:
    """Entry point of the ``HillMyo/`` ids that are refused: raises ``ValueError(reason)``."""
    raise ValueError(reason)


def _hill_spec(env_id: str) -> EnvSpec:
    try:
        native = gym.spec(env_id)
    except gym.error.Error as exc:
        raise gym.error.Error(f"env_id = {env_id!r} is not a registered MyoSuite environment: {exc}") from None
    if not isinstance(native.entry_point, str):
        raise TypeError(f"{env_id}: entry point {native.entry_point!r} is not a class path")
    reason = _refuse(native.id)
    if reason is not None:
        return dataclasses.replace(
            native, id=f"{NAMESPACE}/{native.id}", entry_point=f"{__name__}:refused", kwargs={"reason": reason},
            additional_wrappers=(),
        )  # fmt: skip
    wrappers = tuple(
        dataclasses.replace(w, entry_point=_HILL_WRAPPERS.get(w.entry_point, w.entry_point))
        for w in native.additional_wrappers
    )
    return dataclasses.replace(
        native,
        id=f"{NAMESPACE}/{native.id}",
        entry_point=f"{__name__}:hill_env",
        kwargs={**native.kwargs, "native_entry_point": native.entry_point},
        additional_wrappers=wrappers,
    )


def make(env_id: str, activation: str = "hatze", **kwargs: Any) -> gym.Env:
    """MyoSuite's environment ``env_id`` with every MuJoCo muscle replaced by a Hill muscle.

    Raises:
        gymnasium.error.Error: ``env_id`` is not registered.
        ValueError: a condition that would not act on Hill muscles as on MuJoCo's (``myoFati*``).
        hillmj.mujoco.ConversionError: the model has no MuJoCo muscles (the ``motor*`` ids).

    Args:
        env_id: a registered MyoSuite id (``"myoElbowPose1D6MRandom-v0"``, ``"myoSarcHandPoseRandom-v0"``).
        activation: ``"hatze"`` (default) or ``"zajac"``, for every converted muscle.
        **kwargs: MyoSuite's constructor arguments and ``gym.make``'s (``max_episode_steps``, ...).

    Returns:
        The environment as ``gym.make(env_id)`` wraps it; ``env.unwrapped.hill_conversion`` is the
        conversion, ``env.unwrapped.hill_muscles`` its :class:`~hillmj.mujoco.HillMuscles`.
    """
    spec = _hill_spec(env_id)
    if spec.entry_point == f"{__name__}:refused":
        raise ValueError(spec.kwargs["reason"])
    try:
        return gym.make(spec, activation=activation, **kwargs)
    except ConversionError as exc:
        raise ConversionError(f"{env_id}: {exc}") from None


def _register() -> None:
    for env_id in myosuite_ids():
        spec = _hill_spec(env_id)
        if spec.id not in gym.registry:
            gym.registry[spec.id] = spec


_register()
