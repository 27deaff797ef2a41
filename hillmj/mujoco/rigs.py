"""MuJoCo rigs of the thesis' four experiments, with explicit apparatus properties.

A rig is the compiled model of one MJCF file in :mod:`hillmj.models` for one apparatus
setting and its muscles, its ``MjData`` and its :class:`~hillmj.mujoco.HillMuscles`, plus named accessors
(MTC length and velocity, CE length, activation, the force at the transducer). What an
experiment does with it (initial length, clamp, load, release) is the job of
:func:`hillmj.mujoco.run`, which takes the hillmj protocol objects.

====================  ==================  ==============================================
rig                   MJCF                protocols
====================  ==================  ==============================================
:class:`IsometricRig`   ``isometric.xml``   :class:`hillmj.Isometric`
:class:`LeverRig`       ``lever.xml``       :class:`hillmj.Isotonic`
:class:`PulleyRig`      ``pulley.xml``      :class:`hillmj.QuickRelease`, :class:`hillmj.Concentric`
:class:`AntagonistRig`  ``antagonist.xml``  :class:`hillmj.mujoco.CoContraction`
====================  ==================  ==============================================

Each rig has an apparatus dataclass whose :meth:`ideal` setting reproduces the reference
model (rigid transducer, massless-like lever, inextensible rope, frictionless pulley) and a
:meth:`realistic` one that shows apparatus effects. The apparatus and the muscles'
parameters (the ``hillmj.muscle`` plugin's config) are written into the MJCF with
:class:`mujoco.MjSpec` before compiling, so all derived model constants stay consistent and
the compiled model (``rig.spec.to_xml()``) is the whole experiment.

Geometry convention of the single-muscle rigs: the MTC runs along +x from the origin clamp
to the free end (transducer, lever or hook), whose slide joint starts at x = 0; the origin
clamp is placed at x = -l_MTC0 per experiment, so l_MTC = l_MTC0 + x.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import ClassVar

import mujoco
import numpy as np

from .. import models
from ..params import Muscle
from ..validation import nonnegative, positive
from .actuator import HillDeclarationError, HillMuscles, MuscleState, configure, hill_actuators

__all__ = [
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
    "make_rig",
    "apparatus_for",
    "INTEGRATORS",
]

INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}


def _linear(value: float) -> list[float]:
    # MjSpec stiffness/damping are polynomial coefficients (linear, quadratic, cubic)
    return [float(value), 0.0, 0.0]


# ------------------------------------------------------------------------------------------
# apparatus settings


@dataclass(frozen=True)
class IsometricApparatus:
    """Force transducer of the isometric rig.

    Attributes:
        transducer_stiffness: spring constant of the transducer [N/m]; None for a rigid
            transducer (its joint locked by the equality ``transducer_lock``).
        transducer_damping: its viscous damping [N s/m].
        transducer_mass: moving mass of the transducer [kg].
    """

    transducer_stiffness: float | None = None
    transducer_damping: float = 0.0
    transducer_mass: float = 0.01

    def __post_init__(self) -> None:
        o = "IsometricApparatus"
        if self.transducer_stiffness is not None:
            positive(o, "transducer_stiffness", self.transducer_stiffness, "N/m (or None for rigid)")
        nonnegative(o, "transducer_damping", self.transducer_damping, "N s/m")
        positive(o, "transducer_mass", self.transducer_mass, "kg")

    @classmethod
    def ideal(cls) -> IsometricApparatus:
        """Rigid transducer: l_MTC exactly constant."""
        return cls()

    @classmethod
    def realistic(cls) -> IsometricApparatus:
        """A 50 kN/m transducer (0.6 mm at 30 N) with light damping (resonance ≈ 360 Hz)."""
        return cls(transducer_stiffness=5e4, transducer_damping=2.0, transducer_mass=0.01)

    def apply(self, spec: mujoco.MjSpec) -> None:
        joint = spec.joint("transducer")
        joint.stiffness = _linear(0.0 if self.transducer_stiffness is None else self.transducer_stiffness)
        joint.damping = _linear(self.transducer_damping)
        spec.geom("transducer").mass = float(self.transducer_mass)
        spec.equality("transducer_lock").active = self.transducer_stiffness is None


@dataclass(frozen=True)
class LeverApparatus:
    """Servo lever of the isotonic rig.

    Attributes:
        lever_mass: effective mass of the lever at the MTC attachment, I_lever/r_lever² [kg].
        friction: Coulomb friction force of the lever bearing/guide [N].
        servo_gain: velocity-servo gain kv of the lengthening ramp [N s/m].
        position_time_constant: time constant of the position loop the rig closes around the
            velocity servo during the ramp [s]; None: twice the timestep.
    """

    lever_mass: float = 0.005
    friction: float = 0.0
    servo_gain: float = 1e6
    position_time_constant: float | None = None

    def __post_init__(self) -> None:
        o = "LeverApparatus"
        positive(o, "lever_mass", self.lever_mass, "kg")
        nonnegative(o, "friction", self.friction, "N")
        positive(o, "servo_gain", self.servo_gain, "N s/m")
        if self.position_time_constant is not None:
            positive(o, "position_time_constant", self.position_time_constant, "s")

    @classmethod
    def ideal(cls) -> LeverApparatus:
        """5 g lever, no friction, stiff servo: the reference model's massless lever."""
        return cls()

    @classmethod
    def realistic(cls) -> LeverApparatus:
        """A 50 g lever with 0.05 N friction and a 200 N s/m servo with a 5 ms position loop."""
        return cls(lever_mass=0.05, friction=0.05, servo_gain=200.0, position_time_constant=5e-3)

    def apply(self, spec: mujoco.MjSpec) -> None:
        spec.geom("lever").mass = float(self.lever_mass)
        spec.joint("lever").frictionloss = float(self.friction)
        servo = spec.actuator("servo")
        gain, bias = list(servo.gainprm), list(servo.biasprm)
        gain[0], bias[2] = float(self.servo_gain), -float(self.servo_gain)
        servo.gainprm, servo.biasprm = gain, bias


