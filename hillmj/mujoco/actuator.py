"""The Hill muscle in a MuJoCo model: the ``hillmj.muscle`` plugin's actuators, read and written.

A Hill muscle is an actuator of the engine plugin ``hillmj.muscle`` on a tendon (see
:mod:`hillmj.mujoco.plugin` and ``docs/mujoco.md``)::

    <extension><plugin plugin="hillmj.muscle"/></extension>
    <actuator>
      <plugin name="soleus" plugin="hillmj.muscle" tendon="soleus" actdim="2" dyntype="user"
              ctrllimited="true" ctrlrange="0 1">
        <config key="activation" value="hatze"/>
        <config key="f_max" value="30"/>
      </plugin>
    </actuator>

====================  ===========================================================================
``ctrl``              the stimulation σ, clipped to ``ctrlrange`` (if limited) and to [0, 1]
``act[0]``            the activation variable: q (Zajac), u = (q - q0)^(1/ν) (Hatze compact form)
                      or γ (Hatze gamma form), see :mod:`hillmj.kernels`
``act[1]``            the contractile-element length l_CE [m] (a rigid tendon's: l_MTC - l_SEE(F_max))
``act[2]``            a rigid tendon's damping dF_MTC/dv_MTC [N s/m] for MuJoCo's implicit
                      integrators (``actdim="3"`` with an affine gain ``0 0 -1``; docs/mujoco.md)
``actuator_force``    -F_MTC [N] along the tendon (the MTC pulls)
tendon length, vel.   l_MTC [m], v_MTC [m/s]
====================  ===========================================================================

The plugin evaluates the muscles; this module is the Python side of them: the config a
:class:`hillmj.Muscle` is written as (:func:`plugin_config`, :func:`configure`, for a model
about to be compiled) and :class:`HillMuscles`, a reader and writer of the compiled model's
muscles (parameters as the plugin reads them, state, forces, equilibrium, the plugin's
per-``MjData`` status), and the largest timestep each muscle's fast modes allow
(:func:`safe_timesteps`, :meth:`HillMuscles.safe_timesteps`).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from .. import kernels as K
from ..dynamics import INERTIAL
from ..dynamics import Model as _KernelModel
from ..equilibrium import NoEquilibriumError, find_equilibrium, steady_activation
from ..forces import MTCForces, mtc_forces, rigid_tendon_forces
from ..params import (
    ContractileElement,
    HatzeActivation,
    Muscle,
    ParallelElastic,
    SerialDamping,
    SerialElastic,
    ZajacActivation,
)
from . import plugin as P

__all__ = [
    "HillDeclarationError",
    "HillStateError",
    "HillMuscles",
    "MuscleState",
    "MuscleStatus",
    "SafeTimestep",
    "safe_timesteps",
    "plugin_config",
    "configure",
    "hill_actuators",
]

_S = {name: i for i, name in enumerate(P.STATUS_FIELDS)}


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
        values = f" ({values})" if values else ""
        super().__init__(f"Hill muscle {muscle!r} became invalid at t = {time:.6g} s: {reason}{values}{hint}")


@dataclass(frozen=True)
class MuscleState:
    """The state of one Hill muscle in an ``MjData``.

    Attributes:
        activation_state: the integrated activation variable (act[0]) [-].
        q: activity [-].
        l_ce: CE length (act[1]) [m].
        l_mtc: MTC length = tendon length [m].
        v_mtc: MTC velocity [m/s].
        sigma: stimulation as the plugin reads it (ctrl clipped to ctrlrange and [0, 1]) [-].
    """

    activation_state: float
    q: float
    l_ce: float
    l_mtc: float
    v_mtc: float
    sigma: float


@dataclass(frozen=True)
class MuscleStatus:
    """What the plugin recorded for one muscle in one ``MjData`` since its last reset.

    Attributes:
        code: 0 while every state was valid, else the kind of the first invalid one.
        reason: what ``code`` means.
        time: simulation time of the first invalid state [s] (0 if none).
        state: that state (activation state, l_CE, l_MTC, v_MTC, σ).
        evaluations: muscle evaluations (one per model evaluation; RK4 makes four per step).
        eccentric: evaluations on the eccentric branch of the force-velocity relation.
        no_real_root: evaluations with a negative discriminant (v_CE := 0).
        rest_starts: how often the plugin put the muscle at rest (l_CE was 0, as after a reset).
        bad_ctrl: evaluations that met a non-finite ctrl (read as σ = 0).
        slack: evaluations with a slack tendon (l_MTC - l_CE <= l_SEE,0: F_SEE = 0).
        collapsed: evaluations with the CE as long as the whole path, carried along by it.
        slack_starts: rest starts at the slack rest state (no isometric equilibrium there).
    """

    code: int
    reason: str
    time: float
    state: Mapping[str, float]
    evaluations: int
    eccentric: int
    no_real_root: int
    rest_starts: int
    bad_ctrl: int
    slack: int = 0
    collapsed: int = 0
    slack_starts: int = 0

    @property
    def ok(self) -> bool:
        return self.code == 0


# ------------------------------------------------------------------------------------------
# Muscle <-> plugin config


def plugin_config(
    muscle: Muscle | Sequence[Muscle], *, initial_sigma: float | Sequence[float | None] | None = None
) -> dict[str, str]:
    """The ``hillmj.muscle`` config (key -> value text) of a muscle, or of the muscles of one plugin
    instance, with every parameter explicit.

    For several muscles (the instance's actuators, in actuator order) a key whose value is the
    same for all is written once; otherwise its value is one word per muscle, ``"-"`` for a muscle
    that does not have the key (a Zajac muscle's ``hatze_form``, the other activation model's
    parameters): the per-actuator values of ``docs/mujoco.md``. One instance for many muscles is
    the faster layout (the plugin evaluates an instance's muscles two at a time).

    Args:
        muscle: the muscle, or the muscles.
        initial_sigma: the stimulation of the rest state the plugin starts from after a reset
            (default: left out, i.e. the plugin's 0, the passive equilibrium); for several muscles
            one for all or one per muscle.
    """
    if not isinstance(muscle, Muscle) and isinstance(muscle, Sequence) and muscle:
        muscles = list(muscle)
        sigmas = list(initial_sigma) if isinstance(initial_sigma, Sequence) else [initial_sigma] * len(muscles)
        if len(sigmas) != len(muscles):
            raise HillDeclarationError(
                f"initial_sigma has {len(sigmas)} values for {len(muscles)} muscles: expected one for all or one each"
            )
        return _merged([plugin_config(m, initial_sigma=s) for m, s in zip(muscles, sigmas)])
    if not isinstance(muscle, Muscle):
        raise HillDeclarationError(f"muscle {muscle!r} is invalid: expected a hillmj.Muscle or a list of them")
    act = muscle.activation
    cfg = {"activation": act.kind}
    if isinstance(act, HatzeActivation):
        cfg["hatze_form"] = act.form
    cfg["eccentric"] = "true" if muscle.ce.eccentric else "false"
    cfg["tendon"] = muscle.tendon
    # repr of a float is its shortest round-trip text: strtod reads back the same double
    cfg.update({name: repr(muscle.get(name)) for name in muscle.parameter_names})
    cfg["l_mtc_ref"] = repr(float(muscle.l_mtc_ref))
    if initial_sigma is not None:
        if isinstance(initial_sigma, Sequence):
            raise HillDeclarationError(
                f"initial_sigma = {initial_sigma!r} is invalid for one muscle: expected a number"
            )
        s = float(initial_sigma)
        if not (math.isfinite(s) and 0.0 <= s <= 1.0):
            raise HillDeclarationError(
                f"initial_sigma = {initial_sigma!r} is invalid: expected a stimulation in [0, 1]"
            )
        cfg["initial_sigma"] = repr(s)
    return cfg


def _merged(configs: Sequence[Mapping[str, str]]) -> dict[str, str]:
    """One instance's config from its actuators' own (in actuator order): a value the same for all
    written once, else one word per actuator (``"-"`` where an actuator has no value)."""
    keys = list(dict.fromkeys(key for cfg in configs for key in cfg))
    out = {}
    for key in keys:
        words = [cfg.get(key, "-") for cfg in configs]
        out[key] = words[0] if len(set(words)) == 1 else " ".join(words)
    return out


def _actuator_words(config: Mapping[str, str], rank: int, n: int, instance: str) -> dict[str, str]:
    """The config of the instance's actuator of rank ``rank`` (of ``n``) from the instance's config."""
    out = {}
    for key, value in config.items():
        words = str(value).split()
        if len(words) not in (0, 1, n):
            raise HillDeclarationError(
                f"plugin instance {instance!r}: config key {key!r} has {len(words)} values, expected 1 (for every "
                f"actuator of the instance) or {n} (one per actuator, in actuator order)"
            )
        word = words[0] if len(words) == 1 else words[rank] if words else "-"
        if word != "-":
            out[key] = word
    return out


def _muscle_from_plugin(
    p: np.ndarray, kind: int, a: np.ndarray, l_mtc_ref: float, name: str, tendon: str = "elastic"
) -> Muscle:
    """The :class:`~hillmj.params.Muscle` of a packed plugin parameter set (inverse of kernels.pack)."""
    ce = ContractileElement(
        f_max=p[K.F_MAX], l_ce_opt=p[K.L_OPT], delta_w_asc=p[K.DW_ASC], delta_w_des=p[K.DW_DES],
        nu_asc=p[K.NU_ASC], nu_des=p[K.NU_DES], a_rel0=p[K.A_REL0], b_rel0=p[K.B_REL0], f_e=p[K.F_E],
        s_e=p[K.S_E], eccentric=bool(p[K.ECC_FLAG] > 0.5),
    )  # fmt: skip
    pee = ParallelElastic(l_pee0_rel=p[K.L_PEE0_REL], f_pee=p[K.F_PEE], nu_pee=p[K.NU_PEE])
    see = SerialElastic(l_see0=p[K.L_SEE0], delta_u_nll=p[K.DU_NLL], delta_u_l=p[K.DU_L], delta_f_see0=p[K.DF_SEE0])
    sde = SerialDamping(d_se=p[K.D_SE], r_se=p[K.R_SE])
    if kind == K.ZAJAC:
        act = ZajacActivation(tau=a[K.TAU], beta=a[K.BETA], q0=a[K.Q0])
    else:
        act = HatzeActivation(
            m=a[K.M_HATZE], nu=a[K.NU_HATZE], rho_c=a[K.RHO_C], l_rho=a[K.L_RHO], q0=a[K.Q0],
            form="compact" if kind == K.HATZE_COMPACT else "gamma",
        )  # fmt: skip
    return Muscle(
        ce=ce, pee=pee, see=see, sde=sde, activation=act, l_mtc_ref=float(l_mtc_ref), name=name, variant="mjcf",
        tendon=tendon,
    )  # fmt: skip


def _same_physics(a: Muscle, b: Muscle) -> bool:
    return (
        type(a.activation) is type(b.activation)
        and getattr(a.activation, "form", None) == getattr(b.activation, "form", None)
        and a.ce.eccentric == b.ce.eccentric
        and a.tendon == b.tendon
        and a.l_mtc_ref == b.l_mtc_ref
        and np.array_equal(a.to_array(), b.to_array())
    )


def hill_actuators(spec: mujoco.MjSpec) -> tuple[str, ...]:
    """Names of the ``hillmj.muscle`` actuators of a model specification, in actuator order."""
    names = []
    for act in spec.actuators:
        plugin = act.plugin
        if plugin.active and plugin.plugin_name == P.PLUGIN_NAME:
            names.append(act.name)
    return tuple(names)


def configure(spec: mujoco.MjSpec, muscles: Mapping[str, Muscle], *, initial_sigma: float | None = None) -> None:
    """Write muscles into the ``hillmj.muscle`` actuators of a model about to be compiled.

    Each named actuator's parameters are replaced by its muscle's (:func:`plugin_config`), so the
    compiled model carries every parameter: in its own config, or, for an actuator of a named
    plugin instance, in its words of the instance's per-actuator values. The other actuators of
    such an instance keep theirs, so actuators sharing an instance may be given different muscles.

    Raises:
        HillDeclarationError: naming the actuator, for a name that is not a Hill muscle of the
            spec or that refers to a missing instance.
    """
    hill = hill_actuators(spec)
    shared: dict[str, dict[str, Muscle]] = {}
    for name, muscle in muscles.items():
        if name not in hill:
            raise HillDeclarationError(
                f"{name!r} is not a {P.PLUGIN_NAME} actuator of this model (Hill muscles: {', '.join(hill) or 'none'})"
            )
        cfg = plugin_config(muscle, initial_sigma=initial_sigma)
        plugin = spec.actuator(name).plugin
        if plugin.name:
            # refers to a named instance (the bindings cannot read such an actuator's own config)
            shared.setdefault(plugin.name, {})[name] = muscle
        else:
            plugin.config = cfg
    for instance_name, given in shared.items():
        instance = next((p for p in spec.plugins if p.name == instance_name), None)
        if instance is None:
            raise HillDeclarationError(
                f"actuator {next(iter(given))!r} refers to plugin instance {instance_name!r}, which is missing"
            )
        members = [name for name in hill if spec.actuator(name).plugin.name == instance_name]
        old = dict(instance.config)
        instance.config = _merged([
            plugin_config(given[name], initial_sigma=initial_sigma) if name in given
            else _actuator_words(old, rank, len(members), instance_name)
            for rank, name in enumerate(members)
        ])  # fmt: skip


# ------------------------------------------------------------------------------------------
# the largest timestep a muscle's fast modes allow

# MuJoCo's integrators by name; implicit and implicitfast reach a plugin's states and force as
# euler does (their implicit part is the joints' damping and the derivatives of affine actuators)
_INTEGRATOR_NAMES = {
    int(mujoco.mjtIntegrator.mjINT_EULER): "euler",
    int(mujoco.mjtIntegrator.mjINT_IMPLICIT): "implicit",
    int(mujoco.mjtIntegrator.mjINT_IMPLICITFAST): "implicitfast",
    int(mujoco.mjtIntegrator.mjINT_RK4): "rk4",
}
# the safe step is this share of the stability limit: at half of Euler's limit a real mode's
# discrete eigenvalue 1 + h λ stays in [0, 1] (it decays without alternating sign, which is
# what chatter is) and an undamped oscillation gets 2π steps per period
SAFETY = 0.5
_LONGEST = 10.0  # s: a stability limit beyond this is no limit for any step MuJoCo takes
_SIDE = 1e-9  # l_CE offset (in l_CE,opt) that puts the Jacobian on one side of the kink at v_CE = 0
_GRID, _FINE = 2.0**0.25, 2.0 ** (1.0 / 64.0)  # the scan's steps, and the bisection's last interval
_SHARE = 0.1  # a muscle takes part in a mode that moves it by at least this share of the most moved one
_MODES = ("activation", "CE relaxation", "tendon-mass oscillation", "tendon-mass oscillation")


@dataclass(frozen=True)
class SafeTimestep:
    """The largest timestep one Hill muscle's fast modes allow at a pose (:func:`safe_timesteps`).

    Attributes:
        muscle: the actuator's name.
        safe: the safe timestep, :data:`SAFETY` times :attr:`stable` [s] (``inf``: nothing limits it).
        stable: the smallest timestep at which the integrator's linearised one-step map has a growing
            mode in which this muscle takes part [s], to 1.1 % (rounded down).
        mode: what moves this muscle most in that mode: ``"tendon-mass oscillation"`` (its tendon
            against the mass it moves, with SDE and CE), ``"CE relaxation"`` (its CE length settling
            through the SEE/SDE/CE force balance), ``"activation"``; or ``"none"`` (no limit below
            10 s), ``"slack tendon"`` (no rest state at this pose: the tendon carries nothing) or
            ``"rigid tendon"`` (``Muscle.tendon == "rigid"``: no tendon or CE mode; its force-velocity
            damping on the joints is MuJoCo's implicit integrators' to take, docs/mujoco.md).
        partners: the other muscles that take part in that mode (co-contracting muscles on the
            same joints add their stiffness to the joints' modes).
        sigma: the stimulation of the rest state that limits it [-].
        timestep: the model's timestep [s].
        integrator: the integrator the limit is for (``"euler"``, ``"implicit"``,
            ``"implicitfast"`` or ``"rk4"``).
        inverse_mass: J M⁻¹ Jᵀ of the muscle's tendon at the pose: the inverse of the mass it moves
            alone [1/kg].
    """

    muscle: str
    safe: float
    stable: float
    mode: str
    partners: tuple[str, ...]
    sigma: float
    timestep: float
    integrator: str
    inverse_mass: float

    @property
    def factor(self) -> float:
        """The model's timestep over the safe one: above 1, the step is too large for this muscle."""
        return self.timestep / self.safe

    @property
    def exceeded(self) -> bool:
        """Whether the model's timestep is larger than the safe one."""
        return self.timestep > self.safe


def _integrator_name(model: mujoco.MjModel) -> str:
    return _INTEGRATOR_NAMES.get(int(model.opt.integrator), f"mjtIntegrator {int(model.opt.integrator)}")


class _Linearisation:
    """The muscles' dynamics at their rest states, coupled through the masses their tendons move.

    With W = J M⁻¹ Jᵀ the tendons' inverse mass matrix (J: the tendons' Jacobian) and W = U Uᵀ
    (U: n × r, r = rank W), the tendon lengths are l = l* + U z and the joints give
    dz/dt = w, dw/dt = -Uᵀ F_MTC(a, l_CE, l, U w), each muscle adding its activation a and CE
    length l_CE. The state (a for every present muscle, then l_CE, then z, then w) is 2 n + 2 r
    long; muscles without a rest state (slack) carry no force and are left out.
    """

    def __init__(self, muscles, l_mtc, basis, sigma):
        self.basis = basis
        rows = []
        for i, muscle in enumerate(muscles):
            if muscle.tendon == "rigid":  # no SEE or CE state of its own: none of these modes
                continue
            rest = _rest_state(muscle, float(l_mtc[i]), sigma)
            if rest is None:
                continue
            # the concentric side of the kink: the CE less damped there (the eccentric side moves the
            # tendon-mass limit by at most a few per cent and the CE relaxation's up to twice)
            y = rest + np.array([0.0, _SIDE * muscle.ce.l_ce_opt, 0.0, 0.0])
            kernel = _KernelModel(muscle)
            try:
                jac = kernel.jacobian(y, sigma, INERTIAL, kernel.aux(mass=1.0, g=0.0)).states
            except FloatingPointError:  # at the pole of Hatze's ρ: no rate to linearise
                continue
            rows.append((i, jac, muscle.ce.l_ce_opt))
        self.present = np.array([i for i, _, _ in rows], dtype=np.int64)
        self.l_opt = np.array([l for _, _, l in rows])
        n, r = len(rows), basis.shape[1]
        self.n, self.r = n, r
        a = np.zeros((2 * n + 2 * r, 2 * n + 2 * r))
        z, w = slice(2 * n, 2 * n + r), slice(2 * n + r, 2 * n + 2 * r)
        a[z, w] = np.eye(r)
        for p, (i, jac, _) in enumerate(rows):
            u = basis[i]
            for row, own in ((p, jac[0]), (n + p, jac[1])):  # activation and CE rates
                a[row, p], a[row, n + p] = own[0], own[1]
                a[row, z], a[row, w] = own[2] * u, own[3] * u
            force = -jac[3]  # dF_MTC/d(a, l_CE, l_MTC, v_MTC): the inertial row on a unit mass
            a[w, p] -= u * force[0]
            a[w, n + p] -= u * force[1]
            a[w, z] -= np.outer(u, u) * force[2]
            a[w, w] -= np.outer(u, u) * force[3]
        self.jac = a

    def one_step_map(self, h: float, integrator: str) -> np.ndarray:
        """The linearised one-step map of MuJoCo's integrator.

        Euler (also implicit and implicitfast): the plugin's states by explicit Euler, the joints
        semi-implicitly (w from the forces at the start of the step, then z with the new w). RK4:
        the stability polynomial of h·jac, since MuJoCo's RK4 takes joints and plugin states together.
        """
        step = h * self.jac
        eye = np.eye(step.shape[0])
        if integrator == "rk4":
            out, term = eye.copy(), eye
            for k in range(1, 5):
                term = term @ step / k
                out = out + term
            return out
        out = eye + step
        z, w = slice(2 * self.n, 2 * self.n + self.r), slice(2 * self.n + self.r, None)
        out[z] = eye[z] + h * out[w]  # z_k+1 = z_k + h w_k+1
        return out

    def growing(self, h: float, integrator: str, growth: float) -> dict[int, tuple[float, str, tuple[int, ...]]]:
        """Present muscle -> (|μ|, mode, partners) of the fastest-growing mode it takes part in at h.

        A mode grows when its discrete eigenvalue's modulus exceeds the muscles' own growth over the
        step (1 where they are stable; a muscle pulling a free mass along its force-length
        relation may have a slowly growing mode, which is not the integrator's doing).
        """
        values, vectors = np.linalg.eig(self.one_step_map(h, integrator))
        bound = math.exp(h * growth) * (1.0 + 1e-9)
        n, r = self.n, self.r
        out: dict[int, tuple[float, str, tuple[int, ...]]] = {}
        for k in np.flatnonzero(np.abs(values) > bound):
            v = np.abs(vectors[:, k])
            u = np.abs(self.basis[self.present] @ vectors[2 * n : 2 * n + r, k])
            du = np.abs(self.basis[self.present] @ vectors[2 * n + r :, k]) * h
            # how far the mode moves each muscle's activation, CE and tendon, in units of its l_CE,opt
            # (activation: of its range); a muscle takes part where one of these is a tenth of the
            # most moved muscle's, in a part the mode moves by a tenth of its largest (a joint's mode
            # carries every tendon on the joint, whichever CE yields most)
            parts = np.stack([v[:n], v[n : 2 * n] / self.l_opt, u / self.l_opt, du / self.l_opt], axis=1)
            column = parts.max(axis=0)
            moved = column >= _SHARE * column.max()
            taking = np.flatnonzero(np.any(parts[:, moved] >= _SHARE * column[moved], axis=1))
            for p in taking:
                if p not in out or abs(values[k]) > out[p][0]:
                    out[int(p)] = (
                        float(abs(values[k])),
                        _MODES[int(np.argmax(parts[p]))],
                        tuple(int(q) for q in taking),
                    )
        return out


def _rest_state(muscle: Muscle, l_mtc: float, sigma: float) -> np.ndarray | None:
    """The isometric rest state (a, l_CE, l_MTC, 0) of the muscle at l_MTC and σ (the shortest
    stable one where there are several), or None where a slack tendon leaves none."""
    try:
        first = find_equilibrium(muscle, l_mtc, sigma, select=0)
    except NoEquilibriumError:
        return None
    l_ce = next((l for l, stable in zip(first.roots, first.stable_roots) if stable), None)
    if l_ce is None:
        return None
    state, _ = steady_activation(muscle, sigma, l_ce)
    return np.array([state, l_ce, l_mtc, 0.0])


def _limits(lin: _Linearisation, integrator: str, cap: float) -> dict[int, tuple[float, str, tuple[int, ...]]]:
    """Present muscle -> (stable step, mode, partners) for the limits below ``cap``.

    The first step at which any mode grows is bracketed by doubling from 1/16 of the fastest
    mode's time scale; from there the step is scanned up by 2^(1/4), and where muscles first
    take part in a growing mode the interval is bisected (in log) down to 2^(1/64), each muscle
    going with the half where it first does: its limit is the lower end of its last interval.
    """
    eig = np.linalg.eigvals(lin.jac)
    fastest = float(np.max(np.abs(eig))) if eig.size else 0.0
    if not (fastest > 0.0 and np.all(np.isfinite(eig))):
        return {}
    growth = max(float(np.max(eig.real)), 0.0)

    def stable(h: float) -> bool:
        radius = float(np.max(np.abs(np.linalg.eigvals(lin.one_step_map(h, integrator)))))
        return radius <= math.exp(h * growth) * (1.0 + 1e-9)

    lo = 0.0625 / fastest
    while not stable(lo) and lo > 1e-15:
        lo *= 0.5
    hi = lo
    while stable(hi):
        lo, hi = hi, hi * 2.0
        if lo > cap:
            return {}
    while hi / lo > _GRID:
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    out: dict[int, tuple[float, str, tuple[int, ...]]] = {}
    while len(out) < lin.n and lo <= cap:
        hi = lo * _GRID
        at_hi = lin.growing(hi, integrator, growth)
        pending = [(lo, hi, set(at_hi) - set(out), at_hi)]
        while pending:
            a, b, muscles, at_b = pending.pop()
            if not muscles:
                continue
            if b / a <= _FINE * (1.0 + 1e-12):
                out.update({p: (a, *at_b[p][1:]) for p in muscles})
                continue
            mid = math.sqrt(a * b)
            at_mid = lin.growing(mid, integrator, growth)
            early = muscles & set(at_mid)
            pending += [(a, mid, early, at_mid), (mid, b, muscles - early, at_b)]
        lo = hi
    return out


def safe_timesteps(
    muscles: Mapping[str, Muscle],
    l_mtc,
    inverse_mass,
    timestep: float,
    *,
    integrator: str = "euler",
    sigmas: tuple[float, ...] = (0.0, 1.0),
) -> tuple[SafeTimestep, ...]:
    """The largest timestep MuJoCo's integrator takes stably for each muscle, on the masses they move.

    The muscles' dynamics (activation, l_CE, MTC length and velocity; the reference model's
    analytic Jacobian, :meth:`hillmj.dynamics.Model.jacobian`) are linearised at their isometric
    rest states at ``l_mtc``, all at one stimulation, and coupled through ``inverse_mass``
    (d²l_MTC/dt² = -W F_MTC, W = J M⁻¹ Jᵀ of their tendons, so co-contracting muscles on one
    joint add up), for each stimulation in ``sigmas`` (default rest and full: at full activation
    the tendons are in their stiff linear zone and every muscle pulls at once, at rest the CE,
    whose force-velocity damping scales with q F_max, relaxes fastest against a stretched PEE).
    A muscle's stability limit is the smallest step at which the integrator's one-step map of
    that linearisation has a growing mode in which the muscle takes part (moved by at least a
    tenth of the most moved muscle), over the stimulations; its safe step is :data:`SAFETY`
    times that. Other forces on the joints (joint damping, which MuJoCo's Euler integrates
    implicitly, gravity, contacts) are left out.

    Args:
        muscles: the muscles by actuator name, in the order of ``l_mtc`` and ``inverse_mass``.
        l_mtc: their MTC (tendon) lengths at the pose [m].
        inverse_mass: W = J M⁻¹ Jᵀ of their tendons at the pose [1/kg], n × n (zeros: the
            tendons move nothing).
        timestep: the model's timestep [s] (each result compares it with the safe one).
        integrator: ``"euler"``, ``"implicit"``, ``"implicitfast"`` or ``"rk4"``.
        sigmas: the stimulations of the rest states to linearise at, each in [0, 1].

    Returns:
        One :class:`SafeTimestep` per muscle, in the order of ``muscles``.

    Raises:
        ValueError: for a timestep that is not a positive number, an unknown integrator, an
            inverse mass matrix of another shape or that is not symmetric positive semidefinite, or
            a stimulation outside [0, 1].
    """
    names = list(muscles)
    n = len(names)
    if not (isinstance(timestep, (int, float)) and math.isfinite(timestep) and timestep > 0.0):
        raise ValueError(f"timestep = {timestep!r} is invalid: expected a positive time in s")
    if integrator not in _INTEGRATOR_NAMES.values():
        raise ValueError(
            f"integrator {integrator!r} is invalid: expected one of {', '.join(_INTEGRATOR_NAMES.values())}"
        )
    l_mtc = np.asarray(l_mtc, dtype=float).reshape(-1)
    w = np.asarray(inverse_mass, dtype=float)
    if l_mtc.shape != (n,) or w.shape != (n, n):
        raise ValueError(
            f"l_mtc of shape {l_mtc.shape} and inverse_mass of shape {w.shape} are invalid for {n} muscles: "
            f"expected ({n},) and ({n}, {n})"
        )
    values, vectors = np.linalg.eigh(0.5 * (w + w.T)) if n else (np.zeros(0), np.zeros((0, 0)))
    scale = float(np.max(np.abs(values))) if n else 0.0
    if not (np.all(np.isfinite(w)) and np.allclose(w, w.T, rtol=1e-6, atol=1e-12 * scale)
            and np.all(values >= -1e-9 * scale)):  # fmt: skip
        raise ValueError(
            f"inverse_mass = {w.tolist()!r} is invalid: expected J M^-1 J^T, a symmetric positive semidefinite "
            "matrix in 1/kg"
        )
    keep = values > 1e-12 * scale
    basis = vectors[:, keep] * np.sqrt(values[keep])
    order = [muscles[name] for name in names]
    best: dict[int, tuple[float, str, tuple[int, ...], float]] = {}
    rested: set[int] = set()
    with _one_blas_thread():
        for sigma in sigmas:
            lin = _Linearisation(order, l_mtc, basis, float(sigma))
            rested |= set(int(i) for i in lin.present)
            # a scan past every muscle's best so far would find nothing smaller
            cap = min(_LONGEST, max((best[i][0] if i in best else math.inf) for i in range(n)))
            for p, (h, mode, partners) in _limits(lin, integrator, cap).items():
                i = int(lin.present[p])
                if i not in best or h < best[i][0]:
                    best[i] = (h, mode, tuple(int(lin.present[q]) for q in partners if q != p), float(sigma))
    out = []
    for i, name in enumerate(names):
        none = "rigid tendon" if order[i].tendon == "rigid" else "none" if i in rested else "slack tendon"
        stable, mode, partners, sigma = best.get(i, (math.inf, none, (), math.nan))
        out.append(
            SafeTimestep(
                muscle=name, safe=SAFETY * stable, stable=stable, mode=mode,
                partners=tuple(names[q] for q in partners), sigma=sigma, timestep=float(timestep),
                integrator=integrator, inverse_mass=float(w[i, i]),
            )
        )  # fmt: skip
    return tuple(out)


def _one_blas_thread() -> contextlib.AbstractContextManager:
    """BLAS on one thread while the check runs.

    The check is thousands of dense eigendecompositions of a few hundred rows: OpenBLAS's threads
    gain little on them and, on a machine whose cores are busy, spin against each other (MyoSuite's
    torso, 216 muscles, converted in 48 s with the default threads and 16 s with one on 2 loaded
    cores; on idle ones both take the same, benchmarks/bench_convert_myosuite.py). Results do not change: LAPACK's eigensolvers
    give the same numbers on any number of threads up to rounding, which the check's bisection
    on a 2^(1/64) grid does not see."""
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")


def _tendon_inverse_mass(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """J P Jᵀ of the tendons at the pose in ``data`` (ntendon × ntendon) [1/kg]: its diagonal is
    the inverse of the mass each tendon moves alone.

    P = M⁻¹ - M⁻¹ Gᵀ (G M⁻¹ Gᵀ + R)⁻¹ G M⁻¹ is the joints' inverse inertia once MuJoCo's solver
    has imposed the model's equality constraints within the step (G their Jacobian, R their
    regularisation, the give of a soft constraint): a kneecap or knee translation that OpenSim
    couples to the knee angle moves with the leg, not as a free light body. Contacts and joint
    limits, which act only where they are active, are left out, and so is the constraints'
    slower restoring spring. The tendon Jacobian J by central differences of the tendon lengths
    over each degree of freedom (MuJoCo keeps it sparse, and not for every tendon type in the
    same layout). Leaves ``data`` at its pose after :func:`mujoco.mj_fwdPosition` (no actuator
    is evaluated).
    """
    q0 = data.qpos.copy()
    jac = np.empty((model.ntendon, model.nv))
    eps = 1e-6
    for k in range(model.nv):
        lengths = []
        for sign in (1.0, -1.0):
            dq = np.zeros(model.nv)
            dq[k] = sign * eps
            q = q0.copy()
            mujoco.mj_integratePos(model, q, dq, 1.0)
            data.qpos[:] = q
            mujoco.mj_kinematics(model, data)
            mujoco.mj_comPos(model, data)
            mujoco.mj_tendon(model, data)
            lengths.append(data.ten_length.copy())
        jac[:, k] = (lengths[0] - lengths[1]) / (2.0 * eps)
    data.qpos[:] = q0
    mujoco.mj_fwdPosition(model, data)
    x = np.zeros_like(jac)
    mujoco.mj_solveM(model, data, x, jac)
    out = jac @ x.T
    rows = np.flatnonzero(data.efc_type[: data.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY)
    if rows.size:
        g = _constraint_jacobian(model, data)[rows]
        y = np.zeros_like(g)
        mujoco.mj_solveM(model, data, y, g)
        coupling = jac @ y.T  # J M⁻¹ Gᵀ
        out -= coupling @ np.linalg.solve(g @ y.T + np.diag(data.efc_R[rows]), coupling.T)
    return out


def _constraint_jacobian(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """data.efc_J as a dense nefc × nv array, from whichever layout the model uses."""
    nefc, nv = data.nefc, model.nv
    if not mujoco.mj_isSparse(model):
        return np.asarray(data.efc_J[: nefc * nv]).reshape(nefc, nv).copy()
    out = np.zeros((nefc, nv))
    for i in range(nefc):
        adr, nnz = int(data.efc_J_rowadr[i]), int(data.efc_J_rownnz[i])
        out[i, data.efc_J_colind[adr : adr + nnz]] = data.efc_J[adr : adr + nnz]
    return out


# ------------------------------------------------------------------------------------------
# the compiled model's muscles


class HillMuscles:
    """The Hill muscles (``hillmj.muscle`` actuators) of one compiled MuJoCo model.

    Parameters are read from the model as the plugin reads them; state, status and counters
    live in each ``MjData`` (so any number of datas, on any threads, are independent).

    Args:
        model: the compiled model.
        muscles: the :class:`~hillmj.params.Muscle` objects the model was written from, by
            actuator name (e.g. by :func:`configure`); :meth:`muscle` returns these (with their
            names) after checking they equal what the model holds. Muscles read from the
            model are named after their plugin instance where its actuators share one parameter
            set, else after their actuator, with variant ``"mjcf"``.

    Raises:
        HillDeclarationError: if the model has no Hill muscles, or a given muscle names another
            actuator or differs from the model's config.
    """

    def __init__(self, model: mujoco.MjModel, *, muscles: Mapping[str, Muscle] | None = None):
        slot = P.plugin_slot()
        ours = {i for i in range(model.nplugin) if int(model.plugin[i]) == slot}
        ids = [i for i in range(model.nu) if int(model.actuator_plugin[i]) in ours]
        if not ids:
            raise HillDeclarationError(
                f'the model has no {P.PLUGIN_NAME} actuators: declare <extension><plugin plugin="{P.PLUGIN_NAME}"/>'
                f'</extension> and <plugin plugin="{P.PLUGIN_NAME}" tendon="..." actdim="2" dyntype="user"/> in '
                "<actuator> (docs/mujoco.md)"
            )
        self.model = model
        names = []
        for i in ids:
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i)
            names.append(name if name else f"actuator{i}")
        self.names: tuple[str, ...] = tuple(names)
        self.actuator_ids = np.array(ids, dtype=np.int64)
        self.instance_ids = np.array([model.actuator_plugin[i] for i in ids], dtype=np.int64)
        self.tendon_ids = np.array([model.actuator_trnid[i, 0] for i in ids], dtype=np.int64)
        self.act_adr = np.array([model.actuator_actadr[i] for i in ids], dtype=np.int64)
        self.ctrl_adr = np.array([model.actuator_ctrladr[i] for i in ids], dtype=np.int64)
        self.out_adr = np.array([model.actuator_outadr[i] for i in ids], dtype=np.int64)
        # each actuator's status block in plugin_state: its instance's block, by order within it
        status_adr = []
        for i, inst in zip(ids, self.instance_ids):
            rank = sum(1 for j in range(i) if model.actuator_plugin[j] == inst)
            status_adr.append(int(model.plugin_stateadr[inst]) + rank * len(P.STATUS_FIELDS))
        self.status_adr = np.array(status_adr, dtype=np.int64)
        self._muscles: dict[str, Muscle] = {}
        self._initial_sigma: dict[str, float] = {}
        self._packed: dict[str, tuple] = {}
        given = dict(muscles or {})
        extra = sorted(set(given) - set(self.names))
        if extra:
            raise HillDeclarationError(
                f"muscles names {extra[0]!r}, which is not a Hill muscle of this model (Hill muscles: "
                f"{', '.join(self.names)})"
            )
        configs = [P.actuator_config(model, int(i)) for i in ids]
        # the tendon form per actuator too (config key tendon: an instance may mix elastic and rigid)
        tendons = [P.actuator_tendon(model, int(i)) for i in ids]
        rows = [np.concatenate([p, a, extra]) for p, _, a, extra in configs]
        self._table = (np.array(rows), np.array([kind for _, kind, _, _ in configs], dtype=np.int64))
        # an instance whose actuators share one parameter set names it (e.g. "mus01" of two muscles)
        sets: dict[int, list] = {}
        for inst, row, kind, tendon in zip(self.instance_ids.tolist(), rows, self._table[1].tolist(), tendons):
            sets.setdefault(inst, []).append((kind, tendon, row))
        one_set = {
            inst: all(k == group[0][0] and t == group[0][1] and np.array_equal(r, group[0][2]) for k, t, r in group)
            for inst, group in sets.items()
        }
        for name, inst, (p, kind, a, (l_mtc_ref, initial_sigma)), tendon in zip(
            self.names, self.instance_ids, configs, tendons
        ):
            label = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_PLUGIN, int(inst)) if one_set[int(inst)] else None
            read = _muscle_from_plugin(p, kind, a, l_mtc_ref, label or name, tendon)
            m = given.get(name, read)
            if not _same_physics(m, read):
                raise HillDeclarationError(
                    f"Hill muscle {name!r}: the model's config differs from the muscle given for it "
                    "(write it with hillmj.mujoco.configure before compiling)"
                )
            self._muscles[name] = m
            self._initial_sigma[name] = float(initial_sigma)
            self._packed[name] = (p, kind, a)

    # -- parameters --------------------------------------------------------------------------

    def index(self, name: str | None = None) -> int:
        """Slot index of muscle ``name`` (default: the first Hill muscle)."""
        if name is None:
            return 0
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"no Hill muscle {name!r} in this model (muscles: {', '.join(self.names)})") from None

    def muscle(self, name: str | None = None) -> Muscle:
        """The parameters of muscle ``name`` (default: the first)."""
        return self._muscles[self.names[self.index(name)]]

    def initial_sigma(self, name: str | None = None) -> float:
        """The stimulation of the rest state the plugin starts muscle ``name`` from after a reset."""
        return self._initial_sigma[self.names[self.index(name)]]

    def parameter_table(self) -> tuple[np.ndarray, np.ndarray]:
        """Every muscle's parameters as the plugin reads them, one row per muscle (in the order of
        :attr:`names`): the per-actuator layout a batched engine reads instead of the plugin's config.

        Returns:
            ``(rows, kinds)``: ``rows`` of shape ``(n, 27)`` with columns ``p`` (0-19: the MTC
            parameters in :data:`hillmj.params.MTC_PARAMETER_NAMES` order and the eccentric flag,
            as :func:`hillmj.kernels.pack`'s ``p``), ``a`` (20-24: q0 and tau, beta (Zajac) or
            l_rho, rho_c, m, nu (Hatze), as its ``a``) and (25, 26) ``l_mtc_ref`` [m] and
            ``initial_sigma``; ``kinds`` the activation kind of each (:data:`hillmj.kernels.ZAJAC`,
            ``HATZE_COMPACT``, ``HATZE_GAMMA``).
        """
        return self._table[0].copy(), self._table[1].copy()

    # -- state -------------------------------------------------------------------------------

    def update_lengths(self, data: mujoco.MjData) -> None:
        """Compute tendon lengths and velocities at the current qpos/qvel (no actuation stage)."""
        mujoco.mj_fwdPosition(self.model, data)
        mujoco.mj_fwdVelocity(self.model, data)

    def _sigma(self, data: mujoco.MjData, s: int) -> float:
        u = int(self.ctrl_adr[s])
        sigma = float(data.ctrl[u])
        if not math.isfinite(sigma):
            return 0.0
        m = self.model
        if m.actuator_ctrllimited[u] and not (m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CLAMPCTRL):
            lo, hi = m.actuator_ctrlrange[u]
            sigma = min(max(sigma, float(lo)), float(hi))
        return min(max(sigma, 0.0), 1.0)

    def state(self, data: mujoco.MjData, name: str | None = None) -> MuscleState:
        """State of muscle ``name`` as stored in ``data`` (lengths as of the last forward pass).

        A rigid tendon's l_CE is where the path puts it, l_MTC - l_SEE(F_max), as the plugin
        evaluates it (act[1] follows it to within a step).
        """
        s = self.index(name)
        p, kind, a = self._packed[self.names[s]]
        adr = int(self.act_adr[s])
        o = int(self.out_adr[s])
        muscle = self.muscle(name)
        l_mtc = float(data.actuator_length[o])
        state = float(data.act[adr])
        l_ce = l_mtc - muscle.l_see_loaded if muscle.tendon == "rigid" else float(data.act[adr + 1])
        q = float(K.activity(state, l_ce, p[K.L_OPT], kind, a))
        return MuscleState(
            activation_state=state,
            q=q,
            l_ce=l_ce,
            l_mtc=l_mtc,
            v_mtc=float(data.actuator_velocity[o]),
            sigma=self._sigma(data, s),
        )

    def forces(self, data: mujoco.MjData, name: str | None = None) -> MTCForces:
        """Element forces of muscle ``name`` at its state in ``data`` (the core force law, or
        :func:`hillmj.forces.rigid_tendon_forces` for a rigid tendon)."""
        st = self.state(data, name)
        muscle = self.muscle(name)
        if muscle.tendon == "rigid":
            return rigid_tendon_forces(muscle, st.l_mtc, st.v_mtc, st.q)
        return mtc_forces(muscle, st.l_ce, st.l_mtc, st.v_mtc, st.q)

    def set_state(self, data: mujoco.MjData, name: str | None, q: float, l_ce: float) -> None:
        """Set muscle ``name`` to activity ``q`` and CE length ``l_ce`` [m]."""
        s = self.index(name)
        p, kind, a = self._packed[self.names[s]]
        q0 = self.muscle(name).activation.q0
        if not (q0 <= q <= 1.0):
            raise ValueError(f"q = {q!r} is invalid for muscle {self.names[s]!r}: expected an activity in [{q0:g}, 1]")
        if not (math.isfinite(l_ce) and l_ce > 0.0):
            raise ValueError(
                f"l_ce = {l_ce!r} is invalid for muscle {self.names[s]!r}: expected a positive length in m"
            )
        adr = int(self.act_adr[s])
        data.act[adr] = K.state_from_activity(q, l_ce, p[K.L_OPT], kind, a)
        data.act[adr + 1] = l_ce

    def set_equilibrium(self, data: mujoco.MjData, sigma: float | Mapping[str, float] | None = None) -> None:
        """Put every muscle at its isometric equilibrium at the current MTC length.

        Args:
            data: the data; its qpos defines the tendon lengths.
            sigma: stimulation per muscle (a number for all, a mapping by name, or None for
                the current ctrl).

        The electro-mechanical equilibrium (:func:`hillmj.find_equilibrium`) holds the CE at
        rest at constant l_MTC: a muscle's internal start state in a rig held still. (The
        plugin does the same by itself, at ``initial_sigma``, for a muscle with l_CE = 0.) A
        rigid tendon's CE has no length of its own (l_MTC - l_SEE(F_max)): its equilibrium is
        the steady activation there.
        """
        self.update_lengths(data)
        for s, name in enumerate(self.names):
            if sigma is None:
                sg = self._sigma(data, s)
            elif isinstance(sigma, Mapping):
                sg = float(sigma[name]) if name in sigma else self._sigma(data, s)
            else:
                sg = float(sigma)
            l_mtc = float(data.actuator_length[self.out_adr[s]])
            adr = int(self.act_adr[s])
            muscle = self._muscles[name]
            if muscle.tendon == "rigid":
                l_ce = l_mtc - muscle.l_see_loaded
                data.act[adr] = steady_activation(muscle, sg, l_ce)[0]
                data.act[adr + 1] = l_ce
                continue
            try:
                eq = find_equilibrium(muscle, l_mtc, sg)
            except ValueError as exc:
                raise ValueError(f"Hill muscle {name!r} at l_MTC = {l_mtc:.6g} m, sigma = {sg:g}: {exc}") from exc
            data.act[adr] = eq.activation_state
            data.act[adr + 1] = eq.l_ce

    # -- timestep ----------------------------------------------------------------------------

    def safe_timesteps(
        self, data: mujoco.MjData, integrator: str | None = None, *, sigmas: tuple[float, ...] = (0.0, 1.0)
    ) -> tuple[SafeTimestep, ...]:
        """The safe timestep of every muscle at the pose in ``data`` (:func:`safe_timesteps`).

        The muscles are linearised at their rest states at their tendons' lengths in that pose,
        coupled through the masses the tendons move there (J M⁻¹ Jᵀ); ``data`` is read, not changed.

        Args:
            data: its ``qpos`` (and mocap poses) give the pose; a fresh ``MjData`` is at ``qpos0``.
            integrator: the integrator to check for (default: the model's).
            sigmas: the stimulations of the rest states (default: rest and full).

        Returns:
            One :class:`SafeTimestep` per muscle, in the order of :attr:`names`.
        """
        model = self.model
        pose = mujoco.MjData(model)
        pose.qpos[:] = data.qpos
        pose.mocap_pos[:] = data.mocap_pos
        pose.mocap_quat[:] = data.mocap_quat
        inverse_mass = _tendon_inverse_mass(model, pose)[np.ix_(self.tendon_ids, self.tendon_ids)]
        return safe_timesteps(
            self._muscles, pose.ten_length[self.tendon_ids], inverse_mass, float(model.opt.timestep),
            integrator=_integrator_name(model) if integrator is None else integrator, sigmas=sigmas,
        )  # fmt: skip

    # -- status ------------------------------------------------------------------------------

    def status(self, data: mujoco.MjData, name: str | None = None) -> MuscleStatus:
        """What the plugin recorded for muscle ``name`` in ``data`` since the last reset."""
        s = self.index(name)
        adr = int(self.status_adr[s])
        row = np.asarray(data.plugin_state[adr : adr + len(P.STATUS_FIELDS)], dtype=float)
        code = int(row[_S["code"]])
        return MuscleStatus(
            code=code,
            reason=P.STATUS_TEXT.get(code, f"status code {code}"),
            time=float(row[_S["time"]]),
            state={
                "activation state": float(row[_S["activation_state"]]),
                "l_CE [m]": float(row[_S["l_ce"]]),
                "l_MTC [m]": float(row[_S["l_mtc"]]),
                "v_MTC [m/s]": float(row[_S["v_mtc"]]),
                "sigma": float(row[_S["sigma"]]),
            },
            evaluations=int(row[_S["evaluations"]]),
            eccentric=int(row[_S["eccentric"]]),
            no_real_root=int(row[_S["no_real_root"]]),
            rest_starts=int(row[_S["rest_starts"]]),
            bad_ctrl=int(row[_S["bad_ctrl"]]),
            slack=int(row[_S["slack"]]),
            collapsed=int(row[_S["collapsed"]]),
            slack_starts=int(row[_S["slack_starts"]]),
        )

    def check(self, data: mujoco.MjData, hint: str = "") -> None:
        """Raise :class:`HillStateError` for the earliest invalid state any muscle met in ``data``,
        or, if there is none, for a muscle whose ctrl was not finite.

        Call it after stepping; the plugin freezes a muscle at its first invalid state, so
        nothing non-finite reaches MuJoCo meanwhile.
        """
        bad = [st for st in (self.status(data, n) for n in self.names) if not st.ok]
        if not bad:
            # a non-finite ctrl (MuJoCo warns, and the plugin reads sigma = 0) is the caller's error
            for name in self.names:
                st = self.status(data, name)
                if st.bad_ctrl:
                    reason = (
                        f"its ctrl was not finite in {st.bad_ctrl} evaluations since the last reset (read as "
                        "sigma = 0): expected a stimulation in [0, 1]"
                    )
                    raise HillStateError(name, float(data.time), reason, {}, hint)
            return
        first = min(range(len(bad)), key=lambda k: bad[k].time)
        names = [n for n in self.names if not self.status(data, n).ok]
        st = bad[first]
        raise HillStateError(names[first], st.time, st.reason, st.state, hint)

    def reset_status(self, data: mujoco.MjData) -> None:
        """Clear the recorded invalid states and counters in ``data`` (``mj_resetData`` does too)."""
        for adr in self.status_adr:
            data.plugin_state[int(adr) : int(adr) + len(P.STATUS_FIELDS)] = 0.0

    def counters(self, data: mujoco.MjData, name: str | None = None) -> dict[str, int]:
        """Evaluations of the muscle so far in ``data``: total, eccentric branch, negative
        discriminant, slack tendon, collapsed CE."""
        st = self.status(data, name)
        return {"evaluations": st.evaluations, "eccentric": st.eccentric, "no_real_root": st.no_real_root,
                "slack": st.slack, "collapsed": st.collapsed}  # fmt: skip
