"""Forward sensitivities (Eqs 3.9, 3.12, 4.3-4.5) against central finite differences on every contraction mode."""

import numpy as np
import pytest

import hillmj
from hillmj.sensitivity.local import (
    finite_difference_sensitivities,
    forward_sensitivities,
    resolve_parameters,
    second_order_sensitivities,
)
from hillmj.sensitivity.tables import chapter5_muscle


def _normalised_error(fwd, fd, outputs):
    """max over t and λ of |S - S_fd|·|λ|/max|y|: the error of the normalised sensitivity."""
    worst = {}
    for out in outputs:
        scale = max(np.nanmax(np.abs(fwd.values[out])), 1e-300)
        e = np.abs(fwd.sensitivity(out) - fd.sensitivity(out)) * np.abs(fwd.parameter_values)[None, :] / scale
        worst[out] = float(np.nanmax(e))
    return worst


START = chapter5_muscle()
ZAJAC = hillmj.load_muscle("piglet_soleus", activation="model3", l_mtc_ref=0.06155)
GAMMA = hillmj.load_muscle("piglet_soleus", activation="start", hatze_form="gamma", l_mtc_ref=0.06155)

CASES = [
    (START, hillmj.Isometric(l_mtc_rel=0.94), ("F_MTC", "l_CE", "q")),
    (START, hillmj.Isometric(l_mtc_rel=1.06), ("F_MTC", "l_CE", "q")),
    # isotonic: the load is reached (state event), the ramp starts (fixed time), the MTC lands on the stop
    (START, hillmj.Isotonic(load=8.0), ("F_MTC", "l_CE", "q", "l_MTC")),
    (ZAJAC, hillmj.Isotonic(load=18.0), ("F_MTC", "l_CE", "q", "l_MTC")),
    # quick release from the σ = 1 equilibrium; 200 g lets the SEE go slack
    (START, hillmj.QuickRelease(mass=0.6), ("F_MTC", "l_CE", "q", "l_MTC", "v_MTC")),
    (ZAJAC, hillmj.QuickRelease(mass=0.2), ("F_MTC", "l_CE", "q", "l_MTC", "v_MTC")),
    # lift-off (state event), and touchdown with the jump of v_CE when the stimulation ends
    (START, hillmj.Concentric(mass=0.4, stimulation=hillmj.Stimulation.pulse(0.1, 0.3), t_span=(0.0, 0.8)),
     ("F_MTC", "l_CE", "q", "l_MTC", "v_MTC")),
    (GAMMA, hillmj.Concentric(mass=0.1), ("F_MTC", "l_CE", "q", "l_MTC", "v_MTC")),
]  # fmt: skip


@pytest.mark.parametrize("muscle,protocol,outputs", CASES, ids=lambda x: getattr(x, "mode", None) or "")
def test_forward_matches_central_differences(muscle, protocol, outputs):
    fwd = forward_sensitivities(muscle, protocol, rtol=1e-10)
    fd = finite_difference_sensitivities(muscle, protocol)
    assert fwd.parameter_names == muscle.parameter_names
    errors = _normalised_error(fwd, fd, outputs)
    assert max(errors.values()) < 2e-4, errors
    # the comparison is not vacuous: the sensitivities are large somewhere
    assert np.nanmax(np.abs(fwd.normalised("F_MTC", floor=0.3))) > 1.0


def test_events_carry_jumps():
    protocol = CASES[6][1]
    fwd = forward_sensitivities(START, protocol, ["l_see0", "d_se"], rtol=1e-10)
    kinds = [e.description.split(":")[0] for e in fwd.trajectory.events]
    assert kinds == ["lift-off", "touchdown on the table"]
    # touchdown time moves with the parameters: compare dt_e/dλ with the event times of perturbed runs
    h = 1e-6
    for j, name in enumerate(fwd.parameter_names):
        v = START.get(name)
        t_up = hillmj.simulate(START.with_parameters(**{name: v * (1 + h)}), protocol, rtol=1e-12).events[1].t
        t_dn = hillmj.simulate(START.with_parameters(**{name: v * (1 - h)}), protocol, rtol=1e-12).events[1].t
        assert fwd.event_time_sensitivities[1, j] == pytest.approx((t_up - t_dn) / (2 * h * v), rel=1e-4)