@dataclass(frozen=True)
class PulleyApparatus:
    """Rope, pulley and guides of the quick-release/concentric rig.

    Attributes:
        rope_stiffness: rope spring constant [N/m]; None for an inextensible rope (the
            equality ``rope_rigid``). A finite rope goes slack below its rest length.
        rope_damping: rope damping [N s/m].
        pulley_inertia: moment of inertia of the pulley [kg m²] (rope without slip).
        pulley_radius: pulley radius [m] (rope geometry; converts inertia and axle friction).
        axle_friction: friction torque of the pulley axle [N m].
        guide_friction: Coulomb friction of the mass on its guide [N].
        hook_mass: mass of the hook at the MTC end [kg].
    """

    rope_stiffness: float | None = None
    rope_damping: float = 0.0
    pulley_inertia: float = 0.0
    pulley_radius: float = 0.008
    axle_friction: float = 0.0
    guide_friction: float = 0.0
    hook_mass: float = 0.0001

    def __post_init__(self) -> None:
        o = "PulleyApparatus"
        if self.rope_stiffness is not None:
            positive(o, "rope_stiffness", self.rope_stiffness, "N/m (or None for inextensible)")
        nonnegative(o, "rope_damping", self.rope_damping, "N s/m")
        nonnegative(o, "pulley_inertia", self.pulley_inertia, "kg m^2")
        positive(o, "pulley_radius", self.pulley_radius, "m")
        nonnegative(o, "axle_friction", self.axle_friction, "N m")
        nonnegative(o, "guide_friction", self.guide_friction, "N")
        positive(o, "hook_mass", self.hook_mass, "kg")

    @classmethod
    def ideal(cls) -> PulleyApparatus:
        """Inextensible rope, massless frictionless pulley, 0.1 g hook."""
        return cls()

    @classmethod
    def realistic(cls) -> PulleyApparatus:
        """A 20 kN/m rope, a 2 g·cm² pulley with axle friction, guide friction, a 5 g hook."""
        return cls(
            rope_stiffness=2e4,
            rope_damping=2.0,
            pulley_inertia=2e-7,
            axle_friction=2e-4,
            guide_friction=0.02,
            hook_mass=0.005,
        )

    def apply(self, spec: mujoco.MjSpec) -> None:
        r = float(self.pulley_radius)
        pulley = spec.geom("pulley")
        pulley.size = [r, pulley.size[1], pulley.size[2]]
        # keep the top of the pulley tangent to the rope at z = 0 and the rope vertical at
        # the mass, which hangs at x = x_pulley + r
        x_p = pulley.pos[0]
        pulley.pos = [x_p, 0.0, -r]
        mass_body = spec.body("mass")
        mass_body.pos = [x_p + r, 0.0, mass_body.pos[2]]
        spec.geom("table").pos = [x_p + r, 0.0, spec.geom("table").pos[2]]
        spec.geom("mass_guide").pos = [x_p + r, 0.012, spec.geom("mass_guide").pos[2]]
        spec.site("pulley_side").pos = [x_p + r + 0.007, 0.0, 0.006]
        rope = spec.tendon("rope")
        spec.equality("rope_rigid").active = self.rope_stiffness is None
        rope.stiffness = _linear(0.0 if self.rope_stiffness is None else self.rope_stiffness)
        rope.damping = _linear(self.rope_damping)
        spec.geom("hook").mass = float(self.hook_mass)
        mass_joint = spec.joint("mass")
        # a rope that does not slip moves the pulley rim with the mass: inertia I/r² and
        # axle friction tau/r act on the mass's motion
        mass_joint.armature = float(self.pulley_inertia) / r**2
        mass_joint.frictionloss = float(self.guide_friction) + float(self.axle_friction) / r


