"""Parameters of the four-element muscle-tendon complex (MTC) and its activation dynamics.

Every parameter lives in a frozen, slotted dataclass per model element, documented with the
thesis symbol and its unit. Variants are made with :func:`dataclasses.replace` (or
:meth:`Muscle.with_parameters` for flat names); derived quantities are properties.

The flat parameter order (:data:`MTC_PARAMETER_NAMES` followed by the activation names) is the
order of the thesis' Chapter 5 sensitivity tables (groups SEE, PEE, isom, Hill, damping,
eccentric, activation). It is the single fixed order used by :meth:`Muscle.to_array`,
:meth:`Muscle.from_array`, the compiled kernels, sensitivity analysis, estimation and sampling.

Units are SI throughout: m, s, N.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from .validation import check, finite, in_closed, in_open, positive

__all__ = [
    "ContractileElement",
    "ParallelElastic",
    "SerialElastic",
    "SerialDamping",
    "ZajacActivation",
    "HatzeActivation",
    "Activation",
    "Muscle",
    "MTC_PARAMETER_NAMES",
    "ZAJAC_PARAMETER_NAMES",
    "HATZE_PARAMETER_NAMES",
    "PARAMETER_GROUPS",
    "OPENSIM_NAMES",
    "fold_pennation",
]


# --------------------------------------------------------------------------------------------
# model elements


@dataclass(frozen=True, slots=True)
class ContractileElement:
    """Contractile element (CE): force-length (Eq 7.4) and force-velocity (Eq 7.5, 7.8, 7.9).

    Attributes:
        f_max: F_max, maximum isometric force [N].
        l_ce_opt: l_CE,opt, optimal CE length [m].
        delta_w_asc: ΔW_asc, width of the ascending limb of F_isom [-].
        delta_w_des: ΔW_des, width of the descending limb of F_isom [-].
        nu_asc: ν_asc, exponent of the ascending limb [-].
        nu_des: ν_des, exponent of the descending limb [-].
        a_rel0: a_rel,0, Hill constant, normalised to F_max [-].
        b_rel0: b_rel,0, Hill constant, normalised to l_CE,opt [1/s].
        f_e: F_e, eccentric force asymptote as a multiple of F_max·q·F_isom for dl_CE/dt -> +inf
            (the thesis text says "l_CE -> inf"; a typo) [-]. Must exceed 1.
        s_e: S_e, ratio of eccentric to concentric slope of F_CE(v) at dl_CE/dt = 0 (the thesis
            text says "at l_CE = l_CE,opt"; a typo) [-].
        eccentric: if False the concentric hyperbola is used for all velocities (Model 1 of
            thesis Ch 4, Günther et al. 2007).
    """

    f_max: float = 30.0
    l_ce_opt: float = 0.015
    delta_w_asc: float = 0.57
    delta_w_des: float = 0.14
    nu_asc: float = 4.0
    nu_des: float = 3.0
    a_rel0: float = 0.1
    b_rel0: float = 1.0
    f_e: float = 1.8
    s_e: float = 2.0
    eccentric: bool = True

    def __post_init__(self) -> None:
        o = "ContractileElement"
        positive(o, "f_max", self.f_max, "maximum isometric force, N")
        positive(o, "l_ce_opt", self.l_ce_opt, "optimal CE length, m")
        positive(o, "delta_w_asc", self.delta_w_asc, "ascending width, -")
        positive(o, "delta_w_des", self.delta_w_des, "descending width, -")
        positive(o, "nu_asc", self.nu_asc, "ascending exponent, -")
        positive(o, "nu_des", self.nu_des, "descending exponent, -")
        positive(o, "a_rel0", self.a_rel0, "Hill constant a_rel,0, -")
        positive(o, "b_rel0", self.b_rel0, "Hill constant b_rel,0, 1/s")
        positive(o, "s_e", self.s_e, "eccentric slope ratio, -")
        v = finite(o, "f_e", self.f_e)
        check(o, "f_e", self.f_e, v > 1.0, "a value > 1 (eccentric force asymptote F_e, -)")
        if not isinstance(self.eccentric, bool):
            raise ValueError(f"{o}.eccentric = {self.eccentric!r} is invalid: expected True or False")


@dataclass(frozen=True, slots=True)
class ParallelElastic:
    """Parallel elastic element (PEE), Eq 7.10.

    F_PEE = F_max·ℱ_PEE·((l_CE - l_PEE,0)/(l_CE,opt(1+ΔW_des) - l_PEE,0))^ν_PEE for
    l_CE >= l_PEE,0 = ℒ_PEE,0·l_CE,opt, else 0.

    Attributes:
        l_pee0_rel: ℒ_PEE,0, PEE slack length relative to l_CE,opt [-].
        f_pee: ℱ_PEE, PEE force at l_CE = l_CE,opt(1+ΔW_des) relative to F_max [-].
        nu_pee: ν_PEE, PEE exponent [-].
    """

    l_pee0_rel: float = 0.9
    f_pee: float = 1.0
    nu_pee: float = 2.5

    def __post_init__(self) -> None:
        o = "ParallelElastic"
        positive(o, "l_pee0_rel", self.l_pee0_rel, "PEE slack length / l_CE,opt, -")
        positive(o, "f_pee", self.f_pee, "PEE force scale, -")
        positive(o, "nu_pee", self.nu_pee, "PEE exponent, -")


@dataclass(frozen=True, slots=True)
class SerialElastic:
    """Serial elastic element (SEE, tendon), Eq 7.11 with argument l_SEE = l_MTC - l_CE.

    Non-linear (exponent ν_SEE = ΔU_SEE,nll/ΔU_SEE,l) from l_SEE,0 up to
    l_SEE,nll = (1+ΔU_SEE,nll)·l_SEE,0, linear beyond; C1 at l_SEE,nll.

    Attributes:
        l_see0: l_SEE,0, SEE slack length [m].
        delta_u_nll: ΔU_SEE,nll, relative stretch at the non-linear/linear transition [-].
        delta_u_l: ΔU_SEE,l, relative stretch of the linear part per ΔF_SEE,0 [-].
        delta_f_see0: ΔF_SEE,0, force at the transition [N].
    """

    l_see0: float = 0.045
    delta_u_nll: float = 0.1825
    delta_u_l: float = 0.073
    delta_f_see0: float = 60.0

    def __post_init__(self) -> None:
        o = "SerialElastic"
        positive(o, "l_see0", self.l_see0, "SEE slack length, m")
        positive(o, "delta_u_nll", self.delta_u_nll, "relative toe-zone stretch, -")
        positive(o, "delta_u_l", self.delta_u_l, "relative linear stretch, -")
        positive(o, "delta_f_see0", self.delta_f_see0, "SEE transition force, N")

    @property
    def l_see_nll(self) -> float:
        """l_SEE,nll = (1+ΔU_SEE,nll)·l_SEE,0, start of the linear SEE regime [m]."""
        return (1.0 + self.delta_u_nll) * self.l_see0

    @property
    def linear_stiffness(self) -> float:
        """k_SEE,l = ΔF_SEE,0/(ΔU_SEE,l·l_SEE,0), the stiffness of the linear part, the SEE's largest [N/m]."""
        return self.delta_f_see0 / (self.delta_u_l * self.l_see0)

    @property
    def nu_see(self) -> float:
        """ν_SEE = ΔU_SEE,nll/ΔU_SEE,l, exponent of the non-linear SEE regime [-]."""
        return self.delta_u_nll / self.delta_u_l

    def strain_at(self, force: float) -> float:
        """The SEE strain (l_SEE - l_SEE,0)/l_SEE,0 at which it carries ``force`` [N] (Eq 7.11 inverted) [-]."""
        if force >= self.delta_f_see0:
            return self.delta_u_nll + (force / self.delta_f_see0 - 1.0) * self.delta_u_l
        return self.delta_u_nll * (force / self.delta_f_see0) ** (self.delta_u_l / self.delta_u_nll)