@pytest.mark.parametrize("muscle", [START, ZAJAC], ids=["hatze", "zajac"])
def test_fixed_initial_state_matches_central_differences(muscle):
    # away from an equilibrium: at one, v_CE = 0 is the kink of F_CE(v) and S is one-sided
    protocol = hillmj.Isometric(l_mtc_rel=0.97)
    l_mtc = protocol.initial_length(muscle)
    y0 = (0.3, 0.0135, l_mtc, 0.0)
    fwd = forward_sensitivities(muscle, protocol, initial="fixed", initial_state=y0, rtol=1e-10)
    fd = finite_difference_sensitivities(muscle, protocol, initial="fixed", initial_state=y0)
    assert max(_normalised_error(fwd, fd, ("F_MTC", "l_CE", "q")).values()) < 2e-4
    # S(0) = 0 for the physical state (the literal Eq 3.9) ...
    assert np.all(fwd.sensitivity("l_CE")[0] == 0.0) and np.all(fwd.sensitivity("q")[0] == 0.0)
    # ... while the recomputed equilibrium moves with the static parameters (MODEL.md §4H)
    eq = forward_sensitivities(muscle, protocol, ["l_see0", "l_pee0_rel"], rtol=1e-10)
    assert np.all(np.abs(eq.sensitivity("l_CE")[0]) > 1e-3)


def test_fixed_state_at_an_equilibrium_is_one_sided():
    """At v_CE = 0 a parameter change sends the CE eccentric one way and concentric the other."""
    protocol = hillmj.Isometric(l_mtc_rel=0.97, t_span=(0.0, 0.1))
    fwd = forward_sensitivities(START, protocol, ["l_see0"], initial="fixed", rtol=1e-10)
    fd = finite_difference_sensitivities(START, protocol, ["l_see0"], initial="fixed")
    one_sided = [
        (hillmj.simulate(START.with_parameters(l_see0=START.see.l_see0 * (1 + k * 1e-5)), protocol, rtol=1e-12,
                         initial_state=(fwd.values["q"][0], fwd.values["l_CE"][0], protocol.initial_length(START), 0))
         .l_CE[-1] - fwd.values["l_CE"][-1]) / (k * 1e-5 * START.see.l_see0)
        for k in (1, -1)
    ]  # fmt: skip
    assert abs(one_sided[0] - one_sided[1]) > 0.1 * abs(one_sided[1])  # a kink in λ
    assert fd.sensitivity("l_CE")[-1, 0] == pytest.approx(np.mean(one_sided), rel=1e-3)
    assert min(abs(fwd.sensitivity("l_CE")[-1, 0] - s) for s in one_sided) < 1e-2 * abs(one_sided[1])


def test_equilibrium_sensitivity_is_the_implicit_function_theorem():
    protocol = hillmj.QuickRelease(mass=0.6)  # starts from the σ = 1 equilibrium
    names = ("l_see0", "delta_u_nll", "f_max", "rho_c", "nu", "l_rho")
    fwd = forward_sensitivities(START, protocol, names)
    for j, name in enumerate(names):
        v = START.get(name)
        h = 1e-6 * v
        up = hillmj.find_equilibrium(START.with_parameters(**{name: v + h}), protocol.initial_length(START), 1.0)
        dn = hillmj.find_equilibrium(START.with_parameters(**{name: v - h}), protocol.initial_length(START), 1.0)
        assert fwd.sensitivity("l_CE")[0, j] == pytest.approx((up.l_ce - dn.l_ce) / (2 * h), rel=1e-5, abs=1e-12)
        assert fwd.sensitivity("q")[0, j] == pytest.approx((up.q - dn.q) / (2 * h), rel=1e-5, abs=1e-12)