@dataclass(frozen=True)
class ArmApparatus:
    """Forearm of the antagonist rig.

    Attributes:
        segment_mass: forearm (and hand) mass [kg].
        segment_length: forearm length [m] (centre of mass at half of it).
        joint_damping: viscous damping of the elbow [N m s].
    """

    segment_mass: float = 1.5
    segment_length: float = 0.3
    joint_damping: float = 0.05

    def __post_init__(self) -> None:
        o = "ArmApparatus"
        positive(o, "segment_mass", self.segment_mass, "kg")
        positive(o, "segment_length", self.segment_length, "m")
        nonnegative(o, "joint_damping", self.joint_damping, "N m s")

    @classmethod
    def ideal(cls) -> ArmApparatus:
        return cls()

    @classmethod
    def realistic(cls) -> ArmApparatus:
        return cls(joint_damping=0.2)

    def apply(self, spec: mujoco.MjSpec) -> None:
        g = spec.geom("forearm")
        g.mass = float(self.segment_mass)
        g.fromto = [0.0, 0.0, 0.0, float(self.segment_length), 0.0, 0.0]
        spec.joint("elbow").damping = _linear(self.joint_damping)


# ------------------------------------------------------------------------------------------
# rigs


class Rig:
    """A compiled MJCF rig with Hill muscles.

    Args:
        muscle: replaces the MJCF's muscle(s): one :class:`hillmj.Muscle` for every Hill
            muscle of the rig, or a mapping by actuator name. Default: what the MJCF's plugin
            config says.
        apparatus: the rig's apparatus setting (default: its ``ideal()``).
        timestep: MuJoCo timestep [s] (default: the MJCF's).
        integrator: ``"euler"``, ``"rk4"``, ``"implicit"`` or ``"implicitfast"`` (default:
            the MJCF's).
        overrides: flat parameter overrides per muscle name.

    Attributes:
        model, data: the MuJoCo model and data.
        spec: the :class:`mujoco.MjSpec` the model was compiled from (apparatus applied).
        hill: the rig's :class:`~hillmj.mujoco.HillMuscles`.
        apparatus: the apparatus setting.
    """

    xml: ClassVar[str] = ""
    apparatus_type: ClassVar[type] = IsometricApparatus
    end_joint: ClassVar[str | None] = None  # slide joint of the MTC's free end
    origin_body: ClassVar[str | None] = "origin_clamp"
    name: ClassVar[str] = ""

    def __init__(
        self,
        muscle: Muscle | Mapping[str, Muscle] | None = None,
        apparatus=None,
        *,
        timestep: float | None = None,
        integrator: str | None = None,
        overrides: Mapping[str, Mapping[str, float]] | None = None,
    ):
        self.apparatus = apparatus if apparatus is not None else self.apparatus_type.ideal()
        if not isinstance(self.apparatus, self.apparatus_type):
            raise ValueError(
                f"{type(self).__name__}: apparatus {self.apparatus!r} is invalid: expected a "
                f"{self.apparatus_type.__name__}"
            )
        spec = mujoco.MjSpec.from_file(str(models.path(self.xml)))
        self.apparatus.apply(spec)
        if timestep is not None:
            positive(type(self).__name__, "timestep", timestep, "s")
            spec.option.timestep = float(timestep)
        if integrator is not None:
            if integrator not in INTEGRATORS:
                raise ValueError(f"integrator {integrator!r} is invalid: expected one of {', '.join(INTEGRATORS)}")
            spec.option.integrator = INTEGRATORS[integrator]
        declared = hill_actuators(spec)
        if muscle is None:
            chosen: dict[str, Muscle] = {}
        elif isinstance(muscle, Muscle):
            chosen = dict.fromkeys(declared, muscle)
        else:
            chosen = dict(muscle)
        if overrides:
            missing = [n for n in overrides if n not in chosen]
            if missing:  # the MJCF's own muscles, as the plugin reads them
                as_written = HillMuscles(spec.copy().compile())
                chosen.update({n: as_written.muscle(n) for n in missing if n in as_written.names})
            for name, values in overrides.items():
                if name not in chosen:
                    raise HillDeclarationError(
                        f"overrides names {name!r}, which is not a Hill muscle of the {self.name} rig "
                        f"(muscles: {', '.join(declared)})"
                    )
                try:
                    chosen[name] = chosen[name].with_parameters(**dict(values))
                except (ValueError, KeyError) as exc:
                    msg = exc.args[0] if exc.args else str(exc)
                    raise HillDeclarationError(f"Hill muscle {name!r}: {msg}") from None
        configure(spec, chosen)
        self.spec = spec
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.hill = HillMuscles(self.model, muscles=chosen)
        self._end_dof = None
        self._end_actuators: list[int] = []
        if self.end_joint is not None:
            j = self.model.joint(self.end_joint).id
            self._end_dof = int(self.model.jnt_dofadr[j])
            self._end_actuators = [
                k
                for k in range(self.model.nu)
                if self.model.actuator_trntype[k] == mujoco.mjtTrn.mjTRN_JOINT and self.model.actuator_trnid[k, 0] == j
            ]

    # -- properties --------------------------------------------------------------------------

    @property
    def muscle_names(self) -> tuple[str, ...]:
        return self.hill.names

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)

    @property
    def integrator(self) -> str:
        code = int(self.model.opt.integrator)
        return next(k for k, v in INTEGRATORS.items() if int(v) == code)

    def muscle(self, name: str | None = None) -> Muscle:
        """Parameters of a Hill muscle (default: the first)."""
        return self.hill.muscle(name)

    # -- accessors ---------------------------------------------------------------------------

    def muscle_state(self, name: str | None = None) -> MuscleState:
        """State of a Hill muscle as of the last forward pass."""
        return self.hill.state(self.data, name)

    def mtc_length(self, name: str | None = None) -> float:
        """l_MTC [m]: the MTC tendon's length."""
        return self.muscle_state(name).l_mtc

    def mtc_velocity(self, name: str | None = None) -> float:
        """v_MTC = dl_MTC/dt [m/s]."""
        return self.muscle_state(name).v_mtc

    def ce_length(self, name: str | None = None) -> float:
        """l_CE [m] (the actuator's second state)."""
        return self.muscle_state(name).l_ce

    def activation(self, name: str | None = None) -> float:
        """Activity q [-]."""
        return self.muscle_state(name).q

    def activation_state(self, name: str | None = None) -> float:
        """The integrated activation variable (the actuator's first state) [-]."""
        return self.muscle_state(name).activation_state

    def stimulation(self, name: str | None = None) -> float:
        """σ, the actuator's ctrl clamped to [0, 1] [-]."""
        return self.muscle_state(name).sigma

    def set_stimulation(self, sigma: float, name: str | None = None) -> None:
        """Set σ of a Hill muscle (default: the first)."""
        self.data.ctrl[self.hill.ctrl_adr[self.hill.index(name)]] = float(sigma)

    def mtc_force(self, name: str | None = None) -> float:
        """F_MTC [N] at the current state (what the actuator applies, with the sign of a pull)."""
        return float(self.hill.forces(self.data, name).F_MTC)

    def transducer_force(self) -> float:
        """Force the apparatus exerts on the MTC's free end along the MTC [N] (positive: tension).

        The sum of the constraint (clamp, stop, lock, rope), passive (spring, damper) and
        apparatus-actuator forces on the free end's slide joint, as of the last forward pass;
        it differs from F_MTC by the inertia force of the end's mass.
        """
        if self._end_dof is None:
            raise AttributeError(f"{type(self).__name__} has no single force transducer")
        j = self._end_dof
        d = self.data
        f = float(d.qfrc_constraint[j] + d.qfrc_passive[j])
        for k in self._end_actuators:
            f += float(d.actuator_force[k] * self.model.actuator_gear[k, 0])
        return f

    # -- set-up helpers ------------------------------------------------------------------------

    def place_origin(self, l_mtc0: float, x_end: float = 0.0) -> None:
        """Put the origin clamp at x = x_end - l_mtc0, so that l_MTC = l_mtc0 with the free end at x_end."""
        if not (np.isfinite(l_mtc0) and l_mtc0 > 0):
            raise ValueError(f"l_mtc0 = {l_mtc0!r} is invalid: expected a positive MTC length in m")
        b = self.model.body(self.origin_body).id
        self.model.body_pos[b] = [x_end - l_mtc0, 0.0, 0.0]

    def reset(self) -> None:
        """Reset the data to the model's initial state (qpos0, zero velocities and controls).

        The plugin's status and counters are cleared with it, and l_CE = 0 makes each muscle
        start from its rest state at the first step unless a task sets another state.
        """
        mujoco.mj_resetData(self.model, self.data)

    def forward(self) -> None:
        """MuJoCo's forward pass."""
        mujoco.mj_forward(self.model, self.data)

    def check(self, hint: str = "") -> None:
        """Raise :class:`~hillmj.mujoco.HillStateError` if a muscle met an invalid state."""
        self.hill.check(self.data, hint)

    def extra(self) -> dict[str, float]:
        """Rig-specific readings recorded with each sample (name -> value)."""
        out = {}
        if self._end_dof is not None:
            out["transducer_force_N"] = self.transducer_force()
            out["end_position_m"] = float(self.data.qpos[self.model.jnt_qposadr[self.model.joint(self.end_joint).id]])
        return out