@dataclass(frozen=True, slots=True)
class SerialDamping:
    """Serial damping element (SDE), Eq 7.12 with the prefactor d_SE,max (corrected).

    F_SDE = d_SE,max·((1-R_SE)·(F_CE+F_PEE)/F_max + R_SE)·(dl_MTC/dt - dl_CE/dt), with
    d_SE,max = D_SE·F_max·a_rel,0/(l_CE,opt·b_rel,0).

    Attributes:
        d_se: D_SE, damping scale [-].
        r_se: R_SE, relative damping at F_MTC = 0 [-].
    """

    d_se: float = 0.3
    r_se: float = 0.01

    def __post_init__(self) -> None:
        o = "SerialDamping"
        in_closed(o, "d_se", self.d_se, 0.0, math.inf, "damping scale D_SE >= 0, -")
        in_closed(o, "r_se", self.r_se, 0.0, 1.0, "relative rest damping R_SE, -")


@dataclass(frozen=True, slots=True)
class ZajacActivation:
    """Zajac activation dynamics with basic activity q0 (Eq 2.2 = Eq 3.1).

    dq/dt = [σ(1-q0) - σ(1-β)(q-q0) - β(q-q0)] / (τ(1-q0)).  (Eq 7.6 drops the (1-q0)
    normalisation: a typo.)

    Attributes:
        tau: τ, activation time constant [s].
        beta: β = τ/τ_deact, activation-deactivation ratio [-].
        q0: q_0, basic activity at zero stimulation [-].
    """

    tau: float = 1.0 / 40.0
    beta: float = 0.8
    q0: float = 0.005

    kind = "zajac"

    def __post_init__(self) -> None:
        o = "ZajacActivation"
        positive(o, "tau", self.tau, "activation time constant, s")
        in_closed(o, "beta", self.beta, 0.0, 1.0, "activation-deactivation ratio")
        check(o, "beta", self.beta, self.beta > 0.0, "a value in (0, 1] (activation-deactivation ratio)")
        in_open(o, "q0", self.q0, 0.0, 1.0, "basic activity")


