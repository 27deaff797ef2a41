"""Named muscles and their activation / dynamic-parameter variants (MODEL.md §2, §6).

Two base muscles:

* ``piglet_soleus`` — the piglet soleus of Günther et al. (2007) as listed in the thesis'
  Chapter 7 List of Symbols (L2298-2343). ``l_mtc_ref`` = 0.0615 m as printed in Ch 4/7/9;
  the Ch 2/5 figures imply ≈ 0.06155 m (MODEL.md §2.3 item 6), which analyses reproducing
  those chapters set explicitly.
* ``mus01`` — the human elbow extensor of the Haeufle et al. (2014) MATLAB code
  (``muscle_param_mus01.m``, after Kistemaker 2006), with that code's Hatze defaults
  (``Library_mtu_simulink_actdyn_standard_parameters.m``). ``l_mtc_ref`` = l_CE,opt + l_SEE,0
  = 0.264 m, the length of the code's equilibrium example.

Variants replace the activation model and, for the fitted models of thesis Table 4.2, the
dynamic CE parameters. Their sources are in :data:`VARIANT_SOURCES`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

from .params import (
    OPENSIM_NAMES,
    Activation,
    ContractileElement,
    HatzeActivation,
    Muscle,
    ParallelElastic,
    SerialDamping,
    SerialElastic,
    ZajacActivation,
    fold_pennation,
)

__all__ = [
    "load_muscle",
    "MUSCLES",
    "VARIANTS",
    "VARIANT_SOURCES",
    "Variant",
    "list_presets",
    "PARAMETER_FILE_CHOICES",
    "split_parameters",
    "apply_parameters",
    "parameter_values",
]


@dataclass(frozen=True)
class Variant:
    """An activation model plus the CE parameters a thesis model variant changes."""

    name: str
    activation: Activation
    ce_changes: Mapping[str, object] = field(default_factory=lambda: MappingProxyType({}))
    source: str = ""


_PIGLET = Muscle(
    ce=ContractileElement(
        f_max=30.0, l_ce_opt=0.015, delta_w_asc=0.57, delta_w_des=0.14, nu_asc=4.0, nu_des=3.0,
        a_rel0=0.1, b_rel0=1.0, f_e=1.8, s_e=2.0,
    ),
    pee=ParallelElastic(l_pee0_rel=0.9, f_pee=1.0, nu_pee=2.5),
    see=SerialElastic(l_see0=0.045, delta_u_nll=0.1825, delta_u_l=0.073, delta_f_see0=60.0),
    sde=SerialDamping(d_se=0.3, r_se=0.01),
    activation=HatzeActivation(m=15.0, nu=3.0, rho_c=7.24, l_rho=2.9, q0=0.005),
    l_mtc_ref=0.0615,
    name="piglet_soleus",
    variant="start",
)  # fmt: skip

_MUS01 = Muscle(
    ce=ContractileElement(
        f_max=1420.0, l_ce_opt=0.092, delta_w_asc=0.35, delta_w_des=0.35, nu_asc=3.0, nu_des=1.5,
        a_rel0=0.25, b_rel0=2.25, f_e=1.5, s_e=2.0,
    ),
    pee=ParallelElastic(l_pee0_rel=0.9, f_pee=2.0, nu_pee=2.5),
    see=SerialElastic(l_see0=0.172, delta_u_nll=0.0425, delta_u_l=0.017, delta_f_see0=568.0),
    sde=SerialDamping(d_se=0.3, r_se=0.01),
    activation=HatzeActivation(m=11.3, nu=3.0, rho_c=1.37e-4 * 5.27e4, l_rho=2.9, q0=0.005),
    l_mtc_ref=0.264,
    name="mus01",
    variant="haeufle",
)  # fmt: skip

MUSCLES: Mapping[str, Muscle] = MappingProxyType({"piglet_soleus": _PIGLET, "mus01": _MUS01})

_Z = ZajacActivation
_H = HatzeActivation

_PIGLET_VARIANTS = (
    Variant("model1", _Z(tau=1 / 40, beta=1.0, q0=0.005), MappingProxyType({"eccentric": False}),
            "Günther et al. 2007 (Zajac, no eccentric branch), thesis Ch 4 Model 1, L997"),
    Variant("model2", _Z(tau=1 / 40, beta=1.0, q0=0.005), MappingProxyType({"f_e": 1.8, "s_e": 2.0}),
            "thesis Ch 4 Model 2: Model 1 plus the eccentric branch of Haeufle et al. 2014"),
    Variant("model3", _Z(tau=1 / 40, beta=0.5, q0=0.005), MappingProxyType({}),
            "thesis Ch 4 Model 3: Model 2 with beta = 0.5"),
    Variant("model4", _H(m=47.82, nu=2.44, rho_c=13.19, l_rho=5.78, q0=0.027), MappingProxyType({}),
            "thesis Table 4.2 column Lambda_H* (Hatze parameters fitted)"),
    Variant("model5a", _Z(tau=0.026, beta=0.66, q0=0.008),
            MappingProxyType({"a_rel0": 0.04, "b_rel0": 1.80, "f_e": 2.57, "s_e": 3.31}),
            "thesis Table 4.2 column Lambda_D,Z* (Zajac, all dynamic parameters fitted)"),
    Variant("model5b", _H(m=22.54, nu=3.14, rho_c=7.40, l_rho=3.12, q0=0.006),
            MappingProxyType({"a_rel0": 0.06, "b_rel0": 1.42, "f_e": 1.35, "s_e": 0.99}),
            "thesis Table 4.2 column Lambda_D,H* (Hatze, all dynamic parameters fitted)"),
    Variant("start", _H(m=15.0, nu=3.0, rho_c=7.24, l_rho=2.9, q0=0.005), MappingProxyType({}),
            "thesis Table 4.2 column Lambda_start (literature guess, used in Ch 4.3.2 and Ch 5)"),
    Variant("ch7_zajac", _Z(tau=1 / 40, beta=0.8, q0=0.005), MappingProxyType({}),
            "thesis Ch 7 List of Symbols (Zajac)"),
    Variant("ch7_hatze", _H(m=10.0, nu=3.0, rho_c=7.24, l_rho=2.9, q0=0.005), MappingProxyType({}),
            "thesis Ch 7 List of Symbols (Hatze; rho_c = 7.24 as quoted)"),
)  # fmt: skip

_MUS01_VARIANTS = (
    Variant("haeufle", _MUS01.activation, MappingProxyType({}),
            "Haeufle et al. 2014 code, Library_mtu_simulink_actdyn_standard_parameters.m"),
    Variant("ch7_zajac", _Z(tau=1 / 40, beta=0.8, q0=0.005), MappingProxyType({}),
            "thesis Ch 7 List of Symbols (Zajac), activation only"),
    Variant("ch7_hatze", _H(m=10.0, nu=3.0, rho_c=7.24, l_rho=2.9, q0=0.005), MappingProxyType({}),
            "thesis Ch 7 List of Symbols (Hatze), activation only"),
)  # fmt: skip

VARIANTS: Mapping[str, Mapping[str, Variant]] = MappingProxyType(
    {
        "piglet_soleus": MappingProxyType({v.name: v for v in _PIGLET_VARIANTS}),
        "mus01": MappingProxyType({v.name: v for v in _MUS01_VARIANTS}),
    }
)

# generic activation names map to one variant per muscle
_GENERIC = {
    "piglet_soleus": {"hatze": "start", "zajac": "ch7_zajac"},
    "mus01": {"hatze": "haeufle", "zajac": "ch7_zajac"},
}

VARIANT_SOURCES: Mapping[str, str] = MappingProxyType(
    {f"{m}:{v.name}": v.source for m, vs in VARIANTS.items() for v in vs.values()}
)


def list_presets() -> dict[str, list[str]]:
    """Muscle names and the activation names each accepts (variants and 'hatze'/'zajac')."""
    return {m: sorted(list(VARIANTS[m]) + list(_GENERIC[m])) for m in MUSCLES}


def load_muscle(name: str = "piglet_soleus", activation: str | None = None, **overrides: float) -> Muscle:
    """A preset muscle with an activation variant and optional parameter overrides.

    Args:
        name: ``"piglet_soleus"`` or ``"mus01"``.
        activation: a variant name (``model1``, ``model2``, ``model3``, ``model4``,
            ``model5a``, ``model5b``, ``start``, ``ch7_zajac``, ``ch7_hatze`` for the piglet;
            ``haeufle``, ``ch7_zajac``, ``ch7_hatze`` for mus01) or the generic
            ``"hatze"``/``"zajac"``. Default: ``start`` (piglet) or ``haeufle`` (mus01).
        **overrides: flat parameter names of :class:`~hillmj.params.Muscle` (e.g.
            ``f_max=35.0``, ``l_see0=0.040``, ``l_mtc_ref=0.06155``) or ``hatze_form``
            (``"compact"``/``"gamma"``).

    Raises:
        ValueError: for an unknown muscle or variant (the message lists the valid names) or an
            invalid parameter value.
    """
    if name not in MUSCLES:
        raise ValueError(f"unknown muscle preset {name!r}: expected one of {', '.join(MUSCLES)}")
    base = MUSCLES[name]
    variants = VARIANTS[name]
    key = activation if activation is not None else base.variant
    key = _GENERIC[name].get(key, key)
    if key not in variants:
        valid = ", ".join(list_presets()[name])
        raise ValueError(f"unknown activation {activation!r} for muscle {name!r}: expected one of {valid}")
    variant = variants[key]
    ce = dataclasses.replace(base.ce, **dict(variant.ce_changes))
    act = variant.activation
    form = overrides.pop("hatze_form", None)
    if form is not None:
        if not isinstance(act, HatzeActivation):
            raise ValueError(f"hatze_form = {form!r} given for variant {key!r}, which uses Zajac activation")
        act = dataclasses.replace(act, form=form)
    muscle = dataclasses.replace(base, ce=ce, activation=act, variant=key)
    return muscle.with_parameters(**overrides) if overrides else muscle


# ------------------------------------------------------------------------------------------
# parameter files (``--params FILE``; read in hillmj.io.read_muscle_parameters)

PARAMETER_FILE_CHOICES = ("preset", "activation", "hatze_form")
"""The entries of a parameter file that choose the base muscle rather than set a value."""


def split_parameters(values: Mapping[str, object], origin: str) -> tuple[dict[str, str], dict[str, float]]:
    """A parameter file's entries as (base choices, numbers): ``preset``, ``activation`` and
    ``hatze_form`` (texts, :data:`PARAMETER_FILE_CHOICES`) apart from the values (numbers, or
    texts of numbers as a CSV has them). Which names the values may have is checked against the
    muscle by :func:`apply_parameters`.

    Raises:
        ValueError: naming ``origin`` and the entry, for a choice that is not a text or a value
            that is not a finite number.
    """
    base: dict[str, str] = {}
    numbers: dict[str, float] = {}
    for name, value in values.items():
        if name in PARAMETER_FILE_CHOICES:
            if not isinstance(value, str) or not value.strip():
                raise ValueError(f"{origin}: {name} = {value!r} is invalid: expected a name (text)")
            base[name] = value.strip()
            continue
        number = math.nan
        if not isinstance(value, bool):
            try:
                number = float(value)  # type: ignore[arg-type]
            except (TypeError, ValueError, OverflowError):
                pass
        if not math.isfinite(number):
            raise ValueError(f"{origin}: {name} = {value!r} is invalid: expected a finite number")
        numbers[name] = number
    return base, numbers


def apply_parameters(muscle: Muscle, values: Mapping[str, float], origin: str = "parameters") -> Muscle:
    """``muscle`` with the values of a parameter file: flat names of
    :attr:`~hillmj.params.Muscle.parameter_names` (the activation's included), ``l_mtc_ref``,
    OpenSim's names (:data:`~hillmj.params.OPENSIM_NAMES`) and ``pennation`` [rad], which is folded
    into F_max and l_CE,opt as ``hillmj convert --params`` folds it
    (:func:`~hillmj.params.fold_pennation`, applied to the F_max and l_CE,opt given beside it,
    else the muscle's).

    Raises:
        ValueError: naming ``origin``, for a name the muscle does not have (listing those it
            accepts) or a value the muscle rejects.
    """
    given: dict[str, float] = {}
    for key, value in values.items():
        name = OPENSIM_NAMES.get(key, key)
        if name not in muscle.parameter_names and name not in ("l_mtc_ref", "pennation"):
            accepted = ", ".join((*muscle.parameter_names, "l_mtc_ref", "pennation", *OPENSIM_NAMES,
                                  *PARAMETER_FILE_CHOICES))  # fmt: skip
            raise ValueError(
                f"{origin}: unknown parameter {key!r} for a muscle with {muscle.activation_kind} activation; "
                f"expected one of {accepted}"
            )
        given[name] = float(value)
    alpha = given.pop("pennation", None)
    try:
        if alpha is not None:
            given["f_max"], given["l_ce_opt"] = fold_pennation(
                alpha, given.get("f_max", muscle.ce.f_max), given.get("l_ce_opt", muscle.ce.l_ce_opt)
            )
        return muscle.with_parameters(**given)
    except (ValueError, KeyError) as exc:
        raise ValueError(f"{origin}: {exc.args[0] if exc.args else exc}") from None


def parameter_values(muscle: Muscle) -> dict[str, object]:
    """What a parameter file holds for ``muscle``: its preset and activation variant (and Hatze
    form), every continuous parameter and ``l_mtc_ref``; :func:`load_muscle` with the choices
    and :func:`apply_parameters` with the values give the same muscle back, field for field."""
    doc: dict[str, object] = {"preset": muscle.name, "activation": muscle.variant}
    if isinstance(muscle.activation, HatzeActivation):
        doc["hatze_form"] = muscle.activation.form
    doc.update({name: muscle.get(name) for name in muscle.parameter_names})
    doc["l_mtc_ref"] = muscle.l_mtc_ref
    return doc