class IsometricRig(Rig):
    """Clamped isometric contraction: origin clamp, MTC, force transducer (``isometric.xml``)."""

    xml = "isometric.xml"
    apparatus_type = IsometricApparatus
    end_joint = "transducer"
    name = "isometric"


class LeverRig(Rig):
    """Isotonic contraction against a servo lever with a stop (``lever.xml``)."""

    xml = "lever.xml"
    apparatus_type = LeverApparatus
    end_joint = "lever"
    name = "lever"

    SERVO_GROUP = 3
    LOAD_GROUP = 2

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        m = self.model
        self.lever_joint = m.joint("lever").id
        self.lever_qpos = int(m.jnt_qposadr[self.lever_joint])
        self.lever_dof = int(m.jnt_dofadr[self.lever_joint])
        self.load_actuator = m.actuator("load").id
        self.servo_actuator = m.actuator("servo").id

    def set_load(self, force: float) -> None:
        """The load motor's force F_ext [N] (pulls towards lengthening the MTC)."""
        self.data.ctrl[self.load_actuator] = float(force)

    def set_servo(self, enabled: bool, velocity: float = 0.0) -> None:
        """Enable the velocity servo with target ``velocity`` [m/s] (disabling the load motor), or disable it."""
        bit_servo, bit_load = 1 << self.SERVO_GROUP, 1 << self.LOAD_GROUP
        if enabled:
            self.model.opt.disableactuator = (int(self.model.opt.disableactuator) & ~bit_servo) | bit_load
        else:
            self.model.opt.disableactuator = (int(self.model.opt.disableactuator) | bit_servo) & ~bit_load
        self.data.ctrl[self.servo_actuator] = float(velocity)

    def set_stop(self, travel: float) -> None:
        """Stop at x = 0 and a travel of ``travel`` [m] towards shortening."""
        self.model.jnt_range[self.lever_joint] = [-abs(float(travel)), 0.0]

    def transducer_force(self) -> float:
        """Tension the lever's force transducer reads at the MTC attachment [N] (= F_MTC).

        A lever measures the force in its arm, where the MTC is attached, so the reading is
        the MTC's tension. (The servo's force is not a good proxy here: with implicit
        integration MuJoCo reports its force before the velocity update, which is huge for
        one step when the stiff servo starts the ramp.)
        """
        return -float(self.data.actuator_force[self.hill.actuator_ids[0]])

    def lever_position(self) -> float:
        """x of the lever [m] (0 at the stop; l_MTC = l_MTC0 + x)."""
        return float(self.data.qpos[self.lever_qpos])

    def on_stop(self) -> bool:
        """Whether the stop is engaged (its limit constraint carries force)."""
        d = self.data
        for k in range(d.nefc):
            if d.efc_type[k] == mujoco.mjtConstraint.mjCNSTR_LIMIT_JOINT and d.efc_id[k] == self.lever_joint:
                return bool(d.efc_force[k] > 0.0)
        return False


