"""The MuJoCo engine plugin hillmj.muscle: its C model, config, rest start, status, threads, plain hosts."""

import json
import re
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
import pytest
from conftest import load_grid
from mujoco import rollout

import hillmj
import hillmj.models
from hillmj import kernels as K
from hillmj.mujoco import (
    PLUGIN_LIBRARY,
    HillDeclarationError,
    HillMuscles,
    HillStateError,
    IsometricRig,
    configure,
    plugin_config,
    run,
)
from hillmj.mujoco import plugin as P
from hillmj.params import MTC_PARAMETER_NAMES
from hillmj.presets import list_presets

MODELS = sorted(Path(hillmj.models.__file__).parent.glob("*.xml"))
TESTS = Path(__file__).parent

# one muscle between a fixed site and a sliding body, its MTC at the piglet's l_MTC,ref
BASE = """
<mujoco>
  <option timestep="1e-4" integrator="RK4"/>
  <extension><plugin plugin="hillmj.muscle">{instances}</plugin></extension>
  <worldbody>
    <site name="a"/>
    <body name="b" pos="0.0615 0 0">
      <joint name="x" type="slide" axis="1 0 0"/>
      <geom size="0.005" mass="0.5"/>
      <site name="s"/>
    </body>
  </worldbody>
  <tendon><spatial name="t"><site site="a"/><site site="s"/></spatial></tendon>
  <actuator>{actuators}</actuator>
</mujoco>
"""
HILL = '<plugin name="m" plugin="hillmj.muscle" tendon="t" actdim="2" dyntype="user" ctrllimited="true" ctrlrange="0 1">{config}</plugin>'


def config_xml(cfg):
    return "".join(f'<config key="{k}" value="{v}"/>' for k, v in cfg.items())


def model_of(config="", actuators=None, instances=""):
    acts = HILL.format(config=config) if actuators is None else actuators
    return mujoco.MjModel.from_xml_string(BASE.format(instances=instances, actuators=acts))


# ------------------------------------------------------------------------------------------
# the C model against the numba kernels


@pytest.mark.parametrize("preset,fname", [("piglet_soleus", "piglet_grid_a.csv"), ("mus01", "mus01_grid_a.csv")])
def test_c_force_law_equals_the_kernels_on_the_matlab_grids(preset, fname):
    grid = load_grid(fname)
    p, _, _ = K.pack(hillmj.load_muscle(preset))
    worst = 0.0
    for row in grid:
        args = (row["l_CE"], row["l_MTC"], row["v_MTC"], row["q"])
        c = P.force_law(*args, p)
        ref = np.array(K.force_law(*args, p), dtype=float)
        assert c[7] == ref[7]  # the same branch
        scale = np.maximum(np.abs(ref[:7]), 1e-300)
        worst = max(worst, float(np.max(np.abs(c[:7] - ref[:7]) / scale * (np.abs(ref[:7]) > 1e-12))))
        # and the MATLAB peer itself
        assert c[0] == pytest.approx(row["F_MTC"], rel=1e-9, abs=1e-9)
    assert worst <= 1e-12, worst


@pytest.mark.parametrize("activation", ["start", "ch7_zajac", "model1", "model5b", "gamma"])
def test_c_model_equals_the_kernels_on_random_states(activation):
    extra = {"hatze_form": "gamma"} if activation == "gamma" else {}
    muscle = hillmj.load_muscle("piglet_soleus", activation="start" if activation == "gamma" else activation, **extra)
    p, kind, a = K.pack(muscle)
    rng = np.random.default_rng(11)
    l_opt = p[K.L_OPT]
    for _ in range(3000):
        l_ce = rng.uniform(0.3, 1.6) * l_opt
        l_mtc = l_ce + rng.uniform(0.9, 1.3) * muscle.see.l_see0
        v_mtc = rng.normal(0.0, 0.2)
        q = rng.uniform(muscle.activation.q0, 1.0)
        c = P.force_law(l_ce, l_mtc, v_mtc, q, p)
        ref = np.array(K.force_law(l_ce, l_mtc, v_mtc, q, p), dtype=float)
        np.testing.assert_allclose(c, ref, rtol=1e-12, atol=1e-13)
        state = float(K.state_from_activity(q, l_ce, l_opt, kind, a))
        sigma = rng.uniform(0.0, 1.0)
        assert P.activity(state, l_ce, l_opt, kind, a) == pytest.approx(
            float(K.activity(state, l_ce, l_opt, kind, a)), rel=1e-12, abs=1e-15
        )
        assert P.activation_rate(state, sigma, l_ce, l_opt, kind, a) == pytest.approx(
            float(K.activation_rate(state, sigma, l_ce, l_opt, kind, a)), rel=1e-12, abs=1e-12
        )


def _pair_states(rng, muscle, n):
    """n random states over both limbs of F_isom, PEE on and off, slack, toe and linear SEE, both
    velocity branches and the pole of the force-velocity hyperbola, shuffled so that a pair mixes them."""
    lo, see0 = muscle.ce.l_ce_opt, muscle.see.l_see0
    l_ce = rng.uniform(0.3, 1.7, n) * lo
    l_mtc = l_ce + rng.uniform(0.9, 1.25, n) * see0
    v_mtc = rng.normal(0.0, 0.3, n)
    q = rng.uniform(muscle.activation.q0, 1.0, n)
    return np.column_stack([l_ce, l_mtc, v_mtc, q])