@dataclass(frozen=True, slots=True)
class HatzeActivation:
    """Hatze activation dynamics (Eq 3.2-3.5; thesis Eq 2.5/7.7).

    Compact form (``form="compact"``, the thesis' model, state q):
        dq/dt = νm/(1-q0)·[σρ(l_rel)(1-q)^(1+1/ν)(q-q0)^(1-1/ν) - (1-q)(q-q0)].
    Algebraic form (``form="gamma"``, Hatze's original, state γ):
        dγ/dt = m(σ-γ),  q = (q0 + (ργ)^ν)/(1 + (ργ)^ν).
    Both with ρ(l_rel) = ρ_c·l_rel(ℓ_ρ-1)/(ℓ_ρ-l_rel), l_rel = l_CE/l_CE,opt, so ρ(1) = ρ_c.
    The forms coincide at constant l_CE; the compact one neglects dρ/dt.

    q = q0 is a semi-stable, non-Lipschitz equilibrium of the compact form: started exactly
    there, a literal integration of Eq 3.5 never rises (thesis Remark 2.2.2). hillmj integrates
    the compact form in u = (q-q0)^(1/ν), where it is Lipschitz: the same solutions for
    q > q0, and from q = q0 the rising one (q - q0 ∝ t^ν) instead of the frozen one.

    Attributes:
        m: m, activation frequency constant [1/s].
        nu: ν, Hatze exponent [-].
        rho_c: ρ_c = c·ρ_0, scaled maximal Ca2+ concentration [-].
        l_rho: ℓ_ρ, pole of the length dependency ρ(l_rel) [-]; must exceed 1.
        q0: q_0, basic activity [-].
        form: "compact" (Eq 3.5) or "gamma" (Eq 3.2-3.4).
    """

    m: float = 15.0
    nu: float = 3.0
    rho_c: float = 7.24
    l_rho: float = 2.9
    q0: float = 0.005
    form: Literal["compact", "gamma"] = "compact"

    kind = "hatze"

    def __post_init__(self) -> None:
        o = "HatzeActivation"
        positive(o, "m", self.m, "activation frequency constant, 1/s")
        positive(o, "nu", self.nu, "Hatze exponent")
        positive(o, "rho_c", self.rho_c, "scaled Ca2+ concentration")
        v = finite(o, "l_rho", self.l_rho)
        check(o, "l_rho", self.l_rho, v > 1.0, "a value > 1 (pole of rho(l_rel) above l_CE,opt)")
        in_open(o, "q0", self.q0, 0.0, 1.0, "basic activity")
        if self.form not in ("compact", "gamma"):
            raise ValueError(
                f"{o}.form = {self.form!r} is invalid: expected 'compact' (Eq 3.5) or 'gamma' (Eq 3.2-3.4)"
            )


