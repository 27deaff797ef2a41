"""Parameters, presets and their validation."""

import dataclasses
import math

import numpy as np
import pytest

import hillmj
from hillmj.params import (
    HATZE_PARAMETER_NAMES,
    MTC_PARAMETER_NAMES,
    ContractileElement,
    HatzeActivation,
    Muscle,
    ParallelElastic,
    SerialDamping,
    SerialElastic,
    ZajacActivation,
)

BAD = [
    (ContractileElement, "f_max", -30.0),
    (ContractileElement, "f_max", 0.0),
    (ContractileElement, "l_ce_opt", 0.0),
    (ContractileElement, "l_ce_opt", math.nan),
    (ContractileElement, "delta_w_asc", -0.1),
    (ContractileElement, "nu_des", 0.0),
    (ContractileElement, "a_rel0", 0.0),
    (ContractileElement, "b_rel0", -1.0),
    (ContractileElement, "f_e", 1.0),
    (ContractileElement, "f_e", math.inf),
    (ContractileElement, "s_e", 0.0),
    (ParallelElastic, "l_pee0_rel", 0.0),
    (ParallelElastic, "nu_pee", -2.5),
    (SerialElastic, "l_see0", -0.045),
    (SerialElastic, "delta_u_nll", 0.0),
    (SerialElastic, "delta_f_see0", math.nan),
    (SerialDamping, "r_se", 1.5),
    (SerialDamping, "d_se", -0.1),
    (ZajacActivation, "tau", 0.0),
    (ZajacActivation, "beta", 0.0),
    (ZajacActivation, "beta", 1.2),
    (ZajacActivation, "q0", 0.0),
    (ZajacActivation, "q0", 1.0),
    (HatzeActivation, "nu", 0.0),
    (HatzeActivation, "nu", -3.0),
    (HatzeActivation, "l_rho", 1.0),
    (HatzeActivation, "l_rho", 0.5),
    (HatzeActivation, "m", -10.0),
    (HatzeActivation, "rho_c", 0.0),
    (HatzeActivation, "q0", 1.1),
    (HatzeActivation, "q0", math.nan),
]


@pytest.mark.parametrize("cls,field,value", BAD)
def test_invalid_values_name_field_value_and_range(cls, field, value):
    with pytest.raises(ValueError) as exc:
        cls(**{field: value})
    msg = str(exc.value)
    assert f"{cls.__name__}.{field}" in msg
    assert repr(value) in msg
    assert "expected" in msg


def test_non_number_rejected():
    with pytest.raises(ValueError, match="ContractileElement.f_max = 'thirty'"):
        ContractileElement(f_max="thirty")


def test_hatze_form_validated():
    with pytest.raises(ValueError, match="HatzeActivation.form = 'fast'"):
        HatzeActivation(form="fast")


def test_pee_slack_must_be_below_normalisation_length():
    with pytest.raises(ValueError, match="l_pee0_rel = 1.2"):
        Muscle(pee=ParallelElastic(l_pee0_rel=1.2))


def test_derived_quantities(piglet):
    # d_SE,max = D_SE F_max a_rel0/(l_opt b_rel0) = 0.3*30*0.1/(0.015*1) = 60 N s/m (MODEL.md §1.7)
    assert piglet.d_se_max == pytest.approx(60.0)
    assert piglet.see.nu_see == pytest.approx(2.5)
    assert piglet.see.l_see_nll == pytest.approx(1.1825 * 0.045)
    assert piglet.l_pee0 == pytest.approx(0.9 * 0.015)


def test_flat_parameter_order_matches_thesis_tables(piglet):
    assert piglet.parameter_names == MTC_PARAMETER_NAMES + HATZE_PARAMETER_NAMES
    assert len(piglet.parameter_names) == 24  # the 24 parameters of Tables 5.2-5.6
    assert piglet.parameter_names[:4] == ("l_see0", "delta_u_nll", "delta_f_see0", "delta_u_l")
    assert piglet.parameter_names[-5:] == ("q0", "l_rho", "rho_c", "m", "nu")