@pytest.mark.parametrize("preset,fname", [("piglet_soleus", "piglet_grid_a.csv"), ("mus01", "mus01_grid_a.csv")])
def test_the_force_law_of_two_states_at_once_is_bit_identical_to_one_at_a_time(preset, fname):
    """The bank loop evaluates the muscles of an instance in pairs (hm_force_law_x2): every output and the
    branch must be the very numbers of the scalar force law, on the MATLAB grid (odd length: the last
    state alone) and on random states, with the presets' exponents and with general ones (pow)."""
    muscle = hillmj.load_muscle(preset)
    grid = load_grid(fname)
    rng = np.random.default_rng(5)
    grid_states = np.column_stack([grid["l_CE"], grid["l_MTC"], grid["v_MTC"], grid["q"]])[:-1]
    general = replace(muscle, ce=replace(muscle.ce, nu_des=2.7, nu_asc=3.3), pee=replace(muscle.pee, nu_pee=2.2))
    for m, states in (
        (muscle, grid_states),
        (muscle, _pair_states(rng, muscle, 4001)),
        (general, _pair_states(rng, general, 2001)),
    ):
        p, _, _ = K.pack(m)
        pairs, paired = P.force_law_pairs(states, p)
        alone = np.array([P.force_law(*row, p) for row in states])
        np.testing.assert_array_equal(pairs, alone)
        assert paired == len(states) // 2
        branches = set(np.unique(alone[:, 7]).astype(int))
        assert branches >= {K.BRANCH_CONCENTRIC, K.BRANCH_ECCENTRIC}, branches
        # pairs of mixed branches, and of a slack and a taut tendon, occur
        b = alone[: len(states) // 2 * 2, 7].reshape(-1, 2)
        assert np.any(b[:, 0] != b[:, 1])
        slack = (states[:, 1] - states[:, 0] <= m.see.l_see0)[: len(b) * 2].reshape(-1, 2)
        assert np.any(slack[:, 0] != slack[:, 1])
    with pytest.raises(ValueError, match=r"shape \(3,\) are invalid"):
        P.force_law_pairs(np.zeros(3), p)


def _varied(rng, muscle, eccentric=0.8):
    """The muscle with its MTC parameters but the exponents (whose kinds pick the code, not the
    numbers) each scaled by a random factor in [0.9, 1.1], the eccentric branch on with probability
    ``eccentric``."""
    fixed = {"nu_asc", "nu_des", "nu_pee", "delta_u_nll", "delta_u_l", "l_pee0_rel"}
    varied = muscle.with_parameters(**{
        name: muscle.get(name) * rng.uniform(0.9, 1.1) for name in MTC_PARAMETER_NAMES if name not in fixed
    })  # fmt: skip
    return replace(varied, ce=replace(varied.ce, eccentric=bool(rng.random() < eccentric)))


def test_the_two_lane_force_law_with_other_parameters_per_lane_is_bit_identical_to_one_at_a_time():
    """Each lane of a pair with its own parameters (hm_pair: what one instance of muscles with
    parameters of their own evaluates): every output the scalar law's for that state and its own
    parameters, to the last bit; lanes of other power kinds (a selection of code, not of numbers)
    go one at a time, with the same numbers."""
    rng = np.random.default_rng(23)
    base = [hillmj.load_muscle("piglet_soleus"), hillmj.load_muscle("mus01")]
    general = replace(base[0], ce=replace(base[0].ce, nu_des=2.7, nu_asc=3.3), pee=replace(base[0].pee, nu_pee=2.2))
    # pairs of one kind (piglet's presets, mus01's, general exponents) and pairs that mix kinds
    kinds = [base[0]] * 1000 + [base[1]] * 1000 + [general] * 500 + [base[0], general] * 250 + [base[1], base[0]] * 250
    order = np.arange(len(kinds)).reshape(-1, 2)
    muscles = [_varied(rng, kinds[k]) for k in order.ravel()]
    states = np.vstack([_pair_states(rng, m, 1) for m in muscles])
    params = np.array([K.pack(m)[0] for m in muscles])
    pairs, paired = P.force_law_pairs(states, params)
    alone = np.array([P.force_law(*row, p) for row, p in zip(states, params)])
    np.testing.assert_array_equal(pairs, alone)
    assert paired == 1250  # the 1000 mixed-kind states, 500 pairs, one at a time
    assert np.ptp(params[:, K.F_MAX]) > 0 and 0.0 < params[:, K.ECC_FLAG].mean() < 1.0
    branches = alone[:, 7].reshape(-1, 2)
    assert np.any(branches[:, 0] != branches[:, 1]) and set(np.unique(branches)) >= {0, 1}


def _ulp_error(x, exact):
    """|x - exact| in units in the last place of the double nearest to exact (mpmath numbers)."""
    import mpmath

    nearest = float(exact)
    return float(abs(mpmath.mpf(x) - exact)) / (np.nextafter(nearest, np.inf) - nearest)


def test_c_cube_root_is_accurate():
    """hm_cbrt (x^(4/3) = x cbrt(x) in the compact Hatze rate): <= 2 ulp from the exact cube root, the
    C library's accuracy where it defers to cbrt, and its polynomial is the one its comment derives:
    the degree-6 interpolant of m^(-1/3) at the Chebyshev nodes of [1, 2] in powers of m - 1.5."""
    import mpmath

    mpmath.mp.dps = 40
    rng = np.random.default_rng(3)
    x = np.concatenate(
        [
            2.0 ** rng.uniform(-1022, 1023, 20000),  # every binade
            rng.uniform(0.0, 1.0, 20000),  # w = 1 - q0 - u^nu of the rate lives in (0, 1]
            [2.0**-1022, np.finfo(float).max, 1.0, 2.0, 4.0, 8.0, 27.0, 0.125, 1 - 2**-53, 1 + 2**-52],
        ]
    )
    x = x[x > 0]
    c = P.cbrt(x)
    assert np.all(c > 0)
    worst = max(_ulp_error(v, mpmath.cbrt(mpmath.mpf(u))) for u, v in zip(x, c, strict=True))
    assert worst <= 2.0, worst
    assert P.cbrt(np.array([8.0, 27.0, 0.125, 1.0])).tolist() == [2.0, 3.0, 0.5, 1.0]
    # what the plugin passes to the C library's cbrt: subnormal and negative x are held to the
    # exact root (glibc documents up to 4 ulp for cbrt; 2.8 measured on subnormals), only the
    # exact results to equality: no CPU-dependent cbrt (numpy's SIMD one) is a reference
    odd = np.concatenate([[5e-324, 1e-310, 2.0**-1022 - 2.0**-1074, -1e-310, -3.0, -0.7],
                          2.0 ** -rng.uniform(1022, 1074, 300)])  # fmt: skip
    odd = odd[odd != 0]
    root = P.cbrt(odd)
    exact = [mpmath.sign(v) * mpmath.cbrt(abs(mpmath.mpf(v))) for v in odd]
    worst = max(_ulp_error(v, e) for v, e in zip(root, exact, strict=True))
    assert worst <= 4.0, worst
    special = np.array([0.0, -0.0, -8.0, np.inf, -np.inf, np.nan])
    got = P.cbrt(special)
    np.testing.assert_array_equal(got, [0.0, -0.0, -2.0, np.inf, -np.inf, np.nan])
    assert np.signbit(got[:-1]).tolist() == [False, True, True, False, True]  # cbrt(-0) = -0
    # the rate's power against pow, on the rate's range of w
    w = np.concatenate([2.0 ** rng.uniform(-60, 0, 20000), rng.uniform(0.0, 1.0, 20000)])
    w = w[w > 0]
    np.testing.assert_allclose(w * P.cbrt(w), w ** (1.0 + 1.0 / 3.0), rtol=4e-15, atol=0)
    # the polynomial's coefficients, re-derived
    source = (Path(P.__file__).parent / "hill_model.h").read_text()
    body = source[source.index("double hm_cbrt(") :]
    body = body[body.index("double p =") : body.index(";", body.index("double p ="))]
    shipped = [float(v) for v in re.findall(r"-?\d\.\d{6,}", body)]
    nodes = [mpmath.mpf(3) / 2 + mpmath.cos((2 * k + 1) * mpmath.pi / 14) / 2 for k in range(7)]
    vander = mpmath.matrix([[(n - mpmath.mpf(3) / 2) ** j for j in range(7)] for n in nodes])
    derived = mpmath.lu_solve(vander, mpmath.matrix([n ** (-mpmath.mpf(1) / 3) for n in nodes]))
    np.testing.assert_allclose(shipped, [float(v) for v in derived], rtol=1e-15)


@pytest.mark.parametrize(
    "preset,activation", [("piglet_soleus", "start"), ("piglet_soleus", "ch7_zajac"), ("mus01", "haeufle")]
)
def test_c_equilibrium_equals_find_equilibrium(preset, activation):
    muscle = hillmj.load_muscle(preset, activation=activation)
    p, kind, a = K.pack(muscle)
    for rel in (0.85, 0.94, 1.0, 1.06, 1.1):
        for sigma in (0.0, 0.3, 1.0):
            l_mtc = rel * muscle.l_mtc_ref
            eq = hillmj.find_equilibrium(muscle, l_mtc, sigma)
            l_ce, state, q = P.equilibrium(l_mtc, sigma, p, kind, a)
            assert l_ce == pytest.approx(eq.l_ce, rel=1e-12)
            assert state == pytest.approx(eq.activation_state, rel=1e-10, abs=1e-14)
            assert q == pytest.approx(eq.q, rel=1e-12)
    # no equilibrium where the tendon is slack at every CE length
    assert P.equilibrium(0.9 * muscle.see.l_see0, 0.0, p, kind, a) is None


# ------------------------------------------------------------------------------------------
# config


def test_defaults_are_the_piglet_soleus_with_lambda_start():
    hill = HillMuscles(model_of())
    assert (
        hill.muscle().to_array().tolist() == hillmj.load_muscle("piglet_soleus", activation="start").to_array().tolist()
    )
    defaults = {k.key: k.default for k in P.config_keys()}
    muscle = hillmj.load_muscle("piglet_soleus", activation="start")
    for name in muscle.parameter_names:
        assert defaults[name] == muscle.get(name), name
    assert defaults["l_mtc_ref"] == muscle.l_mtc_ref and defaults["initial_sigma"] == 0.0


def _all_muscles():
    for preset, variants in list_presets().items():
        for variant in variants:
            if variant in ("hatze", "zajac"):
                continue
            yield hillmj.load_muscle(preset, activation=variant)
    yield hillmj.load_muscle("piglet_soleus", activation="start", hatze_form="gamma", f_max=31.25, l_see0=0.0437)


@pytest.mark.parametrize("muscle", list(_all_muscles()), ids=lambda m: f"{m.name}-{m.variant}")
def test_every_preset_round_trips_exactly_through_the_config(muscle):
    model = model_of(config_xml(plugin_config(muscle)))
    read = HillMuscles(model).muscle()
    assert read.to_array().tolist() == muscle.to_array().tolist()
    assert type(read.activation) is type(muscle.activation) and read.ce.eccentric == muscle.ce.eccentric
    assert getattr(read.activation, "form", None) == getattr(muscle.activation, "form", None)
    assert read.l_mtc_ref == muscle.l_mtc_ref


BAD_CONFIGS = [
    ({"f_max": "abc"}, "f_max", r"expected a number > 0 \(maximum isometric force F_max, N\)"),
    ({"f_max": "-30"}, "f_max", "expected a number > 0"),
    ({"l_see0": "nan"}, "l_see0", "expected a number > 0"),
    ({"l_ce_opt": "inf"}, "l_ce_opt", "expected a number > 0"),
    ({"f_e": "0.9"}, "f_e", "expected a number > 1"),
    ({"r_se": "1.5"}, "r_se", r"expected a number in \[0, 1\]"),
    ({"q0": "1"}, "q0", r"expected a number in \(0, 1\)"),
    ({"activation": "zajac", "beta": "0"}, "beta", r"expected a number in \(0, 1\]"),
    ({"activation": "frog"}, "activation", "expected 'hatze' or 'zajac'"),
    ({"activation": "zajac", "hatze_form": "gamma"}, "hatze_form", "it is a Hatze option"),
    ({"hatze_form": "gammma"}, "hatze_form", "expected 'compact'"),
    ({"tau": "0.02"}, "tau", "it is a parameter of Zajac activation"),
    ({"activation": "zajac", "rho_c": "7"}, "rho_c", "it is a parameter of Hatze activation"),
    ({"eccentric": "maybe"}, "eccentric", "expected 'true' or 'false'"),
    ({"l_pee0_rel": "1.2"}, "l_pee0_rel", "expected a value below 1 \\+ delta_w_des"),
    ({"initial_sigma": "2"}, "initial_sigma", r"expected a number in \[0, 1\]"),
    ({"d_se": "1e400"}, "d_se", "expected a number >= 0"),
    ({"m": "15 s"}, "m", r"'15 s' has 2 values, expected 1 \(the instance has one actuator\)"),
    ({"m": "15s"}, "m", "expected a number > 0"),
    ({"f_max": "3" * 70}, "f_max", "has a word of 70 characters"),
]


@pytest.mark.parametrize("cfg,key,expected", BAD_CONFIGS, ids=[f"{k}-{v}" for c, k, _ in BAD_CONFIGS for v in [c[k]]])
def test_a_bad_config_fails_at_compile_time_naming_instance_and_key(cfg, key, expected):
    with pytest.raises(ValueError) as info:
        model_of(config_xml(cfg))
    msg = str(info.value)
    assert "hillmj.muscle instance" in msg and "(actuator 'm')" in msg, msg
    assert f"config key '{key}'" in msg, msg
    assert re.search(expected, msg), msg


def test_unknown_keys_and_named_instances_fail_with_their_names():
    with pytest.raises(ValueError, match=r"unrecognized attribute 'plugin:f_maximum' for plugin hillmj.muscle"):
        model_of(config_xml({"f_maximum": "30"}))
    named = '<instance name="soleus"><config key="f_max" value="x"/></instance>'
    act = '<plugin name="m" plugin="hillmj.muscle" instance="soleus" tendon="t" actdim="2" dyntype="user"/>'
    with pytest.raises(ValueError, match=r"instance 'soleus' \(actuator 'm'\): config key 'f_max' = 'x'"):
        model_of(actuators=act, instances=named)


def _three(cfg):
    """Three actuators m0, m1, m2 on one instance 'bank' with config cfg."""
    acts = "".join(
        f'<plugin name="m{k}" plugin="hillmj.muscle" instance="bank" tendon="t" actdim="2" dyntype="user"/>'
        for k in range(3)
    )
    return model_of(actuators=acts, instances=f'<instance name="bank">{config_xml(cfg)}</instance>')


def test_config_values_per_actuator_are_read_per_actuator():
    """A key with one word per actuator gives each its own value, "-" leaves an actuator's key unset (its
    default; the other activation model's keys), one word is every actuator's; read back per actuator
    as the kernels' packed layout, also in HillMuscles.parameter_table."""
    model = _three({
        "f_max": "31 32.5 33", "l_see0": "0.046", "activation": "hatze zajac hatze", "tau": "- 0.03 -",
        "rho_c": "7.3 - -", "hatze_form": "gamma - -", "eccentric": "true true false", "initial_sigma": "0 0.25 -",
    })  # fmt: skip
    hill = HillMuscles(model)
    rows, kinds = hill.parameter_table()
    assert rows.shape == (3, K.N_MTC + 1 + K.N_ACT + 2) and kinds.tolist() == [K.HATZE_GAMMA, K.ZAJAC, K.HATZE_COMPACT]
    third = hillmj.load_muscle("piglet_soleus", activation="start", l_see0=0.046, f_max=33.0)
    expected = [
        hillmj.load_muscle(
            "piglet_soleus", activation="start", hatze_form="gamma", l_see0=0.046, f_max=31.0, rho_c=7.3
        ),
        hillmj.load_muscle("piglet_soleus", activation="zajac", l_see0=0.046, f_max=32.5, tau=0.03),
        replace(third, ce=replace(third.ce, eccentric=False)),
    ]
    for k, muscle in enumerate(expected):
        p, kind, a = K.pack(muscle)
        np.testing.assert_array_equal(rows[k, : K.N_MTC + 1], p)
        np.testing.assert_array_equal(rows[k, K.N_MTC + 1 : K.N_MTC + 1 + K.N_ACT], a)
        assert kind == kinds[k] and rows[k, -2] == third.l_mtc_ref
        read = hill.muscle(f"m{k}")
        assert read.name == f"m{k}" and read.to_array().tolist() == muscle.to_array().tolist()
        got = P.actuator_config(model, k)
        np.testing.assert_array_equal(got[0], p)
    assert rows[:, -1].tolist() == [0.0, 0.25, 0.0]
    with pytest.raises(ValueError, match=r"instance 'bank' \(actuator 'm1'\): its parameters are not those of the "):
        P.instance_config(model, 0)
    with pytest.raises(ValueError, match="no actuator 7"):
        P.actuator_config(model, 7)
    # one set for all: the instance's name, and instance_config reads it
    same = HillMuscles(_three({"f_max": "40 40 40"}))
    assert {same.muscle(f"m{k}").name for k in range(3)} == {"bank"} and same.muscle().ce.f_max == 40.0
    assert P.instance_config(same.model, 0)[0][K.F_MAX] == 40.0


@pytest.mark.parametrize(
    "cfg, message",
    [
        (
            {"f_max": "30 31"},
            r"instance 'bank' \(actuator 'm0'\): config key 'f_max' has 2 values, expected 1 \(for "
            r"every actuator of the instance\) or 3 \(one per actuator, in actuator order\)",
        ),
        ({"f_max": "30 31 x"}, r"\(actuator 'm2'\): config key 'f_max' = 'x' is invalid: expected a number > 0"),
        (
            {"activation": "zajac hatze zajac", "rho_c": "7 7 7"},
            r"\(actuator 'm0'\): config key 'rho_c' = '7' is invalid with activation = 'zajac'",
        ),
        ({"hatze_form": "compact - frog"}, r"\(actuator 'm2'\): config key 'hatze_form' = 'frog' is invalid"),
        ({"l_pee0_rel": "0.9 1.2 0.9"}, r"\(actuator 'm1'\): config key 'l_pee0_rel' = 1.2 is invalid"),
    ],
)
def test_a_bad_per_actuator_config_names_instance_actuator_key_and_count(cfg, message):
    with pytest.raises(ValueError, match=message):
        _three(cfg)


@pytest.mark.parametrize(
    "actuator, message",
    [
        (HILL.replace('tendon="t"', 'joint="x"'), "acts on a transmission of type 0 instead of a tendon"),
        (HILL.replace('actdim="2"', 'actdim="1"'), 'has actdim="1", expected 2'),
        (HILL.replace('dyntype="user"', 'dyntype="filter"'), "has a MuJoCo dyntype"),
        (HILL.replace('ctrllimited="true"', 'gear="2" ctrllimited="true"'), 'has gear "2 0 0 0 0 0"'),
        (HILL.replace('ctrllimited="true"', 'actlimited="true" actrange="0 1" ctrllimited="true"'), "actlimited"),
    ],
)
def test_an_actuator_that_is_not_a_hill_muscle_fails_at_compile_time(actuator, message):
    with pytest.raises(ValueError) as info:
        model_of(actuators=actuator.format(config=""))
    assert "actuator 'm'" in str(info.value) and message in str(info.value), str(info.value)


def test_an_unused_instance_is_an_error():
    with pytest.raises(ValueError, match="instance 'spare': no actuator uses this instance"):
        model_of(instances='<instance name="spare"/>')


def test_configure_gives_the_actuators_of_one_instance_muscles_of_their_own():
    """Two actuators of the shared instance mus01: each may get its own muscle, and one not named keeps its own."""
    spec = mujoco.MjSpec.from_file(str(hillmj.models.path("antagonist")))
    flexor = hillmj.load_muscle("mus01", activation="ch7_zajac", f_max=1500.0)
    extensor = hillmj.load_muscle("mus01", f_max=1300.0, hatze_form="gamma")
    configure(spec, {"flexor": flexor, "extensor": extensor})
    hill = HillMuscles(spec.compile(), muscles={"flexor": flexor, "extensor": extensor})
    assert hill.instance_ids[0] == hill.instance_ids[1]
    assert hill.muscle("flexor") is flexor and hill.muscle("extensor") is extensor
    configure(spec, {"extensor": hillmj.load_muscle("mus01", f_max=1250.0)}, initial_sigma=0.5)
    hill = HillMuscles(spec.compile(), muscles={"flexor": flexor})
    assert hill.muscle("extensor").ce.f_max == 1250.0 and hill.initial_sigma("extensor") == 0.5
    assert hill.initial_sigma("flexor") == 0.0
    # one muscle for both: one value per key again
    configure(spec, {"flexor": flexor, "extensor": flexor})
    assert all(len(v.split()) == 1 for v in spec.plugins[0].config.values())
    assert plugin_config([flexor, extensor])["f_max"] == "1500.0 1300.0"
    assert plugin_config([flexor, extensor])["hatze_form"] == "- gamma"


def test_configure_writes_muscles_into_a_spec_for_a_new_run():
    spec = mujoco.MjSpec.from_string(BASE.format(instances="", actuators=HILL.format(config="")))
    zajac = hillmj.load_muscle("piglet_soleus", activation="ch7_zajac", f_max=40.0)
    configure(spec, {"m": zajac}, initial_sigma=0.25)
    model = spec.compile()
    hill = HillMuscles(model, muscles={"m": zajac})
    assert hill.muscle() is zajac and hill.initial_sigma() == 0.25
    with pytest.raises(HillDeclarationError, match="'flexor' is not a hillmj.muscle actuator"):
        configure(spec, {"flexor": zajac})
    with pytest.raises(HillDeclarationError, match="differs from the muscle given"):
        HillMuscles(model, muscles={"m": hillmj.load_muscle("piglet_soleus")})
    with pytest.raises(HillDeclarationError, match="has no hillmj.muscle actuators"):
        HillMuscles(mujoco.MjModel.from_xml_string("<mujoco/>"))


# ------------------------------------------------------------------------------------------
# stepping


@pytest.mark.parametrize("path", MODELS, ids=lambda p: p.stem)
def test_every_mjcf_compiles_and_steps_under_random_stimulation(path):
    """Each shipped rig, as the MJCF file stands: from reset, 1 s of random σ, no warning or NaN."""
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    hill = HillMuscles(model)
    rng = np.random.default_rng(7)
    n = int(round(1.0 / model.opt.timestep))
    switch = max(1, int(round(0.05 / model.opt.timestep)))
    for k in range(n):
        if k % switch == 0:
            data.ctrl[hill.ctrl_adr] = rng.uniform(0.0, 1.0, len(hill.names))
        mujoco.mj_step(model, data)
    hill.check(data)
    assert np.all(data.warning.number == 0), [
        (mujoco.mjtWarning(i).name, c) for i, c in enumerate(data.warning.number) if c
    ]
    for arr in (data.qpos, data.qvel, data.act, data.actuator_force):
        assert np.all(np.isfinite(arr))
    assert max(hill.state(data, n).q for n in hill.names) > 0.05
    per_step = 4 if model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4 else 1
    for name in hill.names:
        st = hill.status(data, name)
        assert st.rest_starts == 1 and st.evaluations >= per_step * n


def test_force_along_the_tendon_is_minus_f_mtc_and_act_dot_the_kernels_rates():
    model = model_of()
    data = mujoco.MjData(model)
    hill = HillMuscles(model)
    hill.set_state(data, "m", q=0.7, l_ce=0.013)
    data.ctrl[0] = 0.7
    data.qvel[0] = -0.01
    mujoco.mj_forward(model, data)
    f = hill.forces(data, "m")
    st = hill.state(data, "m")
    assert st.l_mtc == pytest.approx(0.0615) and st.v_mtc == pytest.approx(-0.01)
    assert data.actuator_force[0] == pytest.approx(-float(f.F_MTC), rel=1e-12)
    assert float(f.F_MTC) > 5.0
    p, kind, a = K.pack(hill.muscle())
    assert data.act_dot[1] == pytest.approx(float(f.v_CE), rel=1e-12)
    rate = K.activation_rate(data.act[0], 0.7, 0.013, p[K.L_OPT], kind, a)
    assert data.act_dot[0] == pytest.approx(rate, rel=1e-12)
    # one muscle evaluation per model evaluation: the force comes from act_dot's evaluation
    assert hill.status(data).evaluations == 1


def test_reset_starts_at_rest_and_a_state_set_on_purpose_is_kept():
    model = model_of(config_xml({"initial_sigma": "0.3"}))
    data = mujoco.MjData(model)
    hill = HillMuscles(model)
    muscle = hill.muscle()
    mujoco.mj_resetData(model, data)
    assert np.all(data.act == 0.0)
    mujoco.mj_forward(model, data)
    eq = hillmj.find_equilibrium(muscle, 0.0615, 0.3)
    assert data.act[1] == pytest.approx(eq.l_ce, rel=1e-12)
    assert data.act[0] == pytest.approx(eq.activation_state, rel=1e-12)
    assert abs(data.act_dot[1]) < 1e-9  # at rest
    assert hill.status(data).rest_starts == 1
    # a state set on purpose (mj_setState, as rollout does) is never replaced
    mujoco.mj_resetData(model, data)
    state = np.empty(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(model, data, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    data.act[:] = [0.5, 0.0142]
    mujoco.mj_getState(model, data, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    data2 = mujoco.MjData(model)
    mujoco.mj_setState(model, data2, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    mujoco.mj_step(model, data2)
    assert hill.status(data2).rest_starts == 0
    assert data2.act[1] == pytest.approx(0.0142, abs=1e-4)


def _hold(model, data, qpos, ctrl, seconds):
    """Step with the slider held at qpos (a kinematic drive), the muscle at ctrl."""
    data.ctrl[0] = ctrl
    for _ in range(int(round(seconds / model.opt.timestep))):
        data.qpos[0], data.qvel[0] = qpos, 0.0
        mujoco.mj_step(model, data)


def test_a_slack_start_is_the_slack_rest_state_and_the_muscle_resumes_when_the_tendon_tightens():
    model = model_of()
    data = mujoco.MjData(model)
    hill = HillMuscles(model)
    muscle = hill.muscle()
    data.qpos[0] = -0.03  # l_MTC = 3.15 cm < l_SEE,0 = 4.5 cm: no l_CE stretches the tendon
    mujoco.mj_forward(model, data)
    l_pee0 = muscle.pee.l_pee0_rel * muscle.ce.l_ce_opt
    assert data.act[1] == l_pee0  # the unloaded fibre at its slack length
    st = hill.status(data)
    assert st.ok and st.rest_starts == 1 and st.slack_starts == 1 and st.slack == 1
    # no equilibrium: the basic activity creeps the CE shorter, against the serial damper only
    q = K.activity(data.act[0], l_pee0, muscle.ce.l_ce_opt, *K.pack(muscle)[1:])
    f = hillmj.mtc_forces(muscle, l_pee0, 0.0315, 0.0, q)
    assert f.F_SEE == 0.0 and f.F_CE + f.F_PEE == pytest.approx(f.F_SDE, rel=1e-9)
    assert data.act_dot[1] == pytest.approx(float(f.v_CE), rel=1e-12) and -2e-3 < data.act_dot[1] < -1e-3
    assert data.actuator_force[0] == pytest.approx(-float(f.F_MTC), rel=1e-12) and 5e-4 < f.F_MTC < 1e-3
    # the path lengthens to l_ref and the stimulated muscle takes up the slack and pulls
    _hold(model, data, 0.0, 1.0, 0.3)
    st = hill.status(data)
    assert st.ok and st.slack > 0 and st.slack < st.evaluations
    assert -data.actuator_force[0] > 0.5 * muscle.ce.f_max
    assert data.act[1] < 0.0615 - muscle.see.l_see0  # taut


def test_a_ce_as_long_as_the_path_is_carried_along_by_it():
    model = model_of()
    data = mujoco.MjData(model)
    hill = HillMuscles(model)
    data.qpos[0] = -0.05  # l_MTC = 1.15 cm, shorter than l_PEE,0: the slack rest state fills the path
    mujoco.mj_forward(model, data)
    assert data.act[1] == data.actuator_length[0] and hill.status(data).slack_starts == 1
    data.qvel[0] = -0.2  # the path shortens faster than the CE would: it carries the CE along
    mujoco.mj_forward(model, data)
    st = hill.status(data)
    assert st.ok and st.collapsed == 1 and data.actuator_force[0] == 0.0
    assert data.act_dot[1] == pytest.approx(data.actuator_velocity[0], rel=1e-12)
    data.act[1] = 0.0116  # 0.1 mm longer than the path: taken back within one step
    mujoco.mj_forward(model, data)
    excess = data.act[1] - data.actuator_length[0]
    assert data.act_dot[1] == pytest.approx(data.actuator_velocity[0] - excess / model.opt.timestep, rel=1e-12)
    assert hill.status(data).collapsed == 2 and data.actuator_force[0] == 0.0
    data.act[1] = data.actuator_length[0]
    for v in (0.0, 0.2):  # a resting or lengthening path: the CE lags behind it, no longer carried
        data.qvel[0] = v
        mujoco.mj_forward(model, data)
        assert data.act_dot[1] < data.actuator_velocity[0] and hill.status(data).collapsed == 2


def test_one_step_lengthens_the_ce_by_at_most_the_tendon_s_stretch():
    model = model_of()
    model.opt.integrator, model.opt.timestep = mujoco.mjtIntegrator.mjINT_EULER, 1e-3
    data = mujoco.MjData(model)
    hill = HillMuscles(model)
    muscle = hill.muscle()
    hill.set_equilibrium(data, 0.0)
    data.qpos[0] = 0.02  # the path 2 cm longer at once: F_SEE ~ 300 N, far beyond F_e q F_max
    mujoco.mj_forward(model, data)
    l_ce, l_mtc = data.act[1], data.actuator_length[0]
    q = K.activity(data.act[0], l_ce, muscle.ce.l_ce_opt, *K.pack(muscle)[1:])
    f = hillmj.mtc_forces(muscle, l_ce, l_mtc, 0.0, q)
    stretch = l_mtc - l_ce - muscle.see.l_see0
    assert f.F_SEE > 5 * muscle.ce.f_e * q * muscle.ce.f_max and f.v_CE * 1e-3 > stretch  # the runaway
    assert data.act_dot[1] == pytest.approx(stretch / 1e-3, rel=1e-12)  # the CE yields the stretch, no more
    data.qvel[0] = 0.0
    mujoco.mj_step(model, data)
    assert data.act[1] == pytest.approx(l_mtc - muscle.see.l_see0, rel=1e-12) and hill.status(data).ok


def test_slack_states_solve_the_ce_pee_sde_balance_in_both_implementations():
    rng = np.random.default_rng(7)
    muscle = hillmj.load_muscle("piglet_soleus", activation="start")
    p = K.pack(muscle)[0]
    n = 400
    l_ce = rng.uniform(0.3, 1.6, n) * muscle.ce.l_ce_opt
    l_mtc = l_ce + rng.uniform(0.0, 1.0, n) * muscle.see.l_see0  # a slack tendon
    v_mtc = rng.uniform(-0.3, 0.3, n)
    q = rng.uniform(0.005, 1.0, n)
    f = hillmj.mtc_forces(muscle, l_ce, l_mtc, v_mtc, q)
    assert np.all(f.F_SEE == 0.0)
    np.testing.assert_allclose(f.F_CE + f.F_PEE, f.F_SDE, rtol=1e-9, atol=1e-12 * muscle.ce.f_max)
    for k in range(0, n, 40):
        c = P.force_law(l_ce[k], l_mtc[k], v_mtc[k], q[k], p)
        assert c[0] == pytest.approx(float(f.F_MTC[k]), rel=1e-12, abs=1e-15)
        assert c[1] == pytest.approx(float(f.v_CE[k]), rel=1e-12, abs=1e-15)


def test_an_activation_state_beyond_q_1_relaxes_back_to_the_bound():
    model = model_of()
    data = mujoco.MjData(model)
    hill = HillMuscles(model)
    muscle = hill.muscle()
    hill.set_equilibrium(data, 1.0)
    act = muscle.activation
    u_max = (1.0 - act.q0) ** (1.0 / act.nu)
    data.act[0] = 1.003 * u_max  # where an RK4 step at 1 ms can overshoot to
    data.ctrl[0] = 1.0
    mujoco.mj_forward(model, data)
    assert hill.status(data).ok
    assert data.act_dot[0] == pytest.approx(-act.m * 0.003 * u_max, rel=1e-9)  # back at rate m
    f = hillmj.mtc_forces(muscle, data.act[1], data.actuator_length[0], data.actuator_velocity[0], 1.0)
    assert -data.actuator_force[0] == pytest.approx(float(f.F_MTC), rel=1e-12)  # with q = 1


def test_an_invalid_state_is_frozen_recorded_and_reported():
    model = model_of()
    data = mujoco.MjData(model)
    hill = HillMuscles(model)
    hill.set_equilibrium(data, 0.0)
    data.act[1] = -0.001  # a CE of negative length
    data.time = 0.25
    mujoco.mj_step(model, data)
    assert np.all(np.isfinite(data.act)) and data.actuator_force[0] == 0.0
    st = hill.status(data)
    assert st.code == 2 and st.time == 0.25 and st.state["l_CE [m]"] == -0.001
    with pytest.raises(HillStateError, match=r"'m' became invalid at t = 0.25 s: the CE length is not positive"):
        hill.check(data, " (hint)")
    hill.reset_status(data)
    hill.check(data)
    # the status lives in the data: another MjData of the model is unaffected
    other = mujoco.MjData(model)
    mujoco.mj_step(model, other)
    hill.check(other)


def test_unstable_timestep_is_reported_with_muscle_name_and_time():
    rig = IsometricRig(hillmj.load_muscle("piglet_soleus"), timestep=0.02, integrator="rk4")
    with pytest.raises(hillmj.SimulationError) as info:
        run(rig, hillmj.Isometric(), dt=0.02)
    msg = str(info.value)
    assert re.search(r"Hill muscle 'mtc' became invalid at t = 0\.1[0-9]* s", msg), msg
    assert "timestep 0.02 s" in msg
    cause = info.value.__cause__
    assert isinstance(cause, HillStateError) and cause.muscle == "mtc" and 0.1 <= cause.time <= 0.2
    assert np.all(np.isfinite(rig.data.act)) and np.all(np.isfinite(rig.data.qacc))
    assert info.value.result.t[-1] < cause.time + 1e-12


def test_stimulation_is_clipped_to_ctrlrange_and_unit_range_and_bad_ctrl_counted(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo logs its bad-ctrl warning to MUJOCO_LOG.TXT
    wide = model_of(
        actuators=HILL.format(config="").replace('ctrllimited="true" ctrlrange="0 1"', 'ctrllimited="false"')
    )
    narrow = model_of(actuators=HILL.format(config="").replace('ctrlrange="0 1"', 'ctrlrange="0.2 0.6"'))
    for model, ctrl, sigma in ((wide, 3.0, 1.0), (wide, -1.0, 0.0), (narrow, 0.9, 0.6), (narrow, 0.0, 0.2)):
        data = mujoco.MjData(model)
        hill = HillMuscles(model)
        hill.set_state(data, "m", q=0.3, l_ce=0.014)
        data.ctrl[0] = ctrl
        mujoco.mj_forward(model, data)
        p, kind, a = K.pack(hill.muscle())
        assert data.act_dot[0] == pytest.approx(K.activation_rate(data.act[0], sigma, 0.014, p[K.L_OPT], kind, a))
        assert hill.state(data).sigma == sigma
    data = mujoco.MjData(wide)
    hill = HillMuscles(wide)
    data.ctrl[0] = np.nan
    mujoco.mj_step(wide, data)
    assert hill.status(data).bad_ctrl > 0 and data.warning[mujoco.mjtWarning.mjWARN_BADCTRL].number > 0
    with pytest.raises(
        HillStateError, match=r"'m' became invalid at t = .* its ctrl was not finite in \d+ evaluations"
    ):
        hill.check(data)
    assert np.all(np.isfinite(data.act))


def test_a_disabled_actuator_group_applies_no_force():
    model = model_of(actuators=HILL.format(config="").replace("<plugin ", '<plugin group="2" '))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    assert data.actuator_force[0] < -1.0  # the passive force
    model.opt.disableactuator = 1 << 2
    mujoco.mj_forward(model, data)
    assert data.actuator_force[0] == 0.0


def _many_muscles_xml(setups):
    sites, tendons, acts, ends = [], [], [], []
    for k, (l_mtc, cfg) in enumerate(setups):
        sites.append(f'<site name="o{k}" pos="0 {0.05 * k} 0"/>')
        ends.append(f'<site name="e{k}" pos="{l_mtc!r} {0.05 * k} 0"/>')
        tendons.append(f'<spatial name="t{k}"><site site="o{k}"/><site site="e{k}"/></spatial>')
        acts.append(
            HILL.format(config=config_xml(cfg))
            .replace('name="m"', f'name="m{k}"')
            .replace('tendon="t"', f'tendon="t{k}"')
        )
    return (
        '<mujoco><option timestep="1e-4" integrator="RK4"/><extension><plugin plugin="hillmj.muscle"/></extension>'
        f"<worldbody>{''.join(sites)}{''.join(ends)}</worldbody>"
        f"<tendon>{''.join(tendons)}</tendon><actuator>{''.join(acts)}</actuator></mujoco>"
    )


SIX = [
    (0.88, hillmj.load_muscle("piglet_soleus", activation="start")),
    (0.94, hillmj.load_muscle("piglet_soleus", activation="ch7_zajac")),
    (1.00, hillmj.load_muscle("piglet_soleus", activation="model5b")),
    (1.03, hillmj.load_muscle("piglet_soleus", activation="start", f_max=45.0, l_see0=0.046)),
    (1.06, hillmj.load_muscle("piglet_soleus", activation="model1")),
    (1.00, hillmj.load_muscle("mus01", activation="haeufle")),
]


def test_many_muscles_with_their_own_parameters_each_match_the_reference():
    """Six clamped muscles of one model, each with other parameters, from the plugin's own rest start."""
    xml = _many_muscles_xml([(rel * m.l_mtc_ref, plugin_config(m)) for rel, m in SIX])
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    hill = HillMuscles(model)
    forces = []
    for n in range(1601):
        t = n * 1e-3
        data.ctrl[hill.ctrl_adr] = 1.0 if 0.1 <= t + 1e-9 < 1.1 else 0.0
        mujoco.mj_forward(model, data)
        forces.append(-data.actuator_force[hill.actuator_ids].copy())
        mujoco.mj_step(model, data, nstep=10)
    hill.check(data)
    forces = np.array(forces)
    for k, (rel, muscle) in enumerate(SIX):
        ref = hillmj.simulate(muscle, hillmj.Isometric(l_mtc=rel * muscle.l_mtc_ref))
        rms = np.sqrt(np.mean((forces[:, k] - ref.F_MTC) ** 2)) / muscle.ce.f_max
        assert rms < 1e-4, (k, rms)
    assert len({round(float(f), 3) for f in forces[1000]}) == len(SIX)


def test_rollout_with_one_and_two_threads_is_bit_identical():
    xml = _many_muscles_xml([(rel * m.l_mtc_ref, plugin_config(m)) for rel, m in SIX])
    model = mujoco.MjModel.from_xml_string(xml)
    rng = np.random.default_rng(3)
    nbatch, nstep = 8, 400
    control = np.repeat(rng.uniform(0.0, 1.0, (nbatch, nstep // 50, model.nu)), 50, axis=1)
    data = mujoco.MjData(model)
    mujoco.mj_resetData(model, data)
    size = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    init = np.zeros((nbatch, size))
    for b in range(nbatch):
        mujoco.mj_getState(model, data, init[b], mujoco.mjtState.mjSTATE_FULLPHYSICS)
    one, _ = rollout.rollout(model, [mujoco.MjData(model)], init, control)
    two, _ = rollout.rollout(model, [mujoco.MjData(model) for _ in range(2)], init, control)
    np.testing.assert_array_equal(one, two)
    assert np.all(np.isfinite(one)) and np.ptp(one[:, -1, :], axis=0).max() > 0  # the batches differ


def _bank_xml(n, shared, config=""):
    """n muscles, each pulling a 0.1 kg mass on its own vertical slide, in one shared instance or one each."""
    units = "".join(
        f'<site name="o{k}" pos="{0.05 * k} 0 0"/><body pos="{0.05 * k} 0 -0.0615"><joint type="slide" axis="0 0 1"/>'
        f'<geom size="0.005" mass="0.1"/><site name="e{k}"/></body>'
        for k in range(n)
    )
    tendons = "".join(f'<spatial name="t{k}"><site site="o{k}"/><site site="e{k}"/></spatial>' for k in range(n))
    acts = "".join(
        f'<plugin name="m{k}" plugin="hillmj.muscle" instance="{"all" if shared else f"i{k}"}" tendon="t{k}" '
        'actdim="2" dyntype="user" ctrllimited="true" ctrlrange="0 1"/>'
        for k in range(n)
    )
    names = ["all"] if shared else [f"i{k}" for k in range(n)]
    instances = "".join(f'<instance name="{name}">{config}</instance>' for name in names)
    return (
        f'<mujoco><option timestep="1e-4" integrator="RK4"/><extension><plugin plugin="hillmj.muscle">{instances}'
        f"</plugin></extension><worldbody>{units}</worldbody><tendon>{tendons}</tendon><actuator>{acts}</actuator></mujoco>"
    )


def _bank_of(muscles, shared):
    """:func:`_bank_xml`'s units with muscles of their own: one instance with per-actuator values, or one each."""
    xml = _bank_xml(len(muscles), shared)
    configs = [plugin_config(muscles)] if shared else [plugin_config(m) for m in muscles]
    for k, cfg in enumerate(configs):
        name = "all" if shared else f"i{k}"
        xml = xml.replace(
            f'<instance name="{name}"></instance>', f'<instance name="{name}">{config_xml(cfg)}</instance>'
        )
    return xml


def _per_actuator_muscles(mixed, activation="start", exponents=None):
    """Seven muscles with parameters of their own (:func:`_varied`). Of one activation model and one
    preset's exponents (mixed=False: the piglet's, or mus01's nu_asc, nu_des given as ``exponents``:
    an evaluation with the kinds compiled in, all in pairs), or (mixed=True) pairs with Zajac and
    Hatze's two forms in their lanes, a pair of other power kinds (one at a time) and an eccentric
    branch off; the seventh muscle alone."""
    rng = np.random.default_rng(31)
    piglet = hillmj.load_muscle("piglet_soleus", activation=activation)
    if exponents:
        piglet = replace(piglet, ce=replace(piglet.ce, nu_asc=exponents[0], nu_des=exponents[1]))
    if not mixed:
        return [_varied(rng, piglet, eccentric=1.0) for _ in range(7)]
    zajac = hillmj.load_muscle("piglet_soleus", activation="ch7_zajac")
    gamma = hillmj.load_muscle("piglet_soleus", hatze_form="gamma")
    general = replace(piglet, ce=replace(piglet.ce, nu_des=2.7))
    model1 = hillmj.load_muscle("piglet_soleus", activation="model1")  # Zajac, no eccentric branch
    return [_varied(rng, m, eccentric=1.0) for m in (piglet, zajac, gamma, piglet, general, model1, piglet)]


def _bank_control(n):
    """6000 steps of random stimulation per muscle: blocks of 20 ms, half of them off."""
    rng = np.random.default_rng(8)
    blocks = rng.uniform(0.0, 1.0, (30, n)) * (rng.random((30, n)) < 0.5)
    return np.repeat(blocks, 200, axis=0)


def _bank_trajectory(model, data, control, act_writes=None):
    """(qpos, qvel, act, force) after every step under ``control``; act_writes {step: (index, value)}."""
    traj = []
    for k, ctrl in enumerate(control):
        data.ctrl[:] = ctrl
        if act_writes and k in act_writes:
            data.act[act_writes[k][0]] = act_writes[k][1]
        mujoco.mj_step(model, data)
        traj.append(np.concatenate([data.qpos, data.qvel, data.act, data.actuator_force]))
    return np.array(traj)


# banks as (one shared instance, one instance each): five muscles of one config, or seven with their own
BANKS = {
    "preset-hatze": lambda shared: _bank_xml(5, shared),
    "preset-zajac": lambda shared: _bank_xml(5, shared, config_xml({"activation": "zajac"})),
    "general-exponents": lambda shared: _bank_xml(5, shared, config_xml({"nu_des": 2.7, "nu_pee": 2.2})),
    "per-actuator-preset": lambda shared: _bank_of(_per_actuator_muscles(False), shared),
    "per-actuator-mus01-kinds-hatze": lambda shared: _bank_of(
        _per_actuator_muscles(False, exponents=(3.0, 1.5)), shared
    ),
    "per-actuator-mus01-kinds-zajac": lambda shared: _bank_of(
        _per_actuator_muscles(False, "ch7_zajac", exponents=(3.0, 1.5)), shared
    ),
    "per-actuator-mixed": lambda shared: _bank_of(_per_actuator_muscles(True), shared),
}
BANK_CONFIGS = pytest.mark.parametrize("bank", list(BANKS))


@BANK_CONFIGS
def test_a_shared_instance_steps_its_muscles_in_pairs_bit_identically_to_one_instance_each(bank):
    """Five or seven muscles (pairs and one alone) under their own random stimulation, in one instance: the
    same trajectory, to the last bit, as one instance per muscle, which evaluates one muscle at a time;
    with one config for all and with parameters per actuator; the muscles lengthen eccentrically and
    shorten, and an invalid state in one muscle of a pair is contained."""
    runs = []
    for shared in (True, False):
        model = mujoco.MjModel.from_xml_string(BANKS[bank](shared))
        assert model.nplugin == (1 if shared else model.nu)
        n = model.nu
        data = mujoco.MjData(model)
        hill = HillMuscles(model)
        # muscle 3 (a pair's second) invalid from step 4500
        traj = _bank_trajectory(model, data, _bank_control(n), {4500: (hill.act_adr[3] + 1, -1.0)})
        runs.append((traj, [hill.status(data, f"m{k}") for k in range(n)], hill.parameter_table()))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    status, alone = runs[0][1], runs[1][1]
    assert [s.code for s in status] == [s.code for s in alone] == [0, 0, 0, 2] + [0] * (n - 4)
    assert sum(s.eccentric for s in status[:2]) > 0 and sum(s.eccentric for s in status[2:]) > 0
    assert np.ptp(runs[0][0][-1, 2 * n + 1 : 4 * n : 2]) > 0  # the muscles' l_CE differ
    # both layouts hold the same parameters per actuator, different ones where the bank has them
    np.testing.assert_array_equal(runs[0][2][0], runs[1][2][0])
    np.testing.assert_array_equal(runs[0][2][1], runs[1][2][1])
    assert (np.ptp(runs[0][2][0][:, K.F_MAX]) > 0) == bank.startswith("per-actuator")


@pytest.mark.parametrize(
    "activation, exponents",
    [("start", None), ("ch7_zajac", None), ("start", (3.0, 1.5)), ("ch7_zajac", (3.0, 1.5)), ("start", (3.3, 2.7))],
    ids=["piglet-hatze", "piglet-zajac", "mus01-kinds-hatze", "mus01-kinds-zajac", "general"],
)
def test_one_instance_of_muscles_with_their_own_parameters_evaluates_each_as_the_kernels(activation, exponents):
    """Eight clamped muscles of one kind (each kind with its own compiled evaluation but the general one),
    parameters of their own, in one instance: force and both rates of each the kernels' at its state, on
    both limbs of F_isom, tendons in the toe and the linear zone, shortening and lengthening."""
    rng = np.random.default_rng(41)
    muscles = list(_per_actuator_muscles(False, activation, exponents)) + [
        _varied(rng, hillmj.load_muscle("piglet_soleus", activation=activation))
    ]
    if exponents:
        muscles[-1] = replace(muscles[-1], ce=replace(muscles[-1].ce, nu_asc=exponents[0], nu_des=exponents[1]))
    l_ce = [m.ce.l_ce_opt * (0.8 if k % 2 else 1.15) for k, m in enumerate(muscles)]
    stretch = [(0.5 if k % 4 < 2 else 1.3) * m.see.delta_u_nll for k, m in enumerate(muscles)]
    l_mtc = [lc + m.see.l_see0 * (1 + s) for lc, m, s in zip(l_ce, muscles, stretch)]
    units = "".join(
        f'<site name="o{k}" pos="0 {0.05 * k} 0"/><body pos="{x!r} {0.05 * k} 0"><joint type="slide" axis="1 0 0"/>'
        f'<geom size="0.005" mass="0.1"/><site name="e{k}"/></body>'
        for k, x in enumerate(l_mtc)
    )
    tendons = "".join(f'<spatial name="t{k}"><site site="o{k}"/><site site="e{k}"/></spatial>' for k in range(8))
    acts = "".join(
        f'<plugin name="m{k}" plugin="hillmj.muscle" instance="all" tendon="t{k}" actdim="2" dyntype="user"/>'
        for k in range(8)
    )
    model = mujoco.MjModel.from_xml_string(
        f'<mujoco><option timestep="1e-4"/><extension><plugin plugin="hillmj.muscle"><instance name="all">'
        f"{config_xml(plugin_config(muscles))}</instance></plugin></extension><worldbody>{units}</worldbody>"
        f"<tendon>{tendons}</tendon><actuator>{acts}</actuator></mujoco>"
    )
    data = mujoco.MjData(model)
    hill = HillMuscles(model)
    sigma = rng.uniform(0.2, 0.9, 8)
    data.ctrl[:] = sigma
    data.qvel[:] = [0.02 if k % 3 else -0.05 for k in range(8)]
    for k in range(8):
        hill.set_state(data, f"m{k}", q=rng.uniform(0.3, 0.9), l_ce=l_ce[k])
    mujoco.mj_forward(model, data)
    branches = set()
    for k, muscle in enumerate(muscles):
        p, kind, a = K.pack(muscle)
        adr = hill.act_adr[k]
        f = hill.forces(data, f"m{k}")
        assert -data.actuator_force[k] == pytest.approx(float(f.F_MTC), rel=1e-12), k
        assert data.act_dot[adr + 1] == pytest.approx(float(f.v_CE), rel=1e-12), k
        rate = K.activation_rate(data.act[adr], sigma[k], l_ce[k], p[K.L_OPT], kind, a)
        assert data.act_dot[adr] == pytest.approx(rate, rel=1e-12), k
        branches.add(float(f.v_CE) > 0)
    assert branches == {False, True}


@pytest.fixture(scope="module")
def sse2_plugin(tmp_path_factory):
    """The plugin compiled with the shipped build's compiler flags (``_build.CFLAGS``) but without the AVX
    clone of its evaluation, registered as ``hm_sse2`` in this process. Skips where the shipped
    library would not run its AVX clone (no clone built, or a CPU without AVX): there the two builds
    would run the same code and the comparison would test nothing."""
    if shutil.which("gcc") is None:
        pytest.skip("no gcc")
    if b"cb_act_dot.avx" not in Path(PLUGIN_LIBRARY).read_bytes():
        pytest.skip("the shipped library has no AVX clone (not x86-64 with glibc and GCC/clang target_clones)")
    if " avx " not in f" {Path('/proc/cpuinfo').read_text().replace(chr(10), ' ')} ":
        pytest.skip("this CPU has no AVX: the shipped library runs its SSE2 code too")
    from hillmj.mujoco.plugin import _build

    lib = tmp_path_factory.mktemp("sse2") / "libhm_sse2.so"
    cmd = _build.gcc_command(
        Path(P.__file__).parent, Path(mujoco.__file__).parent, mujoco.__version__, lib, "hm_sse2", ["-DHM_AVX_CLONES="]
    )
    built = subprocess.run(cmd, capture_output=True, text=True)
    if built.returncode:
        pytest.fail(f"compiling the SSE2 build failed:\n{built.stderr}")
    mujoco.mj_loadPluginLibrary(str(lib))
    return "hm_sse2"


@BANK_CONFIGS
def test_the_build_without_the_avx_clone_steps_bit_identically(bank, sse2_plugin):
    """Where the CPU has AVX, the shipped library evaluates muscles in its AVX clone; compiled without
    it (SSE2 only) the plugin must give the same trajectory to the last bit: both perform the same
    IEEE operations in the same order. Muscle 3 (a pair's second) turns invalid half way, so the
    pairs' mixed path runs too."""
    runs, writes = [], None
    for name in ("hillmj.muscle", sse2_plugin):
        model = mujoco.MjModel.from_xml_string(BANKS[bank](True).replace('"hillmj.muscle"', f'"{name}"'))
        n = model.nu
        writes = writes or {4500: (HillMuscles(model).act_adr[3] + 1, -1.0)}  # the same layout in both
        data = mujoco.MjData(model)
        runs.append((_bank_trajectory(model, data, _bank_control(n), writes), data.plugin_state.copy()))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
    valid = [k for k in range(n) if k != 3]
    assert np.ptp(runs[0][0][-1, 2 * n + 1 : 4 * n : 2][valid]) > 0  # the valid muscles' l_CE differ
    assert runs[0][1].reshape(n, -1)[3, 0] != 0 and not runs[0][1].reshape(n, -1)[valid, 0].any()


def test_two_datas_stepped_alternately_stay_independent():
    model = mujoco.MjModel.from_xml_string(_many_muscles_xml([(r * m.l_mtc_ref, plugin_config(m)) for r, m in SIX[:2]]))

    def trajectory(data, sigma, steps):
        out = []
        for k in range(steps):
            data.ctrl[:] = sigma(k)
            mujoco.mj_step(model, data)
            out.append(np.concatenate([data.act, data.actuator_force]))
        return np.array(out)

    def s1(k):
        return 1.0 if k >= 200 else 0.0

    def s2(k):
        return 0.6 if 500 <= k < 2000 else 0.1

    alone1 = trajectory(mujoco.MjData(model), s1, 2500)
    alone2 = trajectory(mujoco.MjData(model), s2, 2500)
    d1, d2 = mujoco.MjData(model), mujoco.MjData(model)
    inter1, inter2 = [], []
    for k in range(2500):
        inter1.append(trajectory(d1, lambda _, k=k: s1(k), 1)[0])
        inter2.append(trajectory(d2, lambda _, k=k: s2(k), 1)[0])
    np.testing.assert_array_equal(np.array(inter1), alone1)
    np.testing.assert_array_equal(np.array(inter2), alone2)
    assert np.abs(alone1[-1] - alone2[-1]).max() > 1e-3


def test_a_shared_instance_serves_each_actuator_with_its_own_status():
    model = mujoco.MjModel.from_xml_path(str(hillmj.models.path("antagonist")))
    hill = HillMuscles(model)
    assert hill.instance_ids[0] == hill.instance_ids[1] and hill.muscle("flexor").name == "mus01"
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    data.act[hill.act_adr[1] + 1] = -1.0  # the extensor's CE of negative length
    data.time = 0.5
    mujoco.mj_forward(model, data)
    assert hill.status(data, "flexor").ok and hill.status(data, "extensor").code == 2
    with pytest.raises(HillStateError, match="'extensor' became invalid at t = 0.5 s"):
        hill.check(data)


# ------------------------------------------------------------------------------------------
# loading, and hosts without hillmj


def test_load_is_idempotent_and_the_library_is_where_mujoco_s_bindings_take_it():
    assert P.load() is P.load() and P.plugin_slot() >= 0
    # a str, as mj_loadPluginLibrary takes it (loading it again registers nothing twice)
    assert isinstance(PLUGIN_LIBRARY, str) and Path(PLUGIN_LIBRARY).is_file()
    mujoco.mj_loadPluginLibrary(PLUGIN_LIBRARY)
    assert Path(PLUGIN_LIBRARY).parent.name.startswith(f"mujoco-{mujoco.__version__}-")
    # for hosts outside Python: the path of the build for the running MuJoCo
    proc = subprocess.run([sys.executable, "-m", "hillmj.mujoco.plugin"], capture_output=True, text=True, check=True)
    assert proc.stdout.strip() == PLUGIN_LIBRARY


# plain MuJoCo steps the shipped isometric rig at model_path with sigma = 1 on [0.1, 1.1) s for 1.6 s,
# the force sampled every 10 steps into out (the samples of _reference_isometric)
STEP_ISOMETRIC = r"""
m = mujoco.MjModel.from_xml_path(model_path)
d = mujoco.MjData(m)
out = []
for n in range(16001):
    t = n * m.opt.timestep
    d.ctrl[0] = 1.0 if 0.1 - 1e-12 <= t < 1.1 - 1e-12 else 0.0
    if n % 10 == 0:
        mujoco.mj_forward(m, d)
        out.append(-float(d.actuator_force[0]))
    if n < 16000:
        mujoco.mj_step(m, d)
"""

PLAIN = (
    r"""
import json, sys
sys.modules["hillmj"] = None  # this process must not use hillmj: mujoco's entry point for it fails
import warnings
warnings.simplefilter("ignore")  # mujoco says so ("Failed to load mujoco plugin entry point hillmj")
import mujoco
assert "hillmj.mujoco" not in sys.modules
mujoco.mj_loadPluginLibrary(sys.argv[1])
model_path = sys.argv[2]
"""
    + STEP_ISOMETRIC
    + r"""
print(json.dumps({"force": out, "warnings": int(sum(w.number for w in d.warning))}))
"""
)


def _reference_isometric():
    muscle = hillmj.load_muscle("piglet_soleus", activation="start")
    return muscle, hillmj.simulate(muscle, hillmj.Isometric(l_mtc_rel=1.0), dt=1e-3)


def test_plain_mujoco_in_python_runs_the_shipped_isometric_rig_like_the_reference(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-c", PLAIN, str(PLUGIN_LIBRARY), str(hillmj.models.path("isometric"))],
        capture_output=True, text=True, cwd=tmp_path, timeout=300, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    muscle, ref = _reference_isometric()
    rms = np.sqrt(np.mean((np.array(out["force"]) - ref.F_MTC) ** 2)) / muscle.ce.f_max
    assert out["warnings"] == 0 and rms < 0.005 * 0.01, rms  # within 0.005 % F_max (bar: 0.5 %)


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_a_c_host_loads_the_plugin_and_reproduces_the_reference(tmp_path):
    root = Path(mujoco.__file__).parent
    lib = next(root.glob("libmujoco.so.*"))
    exe = tmp_path / "plugin_host"
    subprocess.run(
        ["gcc", "-O1", str(TESTS / "plugin_host.c"), "-I", str(root / "include"), "-L", str(root), f"-l:{lib.name}",
         f"-Wl,-rpath,{root}", "-lm", "-o", str(exe)],
        check=True, capture_output=True,
    )  # fmt: skip
    proc = subprocess.run(
        [str(exe), str(PLUGIN_LIBRARY), str(hillmj.models.path("isometric")), "1.6", "0.001", "0.1", "1.1"],
        capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    rows = np.array([line.split() for line in proc.stdout.strip().splitlines()], dtype=float)
    muscle, ref = _reference_isometric()
    np.testing.assert_allclose(rows[:, 0], ref.t, atol=1e-9)
    rms = np.sqrt(np.mean((rows[:, 1] - ref.F_MTC) ** 2)) / muscle.ce.f_max
    assert rows[:, 2].max() == 0 and rms < 0.005 * 0.01, rms


# ------------------------------------------------------------------------------------------
# one message for a model the plugin refuses

WRONG_ACTDIM = r"""
import sys
import mujoco
import hillmj.mujoco  # registers the shipped plugin, as a user's script does
try:
    mujoco.MjModel.from_xml_string(sys.stdin.read())
except ValueError as exc:
    print(exc)
else:
    print("compiled")
"""


def test_a_wrong_actdim_is_one_message_naming_the_actuator():
    """A fresh process compiling a Hill actuator with actdim="1": the compiler's error is the shape
    check's message once, without the "plugin->init failed" MuJoCo prints when init refuses the
    instance (then with the message twice)."""
    act = HILL.replace('name="m"', 'name="soleus"').replace('actdim="2"', 'actdim="1"').format(config="")
    proc = subprocess.run(
        [sys.executable, "-c", WRONG_ACTDIM], input=BASE.format(instances="", actuators=act),
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    said = proc.stdout + proc.stderr
    assert "plugin->init failed" not in said, said
    assert said.count('has actdim="1"') == 1, said
    assert "actuator 'soleus' has actdim=\"1\", expected 2" in said, said


@pytest.mark.parametrize(
    "actuator, instances, message",
    [
        (HILL.replace('tendon="t"', 'joint="x"'), "", "acts on a transmission of type 0 instead of a tendon"),
        (HILL.replace('dyntype="user"', 'dyntype="filter"'), "", "has a MuJoCo dyntype"),
        (HILL.replace('ctrllimited="true"', 'gear="2" ctrllimited="true"'), "", 'has gear "2 0 0 0 0 0"'),
        (HILL.replace('ctrllimited="true"', 'actlimited="true" actrange="0 1" ctrllimited="true"'), "", "actlimited"),
        (HILL, '<instance name="spare"/>', "instance 'spare': no actuator uses this instance"),
        (HILL.replace('actdim="2"', 'actdim="4"'), "", 'has actdim="4", expected 2'),
        (HILL.replace('actdim="2"', 'actdim="3"'), "", 'has actdim="3", which is for a rigid tendon'),
    ],
)
def test_every_refused_shape_is_the_compilers_one_error(actuator, instances, message):
    with pytest.raises(ValueError) as info:
        model_of(actuators=actuator.format(config=""), instances=instances)
    said = str(info.value)
    assert "plugin->init failed" not in said and said.count(message) == 1, said