Activation = ZajacActivation | HatzeActivation

MTC_PARAMETER_NAMES: tuple[str, ...] = (
    # SEE
    "l_see0",
    "delta_u_nll",
    "delta_f_see0",
    "delta_u_l",
    # PEE
    "f_pee",
    "l_pee0_rel",
    "nu_pee",
    # isometric force-length
    "delta_w_asc",
    "delta_w_des",
    "nu_asc",
    "nu_des",
    "f_max",
    "l_ce_opt",
    # Hill
    "a_rel0",
    "b_rel0",
    # damping
    "d_se",
    "r_se",
    # eccentric
    "s_e",
    "f_e",
)
"""The 19 continuous MTC parameters in the order of the thesis' Tables 5.2-5.6."""

ZAJAC_PARAMETER_NAMES: tuple[str, ...] = ("q0", "tau", "beta")
HATZE_PARAMETER_NAMES: tuple[str, ...] = ("q0", "l_rho", "rho_c", "m", "nu")

PARAMETER_GROUPS: dict[str, tuple[str, ...]] = {
    "SEE": ("l_see0", "delta_u_nll", "delta_f_see0", "delta_u_l"),
    "PEE": ("f_pee", "l_pee0_rel", "nu_pee"),
    "isom": ("delta_w_asc", "delta_w_des", "nu_asc", "nu_des", "f_max", "l_ce_opt"),
    "Hill": ("a_rel0", "b_rel0"),
    "damping": ("d_se", "r_se"),
    "eccentric": ("s_e", "f_e"),
    "Zajac": ZAJAC_PARAMETER_NAMES,
    "Hatze": HATZE_PARAMETER_NAMES,
}
"""Parameter groups of thesis Ch 5 (Λ_SEE, Λ_PEE, Λ_isom, Λ_Hill, Λ_damp, Λ_ECC, Λ_Hatze)."""

OPENSIM_NAMES: dict[str, str] = {
    "max_isometric_force": "f_max",
    "optimal_fiber_length": "l_ce_opt",
    "tendon_slack_length": "l_see0",
    "pennation_angle_at_optimal": "pennation",
}
"""OpenSim's names of the four values an .osim file gives per muscle (Millard2012/Thelen2003),
and the flat names (or ``pennation``) they stand for."""


def fold_pennation(alpha: float, f_max: float, l_ce_opt: float) -> tuple[float, float]:
    """(F_max cos α0, l_CE,opt cos α0): a pennation angle α0 [rad] at the optimum folded into the
    line of action, as a rigid-pennation model does at the optimum (the Hill model here has no
    pennation of its own).

    Raises:
        ValueError: for an angle outside [0, π/2).
    """
    if not 0.0 <= alpha < math.pi / 2:
        raise ValueError(f"pennation {alpha!r} rad is invalid: expected an angle in [0, pi/2)")
    c = math.cos(alpha)
    return f_max * c, l_ce_opt * c