def test_array_roundtrip_and_with_parameters(piglet):
    arr = piglet.to_array()
    assert piglet.from_array(arr) == piglet
    arr2 = arr.copy()
    arr2[piglet.parameter_names.index("f_max")] = 40.0
    m2 = piglet.from_array(arr2)
    assert m2.ce.f_max == 40.0 and m2.get("f_max") == 40.0
    assert piglet.with_parameters(l_see0=0.04, nu=2.0).see.l_see0 == 0.04
    with pytest.raises(KeyError, match="unknown parameter name 'tau'"):
        piglet.with_parameters(tau=0.1)  # a Zajac parameter on a Hatze muscle
    with pytest.raises(ValueError, match="HatzeActivation.nu = -1.0"):
        piglet.with_parameters(nu=-1.0)
    with pytest.raises(ValueError, match="got 2 values for 24"):
        piglet.from_array(np.ones(2))


def test_frozen():
    m = hillmj.load_muscle()
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.ce.f_max = 1.0


@pytest.mark.parametrize(
    "variant,kind,values",
    [
        ("model1", "zajac", dict(tau=1 / 40, beta=1.0, q0=0.005)),
        ("model3", "zajac", dict(beta=0.5)),
        ("model4", "hatze", dict(l_rho=5.78, rho_c=13.19, nu=2.44, m=47.82, q0=0.027)),
        ("model5a", "zajac", dict(a_rel0=0.04, b_rel0=1.80, f_e=2.57, s_e=3.31, q0=0.008, beta=0.66, tau=0.026)),
        (
            "model5b",
            "hatze",
            dict(a_rel0=0.06, b_rel0=1.42, f_e=1.35, s_e=0.99, l_rho=3.12, rho_c=7.40, nu=3.14, m=22.54, q0=0.006),
        ),
        ("start", "hatze", dict(m=15.0, rho_c=7.24, nu=3.0, l_rho=2.9, q0=0.005, a_rel0=0.1, b_rel0=1.0)),
        ("ch7_zajac", "zajac", dict(tau=1 / 40, beta=0.8, q0=0.005)),
        ("ch7_hatze", "hatze", dict(m=10.0, nu=3.0, rho_c=7.24, l_rho=2.9, q0=0.005)),
    ],
)
def test_piglet_variants_are_table_4_2(variant, kind, values):
    m = hillmj.load_muscle("piglet_soleus", activation=variant)
    assert m.activation_kind == kind
    for k, v in values.items():
        assert m.get(k) == pytest.approx(v), k


def test_model1_has_no_eccentric_branch():
    assert hillmj.load_muscle("piglet_soleus", activation="model1").ce.eccentric is False
    assert hillmj.load_muscle("piglet_soleus", activation="model2").ce.eccentric is True


def test_mus01_defaults(mus01):
    assert mus01.ce.f_max == 1420.0 and mus01.see.l_see0 == 0.172 and mus01.pee.f_pee == 2.0
    assert mus01.activation.m == 11.3 and mus01.activation.rho_c == pytest.approx(1.37e-4 * 5.27e4)
    assert mus01.l_mtc_ref == pytest.approx(0.264)


def test_generic_activation_names():
    assert hillmj.load_muscle(activation="hatze").variant == "start"
    assert hillmj.load_muscle(activation="zajac").variant == "ch7_zajac"
    assert hillmj.load_muscle("mus01", activation="zajac").activation_kind == "zajac"


def test_unknown_names_are_listed():
    with pytest.raises(ValueError, match="unknown muscle preset 'frog'.*piglet_soleus"):
        hillmj.load_muscle("frog")
    with pytest.raises(ValueError, match="unknown activation 'model9'.*model5b"):
        hillmj.load_muscle("piglet_soleus", activation="model9")
    with pytest.raises(ValueError, match="Zajac"):
        hillmj.load_muscle(activation="zajac", hatze_form="gamma")


def test_overrides_through_load_muscle():
    m = hillmj.load_muscle("piglet_soleus", activation="model5b", l_see0=0.04, l_mtc_ref=0.06155, hatze_form="gamma")
    assert m.see.l_see0 == 0.04 and m.l_mtc_ref == 0.06155 and m.activation.form == "gamma"