class PulleyRig(Rig):
    """Pulley, rope and mass with a clamp and a table (``pulley.xml``)."""

    xml = "pulley.xml"
    apparatus_type = PulleyApparatus
    end_joint = "hook"
    name = "pulley"

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        m = self.model
        self.clamp = m.equality("clamp").id
        self.mass_body = m.body("mass").id
        self.mass_geom = m.geom("mass").id
        self.table_geom = m.geom("table").id
        self.mass_qpos = int(m.jnt_qposadr[m.joint("mass").id])
        self.mass_dof = int(m.jnt_dofadr[m.joint("mass").id])
        self.rope = m.tendon("rope").id
        self._table_contype = (int(m.geom_contype[self.table_geom]), int(m.geom_conaffinity[self.table_geom]))
        self._table_alpha = float(m.geom_rgba[self.table_geom, 3])
        self._mass_inertia = m.body_inertia[self.mass_body] / max(m.body_mass[self.mass_body], 1e-12)

    def set_mass(self, mass: float) -> None:
        """Set the hanging mass [kg] and update MuJoCo's derived constants."""
        positive("PulleyRig", "mass", mass, "kg")
        m = self.model
        m.body_mass[self.mass_body] = float(mass)
        m.body_inertia[self.mass_body] = self._mass_inertia * float(mass)

    def set_table(self, present: bool) -> None:
        """Enable or disable the table contact (a disabled table is drawn translucent)."""
        ct, ca = self._table_contype if present else (0, 0)
        self.model.geom_contype[self.table_geom] = ct
        self.model.geom_conaffinity[self.table_geom] = ca
        self.model.geom_rgba[self.table_geom, 3] = self._table_alpha if present else 0.15

    def set_clamp(self, closed: bool) -> None:
        """Close or open the clamp on the hook."""
        self.data.eq_active[self.clamp] = bool(closed)

    def finish_setup(self) -> None:
        """Recompute MuJoCo's constants after changing mass or geometry (``mj_setConst``).

        Also makes a finite rope slack below, and a spring above, its length at the start
        configuration (a dead band from 0 to that length).
        """
        mujoco.mj_setConst(self.model, self.data)
        rest = float(self.model.tendon_length0[self.rope])
        self.model.tendon_lengthspring[self.rope] = [0.0, rest]

    @property
    def rope_stiffness(self) -> float | None:
        """The rope's spring constant [N/m], None for an inextensible rope."""
        return self.apparatus.rope_stiffness

    def mass_height(self) -> float:
        """z of the mass relative to its start [m]."""
        return float(self.data.qpos[self.mass_qpos])

    def on_table(self) -> bool:
        """Whether the mass is in contact with the table."""
        d = self.data
        for k in range(d.ncon):
            g = (int(d.contact.geom1[k]), int(d.contact.geom2[k]))
            if self.mass_geom in g and self.table_geom in g:
                return True
        return False

    def extra(self) -> dict[str, float]:
        out = super().extra()
        out["mass_height_m"] = self.mass_height()
        out["mass_velocity_m_per_s"] = float(self.data.qvel[self.mass_dof])
        return out


