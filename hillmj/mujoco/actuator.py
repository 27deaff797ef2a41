"""The Hill muscle as a MuJoCo actuator: declaration in MJCF, validation, state and callbacks.

A Hill muscle is a ``general`` actuator on a tendon with user dynamics, gain and bias and two
activation states::

    <actuator>
      <general name="soleus" tendon="soleus" dyntype="user" gaintype="user" biastype="user"
               actdim="2" ctrllimited="true" ctrlrange="0 1"/>
    </actuator>

* ``ctrl`` is the neural stimulation σ ∈ [0, 1];
* ``act[0]`` is the integrated activation variable: q (Zajac), u = (q - q0)^(1/ν) (Hatze,
  compact form) or γ (Hatze, gamma form), see :mod:`hillmj.kernels`;
* ``act[1]`` is the contractile-element length l_CE [m];
* the tendon length is l_MTC [m] and its velocity v_MTC [m/s]; the actuator force along the
  tendon is -F_MTC [N] (the MTC pulls).

The model declares which actuators are Hill muscles with a custom text element named
``hillmj:<actuator name>`` whose data are ``key=value`` pairs separated by ``;``::

    <custom>
      <text name="hillmj:soleus" data="preset=piglet_soleus; activation=start; f_max=32"/>
    </custom>

Keys: ``preset`` (a muscle of :func:`hillmj.load_muscle`, default ``piglet_soleus``),
``activation`` (a variant name or ``hatze``/``zajac``), ``hatze_form`` (``compact`` or
``gamma``) and any flat parameter name of :class:`hillmj.Muscle` (``f_max``, ``l_see0``,
``tau``, ``l_mtc_ref``, ...). Python can replace a declared muscle or override parameters
per muscle (:class:`HillMuscles` arguments ``muscles`` and ``overrides``, or
:meth:`HillMuscles.set_muscle`).

MuJoCo's actuator callbacks are global to the process; :meth:`HillMuscles.activate` is a
context manager that registers the model's muscles and installs hillmj's compiled
dispatchers, and restores the previous callbacks on exit (also after an exception).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import warnings
from collections.abc import Iterator, Mapping
from dataclasses import dataclass

import mujoco
import numpy as np

from .. import kernels as K
from ..equilibrium import find_equilibrium
from ..forces import MTCForces, mtc_forces
from ..params import Muscle
from ..presets import load_muscle
from . import _callbacks as C

__all__ = [
    "DECLARATION_PREFIX",
    "HillDeclaration",
    "HillDeclarationError",
    "HillStateError",
    "HillMuscles",
    "MuscleState",
    "declarations",
    "callbacks_installed",
]

DECLARATION_PREFIX = "hillmj:"
_STRING_KEYS = ("preset", "activation", "hatze_form")


class HillDeclarationError(ValueError):
    """A Hill muscle declaration (MJCF or Python) is inconsistent with the model."""


class HillStateError(RuntimeError):
    """A Hill muscle met an invalid state, typically because the integration went unstable.

    Attributes:
        muscle: the actuator name.
        time: simulation time of the first invalid state [s].
        reason: what was invalid.
        state: the state at that moment (activation state, l_CE, l_MTC, v_MTC, σ).
    """

    def __init__(self, muscle: str, time: float, reason: str, state: Mapping[str, float], hint: str = ""):
        self.muscle = muscle
        self.time = time
        self.reason = reason
        self.state = dict(state)
        values = ", ".join(f"{k} = {v:.6g}" for k, v in self.state.items())
        super().__init__(f"Hill muscle {muscle!r} became invalid at t = {time:.6g} s: {reason} ({values}){hint}")


@dataclass(frozen=True)
class HillDeclaration:
    """What an MJCF ``hillmj:<actuator>`` text declares.

    Attributes:
        actuator: actuator name.
        preset: muscle preset name.
        activation: activation variant (None: the preset's default).
        hatze_form: ``compact``/``gamma`` or None.
        parameters: flat parameter overrides.
    """

    actuator: str
    preset: str = "piglet_soleus"
    activation: str | None = None
    hatze_form: str | None = None
    parameters: Mapping[str, float] = dataclasses.field(default_factory=dict)

    def muscle(self) -> Muscle:
        """The declared muscle (raises :class:`HillDeclarationError` naming the actuator)."""
        extra = dict(self.parameters)
        if self.hatze_form is not None:
            extra["hatze_form"] = self.hatze_form
        try:
            return load_muscle(self.preset, activation=self.activation, **extra)
        except (ValueError, KeyError) as exc:
            msg = exc.args[0] if exc.args else str(exc)
            raise HillDeclarationError(f"Hill muscle {self.actuator!r}: {msg}") from None


@dataclass(frozen=True)
class MuscleState:
    """The state of one Hill muscle in an ``MjData``.

    Attributes:
        activation_state: the integrated activation variable (act[0]) [-].
        q: activity [-].
        l_ce: CE length (act[1]) [m].
        l_mtc: MTC length = tendon length [m].
        v_mtc: MTC velocity [m/s].
        sigma: stimulation (ctrl, clamped to [0, 1]) [-].
    """

    activation_state: float
    q: float
    l_ce: float
    l_mtc: float
    v_mtc: float
    sigma: float


def _text_entries(model: mujoco.MjModel) -> dict[str, str]:
    out = {}
    for i in range(model.ntext):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_TEXT, i) or ""
        adr, size = int(model.text_adr[i]), int(model.text_size[i])
        raw = bytes(model.text_data[adr : adr + size]).split(b"\0", 1)[0].decode()
        out[name] = raw
    return out


def _parse(actuator: str, text: str) -> HillDeclaration:
    fields: dict[str, object] = {}
    params: dict[str, float] = {}
    for item in text.replace("\n", ";").split(";"):
        item = item.strip()
        if not item:
            continue
        if "=" not in item:
            raise HillDeclarationError(
                f"Hill muscle {actuator!r}: declaration item {item!r} is invalid: expected key=value "
                f"(e.g. 'preset=piglet_soleus; activation=start; f_max=30')"
            )
        key, value = (s.strip() for s in item.split("=", 1))
        if key in _STRING_KEYS:
            fields[key] = value
            continue
        try:
            params[key] = float(value)
        except ValueError:
            raise HillDeclarationError(
                f"Hill muscle {actuator!r}: parameter {key} = {value!r} is invalid: expected a number"
            ) from None
    return HillDeclaration(actuator=actuator, parameters=params, **fields)  # type: ignore[arg-type]


def declarations(model: mujoco.MjModel) -> dict[str, HillDeclaration]:
    """The Hill muscles a compiled model declares, by actuator name, in actuator order."""
    found = {}
    for name, text in _text_entries(model).items():
        if name.startswith(DECLARATION_PREFIX):
            act = name[len(DECLARATION_PREFIX) :]
            found[act] = _parse(act, text)
    order = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i): i for i in range(model.nu)}
    unknown = sorted(a for a in found if a not in order)
    if unknown:
        names = ", ".join(repr(n) for n in order if n) or "none"
        raise HillDeclarationError(
            f"custom text 'hillmj:{unknown[0]}' declares actuator {unknown[0]!r} a Hill muscle, but the model has "
            f"no actuator of that name (actuators: {names})"
        )
    return dict(sorted(found.items(), key=lambda kv: order[kv[0]]))


def _enum_name(enum, value: int, prefix: str) -> str:
    try:
        return enum(int(value)).name.removeprefix(prefix).lower()
    except ValueError:
        return str(int(value))


def _validate_actuator(model: mujoco.MjModel, name: str, i: int) -> None:
    def fail(what: str) -> None:
        raise HillDeclarationError(
            f"actuator {name!r} is declared a Hill muscle but {what}; a Hill muscle is "
            f'<general tendon="..." dyntype="user" gaintype="user" biastype="user" actdim="2" '
            f'ctrllimited="true" ctrlrange="0 1"/>'
        )

    dyn, gain, bias = model.actuator_dyntype[i], model.actuator_gaintype[i], model.actuator_biastype[i]
    if dyn != mujoco.mjtDyn.mjDYN_USER:
        fail(f'has dyntype="{_enum_name(mujoco.mjtDyn, dyn, "mjDYN_")}"')
    if gain != mujoco.mjtGain.mjGAIN_USER:
        fail(f'has gaintype="{_enum_name(mujoco.mjtGain, gain, "mjGAIN_")}"')
    if bias != mujoco.mjtBias.mjBIAS_USER:
        fail(f'has biastype="{_enum_name(mujoco.mjtBias, bias, "mjBIAS_")}"')
    if model.actuator_actnum[i] != 2:
        fail(f'has actdim="{int(model.actuator_actnum[i])}" (two states are needed: activation and l_CE)')
    if model.actuator_trntype[i] != mujoco.mjtTrn.mjTRN_TENDON or model.actuator_trnid[i, 0] < 0:
        what = _enum_name(mujoco.mjtTrn, model.actuator_trntype[i], "mjTRN_")
        fail(f"acts on a {what} instead of a tendon (the MTC is a tendon: l_MTC is its length)")
    gear = np.asarray(model.actuator_gear[i], dtype=float)
    if gear[0] != 1.0 or np.any(gear[1:] != 0.0):
        fail(f"has gear {gear.tolist()} (expected the default gear 1: the actuator force is -F_MTC on the tendon)")
    if not model.actuator_ctrllimited[i] or not np.array_equal(model.actuator_ctrlrange[i], [0.0, 1.0]):
        fail(
            f"has ctrllimited={bool(model.actuator_ctrllimited[i])} ctrlrange={model.actuator_ctrlrange[i].tolist()} "
            f"(ctrl is the stimulation sigma in [0, 1])"
        )
    if model.actuator_actlimited[i]:
        fail("has actlimited=true (MuJoCo would clamp both states, including l_CE, to actrange)")
    if hasattr(model, "actuator_ctrlnum") and model.actuator_ctrlnum[i] != 1:
        fail(f"has {int(model.actuator_ctrlnum[i])} controls (expected one: sigma)")
    if hasattr(model, "actuator_delay") and model.actuator_delay[i] != 0:
        fail(f"has delay={model.actuator_delay[i]} (the callbacks read the current ctrl)")


class HillMuscles:
    """The Hill muscles of one compiled MuJoCo model.

    Args:
        model: the compiled model; its ``hillmj:<actuator>`` custom texts declare the muscles.
        muscles: replace declared muscles, by actuator name (e.g. ``{"soleus":
            hillmj.load_muscle("piglet_soleus", activation="ch7_zajac")}``).
        overrides: flat parameter overrides per actuator name, applied after ``muscles``
            (e.g. ``{"soleus": {"f_max": 35.0}}``).

    Raises:
        HillDeclarationError: naming the actuator, for a declaration that does not fit the
            model (wrong actuator type or dimension, no tendon, unknown preset or parameter).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        *,
        muscles: Mapping[str, Muscle] | None = None,
        overrides: Mapping[str, Mapping[str, float]] | None = None,
    ):
        decl = declarations(model)
        if not decl:
            raise HillDeclarationError(
                'the model declares no Hill muscles: add <custom><text name="hillmj:<actuator>" '
                'data="preset=piglet_soleus"/></custom> for each Hill actuator'
            )
        for label, given in (("muscles", muscles), ("overrides", overrides)):
            extra = sorted(set(given or {}) - set(decl))
            if extra:
                raise HillDeclarationError(
                    f"{label} names {extra[0]!r}, which is not a declared Hill muscle of this model "
                    f"(declared: {', '.join(decl)})"
                )
        self.model = model
        self.names: tuple[str, ...] = tuple(decl)
        self.declarations = decl
        ids = []
        for name in self.names:
            i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
            _validate_actuator(model, name, i)
            ids.append(i)
        self.actuator_ids = np.array(ids, dtype=np.int64)
        self.tendon_ids = np.array([model.actuator_trnid[i, 0] for i in ids], dtype=np.int64)
        self.act_adr = np.array([model.actuator_actadr[i] for i in ids], dtype=np.int64)
        self.ctrl_adr = np.array([model.actuator_ctrladr[i] if hasattr(model, "actuator_ctrladr") else i for i in ids])
        self.out_adr = np.array([model.actuator_outadr[i] if hasattr(model, "actuator_outadr") else i for i in ids])
        self._slot_map = np.full(model.nu, -1, dtype=np.int64)
        self._slot_map[self.actuator_ids] = np.arange(len(ids))
        self._params = np.zeros((len(ids), C.N_PARAM))
        self._status = np.zeros((len(ids), C.N_STATUS))
        self._muscles: dict[str, Muscle] = {}
        self._packed: dict[str, tuple] = {}
        self._row: int | None = None
        for name in self.names:
            m = (muscles or {}).get(name) or decl[name].muscle()
            if not isinstance(m, Muscle):
                raise HillDeclarationError(f"muscles[{name!r}] = {m!r} is invalid: expected a hillmj.Muscle")
            if overrides and name in overrides:
                try:
                    m = m.with_parameters(**dict(overrides[name]))
                except (ValueError, KeyError) as exc:
                    msg = exc.args[0] if exc.args else str(exc)
                    raise HillDeclarationError(f"Hill muscle {name!r}: {msg}") from None
            self.set_muscle(name, m)

    # -- parameters --------------------------------------------------------------------------

    def index(self, name: str | None = None) -> int:
        """Slot index of muscle ``name`` (default: the first declared muscle)."""
        if name is None:
            return 0
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"no Hill muscle {name!r} in this model (muscles: {', '.join(self.names)})") from None

    def muscle(self, name: str | None = None) -> Muscle:
        """The parameters of muscle ``name`` (default: the first)."""
        return self._muscles[self.names[self.index(name)]]

    def set_muscle(self, name: str, muscle: Muscle) -> None:
        """Replace the parameters of muscle ``name``; takes effect at the next evaluation."""
        s = self.index(name)
        p, kind, a = K.pack(muscle)
        row = self._params[s]
        row[C.C_P : C.C_P + p.shape[0]] = p
        row[C.C_KIND] = kind
        row[C.C_A : C.C_A + a.shape[0]] = a
        row[C.C_ACTADR] = self.act_adr[s]
        row[C.C_CTRLADR] = self.ctrl_adr[s]
        row[C.C_OUTADR] = self.out_adr[s]
        self._muscles[name] = muscle
        self._packed[name] = (p, kind, a)

    # -- callbacks ---------------------------------------------------------------------------

    @property
    def active(self) -> bool:
        """Whether the muscles are registered and hillmj's callbacks are installed."""
        return self._row is not None and C.installed_depth() > 0

    @contextlib.contextmanager
    def activate(self) -> Iterator[HillMuscles]:
        """Register this model's muscles and install the compiled callbacks for the block.

        On exit (also after an exception) the model is unregistered and, when this was the
        outermost activation, the callbacks that were installed before are restored.
        """
        if self._row is not None:
            raise RuntimeError("these Hill muscles are already active (activate() does not nest for one model)")
        unknown_before = C.unknown_model_calls()
        self._row = C.register_model(self.model._address, self._slot_map, self._params, self._status)
        try:
            C.install()
        except BaseException:
            C.unregister_model(self._row)
            self._row = None
            raise
        try:
            yield self
        finally:
            C.uninstall()
            C.unregister_model(self._row)
            self._row = None
            unknown = C.unknown_model_calls() - unknown_before
            if unknown:
                warnings.warn(
                    f"hillmj's actuator callbacks were called {unknown} times for a model without registered Hill "
                    "muscles and gave MuJoCo's defaults there; a copy of a model (copy.deepcopy, pickling) is a new "
                    "model: give it its own HillMuscles",
                    RuntimeWarning,
                    stacklevel=3,
                )

    # -- state -------------------------------------------------------------------------------

    def update_lengths(self, data: mujoco.MjData) -> None:
        """Compute tendon lengths and velocities at the current qpos/qvel.

        Uses MuJoCo's position and velocity stages, which do not call actuator callbacks.
        """
        mujoco.mj_fwdPosition(self.model, data)
        mujoco.mj_fwdVelocity(self.model, data)

    def state(self, data: mujoco.MjData, name: str | None = None) -> MuscleState:
        """State of muscle ``name`` as stored in ``data`` (lengths as of the last forward pass)."""
        s = self.index(name)
        m = self._muscles[self.names[s]]
        p, kind, a = self._packed[self.names[s]]
        adr = int(self.act_adr[s])
        state, l_ce = float(data.act[adr]), float(data.act[adr + 1])
        q = float(K.activity(state, l_ce, m.ce.l_ce_opt, kind, a))
        sigma = float(data.ctrl[self.ctrl_adr[s]])
        sigma = min(max(sigma, 0.0), 1.0) if math.isfinite(sigma) else 0.0
        o = int(self.out_adr[s])
        return MuscleState(
            activation_state=state,
            q=q,
            l_ce=l_ce,
            l_mtc=float(data.actuator_length[o]),
            v_mtc=float(data.actuator_velocity[o]),
            sigma=sigma,
        )

    def forces(self, data: mujoco.MjData, name: str | None = None) -> MTCForces:
        """Element forces of muscle ``name`` at its state in ``data`` (the core force law)."""
        st = self.state(data, name)
        return mtc_forces(self.muscle(name), st.l_ce, st.l_mtc, st.v_mtc, st.q)

    def set_state(self, data: mujoco.MjData, name: str | None, q: float, l_ce: float) -> None:
        """Set muscle ``name`` to activity ``q`` and CE length ``l_ce`` [m]."""
        s = self.index(name)
        m = self._muscles[self.names[s]]
        p, kind, a = self._packed[self.names[s]]
        q0 = m.activation.q0
        if not (q0 <= q <= 1.0):
            raise ValueError(f"q = {q!r} is invalid for muscle {self.names[s]!r}: expected an activity in [{q0:g}, 1]")
        if not (math.isfinite(l_ce) and l_ce > 0.0):
            raise ValueError(
                f"l_ce = {l_ce!r} is invalid for muscle {self.names[s]!r}: expected a positive length in m"
            )
        adr = int(self.act_adr[s])
        data.act[adr] = K.state_from_activity(q, l_ce, m.ce.l_ce_opt, kind, a)
        data.act[adr + 1] = l_ce

    def set_equilibrium(self, data: mujoco.MjData, sigma: float | Mapping[str, float] | None = None) -> None:
        """Put every muscle at its isometric equilibrium at the current MTC length.

        Args:
            data: the data; its qpos defines the tendon lengths.
            sigma: stimulation per muscle (a number for all, a mapping by name, or None for
                the current ctrl).

        The electro-mechanical equilibrium (:func:`hillmj.find_equilibrium`) holds the CE at
        rest at constant l_MTC: a muscle's internal start state in a rig held still.
        """
        self.update_lengths(data)
        for s, name in enumerate(self.names):
            if sigma is None:
                sg = self.state(data, name).sigma
            elif isinstance(sigma, Mapping):
                sg = float(sigma.get(name, self.state(data, name).sigma))
            else:
                sg = float(sigma)
            l_mtc = float(data.actuator_length[self.out_adr[s]])
            m = self._muscles[name]
            try:
                eq = find_equilibrium(m, l_mtc, sg)
            except ValueError as exc:
                raise ValueError(f"Hill muscle {name!r} at l_MTC = {l_mtc:.6g} m, sigma = {sg:g}: {exc}") from exc
            adr = int(self.act_adr[s])
            data.act[adr] = eq.activation_state
            data.act[adr + 1] = eq.l_ce

    # -- status ------------------------------------------------------------------------------

    def check(self, hint: str = "") -> None:
        """Raise :class:`HillStateError` for the earliest invalid state any muscle met.

        Call it after stepping (e.g. after each step or each sample); the callbacks freeze a
        muscle at its first invalid state, so nothing non-finite reaches MuJoCo meanwhile.
        """
        codes = self._status[:, C.S_CODE]
        bad = np.flatnonzero(codes != C.ST_OK)
        if bad.size == 0:
            return
        s = int(bad[np.argmin(self._status[bad, C.S_TIME])])
        row = self._status[s]
        raise HillStateError(
            self.names[s],
            float(row[C.S_TIME]),
            C.STATUS_TEXT.get(int(row[C.S_CODE]), f"status code {int(row[C.S_CODE])}"),
            {
                "activation state": row[C.S_ACT],
                "l_CE [m]": row[C.S_L_CE],
                "l_MTC [m]": row[C.S_L_MTC],
                "v_MTC [m/s]": row[C.S_V_MTC],
                "sigma": row[C.S_SIGMA],
            },
            hint,
        )

    def reset_status(self) -> None:
        """Clear recorded invalid states and the evaluation counters."""
        self._status[:] = 0.0

    def counters(self, name: str | None = None) -> dict[str, int]:
        """Evaluations of the muscle's dynamics so far: total, eccentric branch, negative discriminant."""
        row = self._status[self.index(name)]
        return {
            "evaluations": int(row[C.S_EVALS]),
            "eccentric": int(row[C.S_ECCENTRIC]),
            "no_real_root": int(row[C.S_NO_REAL_ROOT]),
        }


def callbacks_installed() -> bool:
    """Whether hillmj's dispatchers are MuJoCo's current actuator callbacks."""
    return C.installed_depth() > 0 and C.callbacks_are_ours()