def test_initial_conditions_as_parameters():
    """Eq 3.12: S(0) = 1 for the initial condition itself, then the homogeneous equation."""
    protocol = hillmj.Isometric(l_mtc_rel=1.0)
    y0 = np.array([0.3, 0.0140, protocol.initial_length(START), 0.0])
    fwd = forward_sensitivities(
        START, protocol, ["q_init", "l_ce_init", "m"], initial="fixed", initial_state=y0, rtol=1e-11
    )
    assert fwd.sensitivity("q", "q_init")[0] == pytest.approx(1.0)
    assert fwd.sensitivity("l_CE", "l_ce_init")[0] == pytest.approx(1.0)
    for j, k in ((0, 0), (1, 1)):
        h = 1e-4 * y0[k]
        yp, ym = y0.copy(), y0.copy()
        yp[k] += h
        ym[k] -= h
        up = hillmj.simulate(START, protocol, initial_state=yp, rtol=1e-12).F_MTC
        dn = hillmj.simulate(START, protocol, initial_state=ym, rtol=1e-12).F_MTC
        fd = (up - dn) / (2 * h)
        np.testing.assert_allclose(fwd.sensitivity("F_MTC")[:, j], fd, atol=1e-4 * np.abs(fd).max())
    # the memory of the initial state is lost (the thesis' observation for S̃_q0 in Ch 3)
    assert abs(fwd.normalised("F_MTC")[-1, 0]) < 1e-3 * np.abs(fwd.normalised("F_MTC")[:, 0]).max()


def test_sensitivity_of_hatze_q_init_at_q0_is_refused():
    protocol = hillmj.Isometric()
    eq = hillmj.find_equilibrium(START, protocol.initial_length(START), 0.0)
    with pytest.raises(ValueError, match="not Lipschitz"):
        forward_sensitivities(
            START, protocol, ["q_init"], initial="fixed", initial_state=eq.state * [0, 1, 1, 1] + [eq.q, 0, 0, 0]
        )


def test_second_order_is_symmetric_and_matches_differences():
    protocol = hillmj.Isometric(l_mtc_rel=0.94, t_span=(0.0, 0.4))
    t, r, names = second_order_sensitivities(START, protocol, ["m", "b_rel0"], normalised=False)
    np.testing.assert_allclose(r[:, 0, 1], r[:, 1, 0])
    v = START.get("m")
    h = 1e-3 * v
    f = [hillmj.simulate(START.with_parameters(m=v + k * h), protocol, rtol=1e-12).F_MTC for k in (-1, 0, 1)]
    d2 = (f[2] - 2 * f[1] + f[0]) / h**2
    np.testing.assert_allclose(r[:, 0, 0], d2, atol=2e-3 * np.abs(d2).max())


def test_normalisation_and_linf():
    fwd = forward_sensitivities(START, hillmj.Isometric(l_mtc_rel=0.94), ["f_max", "m"])
    s = fwd.sensitivity("F_MTC")
    expected = s * np.array([START.ce.f_max, START.activation.m]) / fwd.values["F_MTC"][:, None]
    np.testing.assert_allclose(fwd.normalised("F_MTC"), expected)
    np.testing.assert_allclose(fwd.linf("F_MTC"), np.abs(expected).max(axis=0))
    floor = 5.0
    masked = fwd.normalised("F_MTC", floor=floor)
    assert np.all(np.isnan(masked[fwd.values["F_MTC"] <= floor]))
    cols = fwd.as_columns("F_MTC")
    assert set(cols) == {"time_s", "F_MTC", "S_norm_f_max", "S_norm_m"}


@pytest.mark.parametrize(
    "names,match",
    [
        (["f_mux"], "unknown parameter name 'f_mux'"),
        ([], "empty parameter subset"),
        (["m", "m"], "given twice"),
        (["tau"], "unknown parameter name 'tau'"),  # a Zajac parameter on a Hatze muscle
    ],
)
def test_bad_parameter_names(names, match):
    with pytest.raises(ValueError, match=match):
        resolve_parameters(START, names)


def test_groups_and_invalid_options():
    assert resolve_parameters(START, ["Hatze"]) == ("q0", "l_rho", "rho_c", "m", "nu")
    with pytest.raises(ValueError, match="initial-condition parameters"):
        forward_sensitivities(START, "isometric", ["q_init"])
    with pytest.raises(ValueError, match="initial = 'frozen'"):
        forward_sensitivities(START, "isometric", ["m"], initial="frozen")
    with pytest.raises(ValueError, match="output 'F_XYZ'"):
        forward_sensitivities(START, "isometric", ["m"]).normalised("F_XYZ")