class AntagonistRig(Rig):
    """Flexor and extensor on an elbow-like hinge with a forearm mass (``antagonist.xml``)."""

    xml = "antagonist.xml"
    apparatus_type = ArmApparatus
    end_joint = None
    origin_body = None
    name = "antagonist"

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        j = self.model.joint("elbow").id
        self.elbow_qpos = int(self.model.jnt_qposadr[j])
        self.elbow_dof = int(self.model.jnt_dofadr[j])

    def elbow_angle(self) -> float:
        """Elbow angle [rad] (0: forearm horizontal; positive: flexion)."""
        return float(self.data.qpos[self.elbow_qpos])

    def set_elbow_angle(self, angle: float) -> None:
        self.data.qpos[self.elbow_qpos] = float(angle)
        self.data.qvel[self.elbow_dof] = 0.0

    def extra(self) -> dict[str, float]:
        return {
            "elbow_angle_rad": self.elbow_angle(),
            "elbow_velocity_rad_per_s": float(self.data.qvel[self.elbow_dof]),
        }


RIGS: dict[str, type[Rig]] = {
    "isometric": IsometricRig,
    "lever": LeverRig,
    "pulley": PulleyRig,
    "antagonist": AntagonistRig,
}


def make_rig(name: str, *args, **kwargs) -> Rig:
    """A rig by name (``isometric``, ``lever``, ``pulley``, ``antagonist``)."""
    if name not in RIGS:
        raise ValueError(f"unknown rig {name!r}: expected one of {', '.join(RIGS)}")
    return RIGS[name](*args, **kwargs)


def apparatus_for(rig: str | type[Rig], setting: str):
    """The ``ideal`` or ``realistic`` apparatus of a rig."""
    cls = RIGS[rig] if isinstance(rig, str) else rig
    if setting not in ("ideal", "realistic"):
        raise ValueError(f"apparatus setting {setting!r} is invalid: expected 'ideal' or 'realistic'")
    return getattr(cls.apparatus_type, setting)()