_ELEMENT_OF: dict[str, str] = {
    **{n: "see" for n in PARAMETER_GROUPS["SEE"]},
    **{n: "pee" for n in PARAMETER_GROUPS["PEE"]},
    **{n: "ce" for n in PARAMETER_GROUPS["isom"] + PARAMETER_GROUPS["Hill"] + PARAMETER_GROUPS["eccentric"]},
    **{n: "sde" for n in PARAMETER_GROUPS["damping"]},
}


@dataclass(frozen=True, slots=True)
class Muscle:
    """A complete muscle-tendon complex: the four elements plus activation dynamics.

    Attributes:
        ce: contractile element.
        pee: parallel elastic element.
        see: serial elastic element.
        sde: serial damping element.
        activation: Zajac or Hatze activation dynamics.
        l_mtc_ref: ℓ_MTC,ref, reference MTC length used for relative lengths [m].
        name: preset name (informational).
        variant: activation/dynamic-parameter variant name (informational).
        tendon: ``"elastic"`` (the four-element model: the SEE of Eq 7.11 and the SDE) or
            ``"rigid"``: the SEE held at its length at F_max, :attr:`l_see_loaded`, so that
            l_CE = l_MTC - l_SEE(F_max), v_CE = v_MTC, the SDE carries no force and
            F_MTC = F_CE(l_CE, v_CE, q) + F_PEE(l_CE) (:func:`hillmj.forces.rigid_tendon_forces`;
            OpenSim's muscles offer the same switch for short tendons). It needs the eccentric
            branch, and runs in MuJoCo (``hillmj.muscle``'s config key ``tendon``) and in the force
            law; the reference model's simulations and analyses integrate the elastic tendon.
    """

    ce: ContractileElement = ContractileElement()
    pee: ParallelElastic = ParallelElastic()
    see: SerialElastic = SerialElastic()
    sde: SerialDamping = SerialDamping()
    activation: Activation = HatzeActivation()
    l_mtc_ref: float = 0.0615
    name: str = "custom"
    variant: str = ""
    tendon: Literal["elastic", "rigid"] = "elastic"

    def __post_init__(self) -> None:
        for field, cls in (
            ("ce", ContractileElement),
            ("pee", ParallelElastic),
            ("see", SerialElastic),
            ("sde", SerialDamping),
        ):
            if not isinstance(getattr(self, field), cls):
                raise ValueError(f"Muscle.{field} = {getattr(self, field)!r} is invalid: expected a {cls.__name__}")
        if not isinstance(self.activation, (ZajacActivation, HatzeActivation)):
            raise ValueError(
                f"Muscle.activation = {self.activation!r} is invalid: expected ZajacActivation or HatzeActivation"
            )
        positive("Muscle", "l_mtc_ref", self.l_mtc_ref, "reference MTC length, m")
        if self.tendon not in ("elastic", "rigid"):
            raise ValueError(f"Muscle.tendon = {self.tendon!r} is invalid: expected 'elastic' or 'rigid'")
        if self.tendon == "rigid" and not self.ce.eccentric:
            raise ValueError(
                "Muscle.tendon = 'rigid' is invalid with ContractileElement.eccentric = False: a rigid tendon gives "
                "the CE the path's velocity, which reaches the pole of the concentric hyperbola at "
                "v = b_rel l_CE,opt; use the eccentric branch"
            )
        denom = 1.0 + self.ce.delta_w_des - self.pee.l_pee0_rel
        if denom <= 0.0:
            raise ValueError(
                f"ParallelElastic.l_pee0_rel = {self.pee.l_pee0_rel!r} is invalid: expected a value below "
                f"1 + delta_w_des = {1.0 + self.ce.delta_w_des:g} (the PEE normalisation length "
                "l_CE,opt(1+ΔW_des) must exceed the PEE slack length)"
            )

    # ----------------------------------------------------------------------------------------
    # derived quantities

    @property
    def d_se_max(self) -> float:
        """d_SE,max = D_SE·F_max·a_rel,0/(l_CE,opt·b_rel,0), maximal serial damping [N s/m]."""
        ce = self.ce
        return self.sde.d_se * ce.f_max * ce.a_rel0 / (ce.l_ce_opt * ce.b_rel0)

    def ce_damping(self, q: float) -> float:
        """d_CE(q) = dF_CE/dv_CE at v_CE = 0⁻ and l_CE = l_CE,opt: F_max(q + a_rel)/(b_rel·l_CE,opt)
        with the Hill constants of activity q (Eq 7.5, 7.8, 7.9) [N s/m]. The eccentric slope at
        v = 0⁺ is S_e times this; both fall with |v_CE| and are largest at q = 1."""
        ce = self.ce
        a_rel = ce.a_rel0 * 0.25 * (1.0 + 3.0 * q)
        b_rel = ce.b_rel0 * (3.0 + 4.0 * q) / 7.0
        return ce.f_max * (q + a_rel) / (b_rel * ce.l_ce_opt)

    @property
    def l_see_loaded(self) -> float:
        """l_SEE(F_max) = l_SEE,0(1 + ε_SEE(F_max)), the SEE's length at F_SEE = F_max: the length
        a rigid tendon (:attr:`tendon`) is held at [m]."""
        return self.see.l_see0 * (1.0 + self.see.strain_at(self.ce.f_max))

    @property
    def l_pee0(self) -> float:
        """l_PEE,0 = ℒ_PEE,0·l_CE,opt, PEE slack length [m]."""
        return self.pee.l_pee0_rel * self.ce.l_ce_opt

    @property
    def activation_kind(self) -> str:
        """ "zajac" or "hatze"."""
        return self.activation.kind

    # ----------------------------------------------------------------------------------------
    # flat parameter access

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """Names of the continuous parameters in the fixed order (MTC then activation)."""
        act = ZAJAC_PARAMETER_NAMES if isinstance(self.activation, ZajacActivation) else HATZE_PARAMETER_NAMES
        return MTC_PARAMETER_NAMES + act

    def get(self, name: str) -> float:
        """Value of the continuous parameter ``name`` (see :attr:`parameter_names`)."""
        if name in _ELEMENT_OF:
            return float(getattr(getattr(self, _ELEMENT_OF[name]), name))
        if name in self.parameter_names:
            return float(getattr(self.activation, name))
        raise KeyError(self._unknown(name))

    def to_array(self) -> np.ndarray:
        """Continuous parameters as a float array in :attr:`parameter_names` order."""
        return np.array([self.get(n) for n in self.parameter_names], dtype=float)

    def from_array(self, values: np.ndarray, names: tuple[str, ...] | None = None) -> Muscle:
        """A copy with the parameters ``names`` (default: all, in order) set from ``values``."""
        names = self.parameter_names if names is None else tuple(names)
        values = np.asarray(values, dtype=float).ravel()
        if values.shape[0] != len(names):
            raise ValueError(f"from_array got {values.shape[0]} values for {len(names)} parameter names {names}")
        return self.with_parameters(**dict(zip(names, values.tolist())))

    def with_parameters(self, **values: float) -> Muscle:
        """A copy with flat-named parameters replaced, e.g. ``with_parameters(f_max=40.0)``.

        The new values are validated; ``l_mtc_ref`` is accepted too.
        """
        groups: dict[str, dict[str, float]] = {}
        top: dict[str, object] = {}
        act_names = self.parameter_names[len(MTC_PARAMETER_NAMES) :]
        for name, value in values.items():
            if name in _ELEMENT_OF:
                groups.setdefault(_ELEMENT_OF[name], {})[name] = value
            elif name in act_names:
                groups.setdefault("activation", {})[name] = value
            elif name == "l_mtc_ref":
                top[name] = value
            else:
                raise KeyError(self._unknown(name))
        for element, changes in groups.items():
            top[element] = dataclasses.replace(getattr(self, element), **changes)
        return dataclasses.replace(self, **top)

    def _unknown(self, name: str) -> str:
        return (
            f"unknown parameter name {name!r} for a muscle with {self.activation_kind} activation; "
            f"expected one of {', '.join(self.parameter_names)}"
        )
