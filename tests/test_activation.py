"""Activation dynamics: closed forms, the semi-stable point q0, and the two Hatze forms."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import hillmj
from hillmj import kernels as K
from hillmj.stability import hatze_equilibria, zajac_equilibrium


def test_zajac_equilibrium_fig_2_1():
    eq = zajac_equilibrium(0.5, 0.8, 0.01, 1 / 40)
    assert eq.q == pytest.approx(0.5600, abs=5e-5)  # MODEL.md §4A (thesis prints 0.556, which is q0 = 0)
    assert eq.slope == pytest.approx(-36.36, abs=0.01)
    assert eq.kind == "stable"
    assert zajac_equilibrium(0.5, 0.8, 1e-12, 1 / 40).q == pytest.approx(0.5556, abs=5e-5)


def test_hatze_equilibria_fig_2_3():
    # σ 0.1, ν 3, m 11, ρ_c 9 at l_rel = 1 (so ρ = ρ_c), q0 0.001
    eqs = {e.kind: e for e in hatze_equilibria(0.1, 9.0, 3.0, 11.0, 0.001)}
    assert eqs["stable"].q == pytest.approx(0.422209, abs=1e-6)
    assert eqs["stable"].slope == pytest.approx(-11.0, rel=1e-9)  # -m
    assert eqs["unstable"].q == 1.0 and eqs["unstable"].slope == pytest.approx(33.0, rel=1e-9)  # +νm
    assert eqs["semi-stable"].q == 0.001 and np.isnan(eqs["semi-stable"].slope)
    passive = hatze_equilibria(0.0, 9.0, 3.0, 11.0, 0.001)
    assert passive[0].kind == "stable" and passive[0].slope == pytest.approx(-33.0)  # -νm at σ = 0


def test_zajac_closed_form_solution_matches_integration():
    """β = 1, q0 → the simplified Eq 3.17 with solution 3.18."""
    m = hillmj.load_muscle("piglet_soleus", activation="model1")
    p, kind, a = K.pack(m)
    a[K.Q0] = 1e-12
    tau, sigma, q_init = 1 / 40, 1.0, 0.05
    sol = solve_ivp(lambda t, y: [K.activation_rate(y[0], sigma, 0.015, 0.015, kind, a)], (0, 0.1), [q_init],
                    rtol=1e-12, atol=1e-14, dense_output=True)  # fmt: skip
    t = np.linspace(0, 0.1, 50)
    exact = sigma * (1 - np.exp(-t / tau)) + q_init * np.exp(-t / tau)
    np.testing.assert_allclose(sol.sol(t)[0], exact, rtol=1e-8)


@pytest.mark.parametrize("form", ["compact", "gamma"])
def test_starting_exactly_at_q0_does_not_freeze(form):
    m = hillmj.load_muscle("piglet_soleus", activation="start", hatze_form=form)
    r = hillmj.simulate(m, "isometric")
    assert r.q[0] == m.activation.q0  # the passive equilibrium is q0 exactly
    on = (r.t > 0.3) & (r.t < 1.1)
    assert r.q[on].min() > 0.95  # activated to q3* ≈ 0.98
    assert r.F_MTC.max() > 25.0


def test_compact_u_form_equals_literal_compact_ode_away_from_q0():
    """hillmj integrates Eq 3.5 in u = (q-q0)^(1/ν); for q > q0 it is the same ODE."""
    a = np.zeros(K.N_ACT)
    a[K.Q0], a[K.L_RHO], a[K.RHO_C], a[K.M_HATZE], a[K.NU_HATZE] = 0.005, 2.9, 7.24, 10.0, 3.0
    for sigma, q_init in [(1.0, 0.05), (0.1, 0.2), (0.4, 0.9), (0.0, 0.5)]:
        ref = solve_ivp(lambda t, y: [K.compact_rate_q(y[0], sigma, 1.0, a)], (0, 0.5), [q_init], rtol=1e-12,
                        atol=1e-14, dense_output=True)  # fmt: skip
        u0 = K.state_from_activity(q_init, 0.015, 0.015, K.HATZE_COMPACT, a)
        ours = solve_ivp(lambda t, y: [K.activation_rate(y[0], sigma, 0.015, 0.015, K.HATZE_COMPACT, a)], (0, 0.5),
                         [u0], rtol=1e-12, atol=1e-14, dense_output=True)  # fmt: skip
        t = np.linspace(0, 0.5, 40)
        q_ours = np.array([K.activity(u, 0.015, 0.015, K.HATZE_COMPACT, a) for u in ours.sol(t)[0]])
        np.testing.assert_allclose(q_ours, ref.sol(t)[0], rtol=1e-8, atol=1e-12)


def test_compact_and_gamma_forms_coincide_at_constant_length():
    """At fixed l_CE, ρ is constant and Eq 3.5 is exactly Eqs 3.2/3.3 (thesis §3.2)."""
    base = hillmj.load_muscle("piglet_soleus", activation="ch7_hatze")
    out = {}
    for form in ("compact", "gamma"):
        m = hillmj.load_muscle("piglet_soleus", activation="ch7_hatze", hatze_form=form)
        p, kind, a = K.pack(m)
        s0 = K.state_from_activity(base.activation.q0, 0.013, 0.015, kind, a)
        sol = solve_ivp(lambda t, y: [K.activation_rate(y[0], 0.6, 0.013, 0.015, kind, a)], (0, 0.4), [s0],
                        rtol=1e-12, atol=1e-15, dense_output=True)  # fmt: skip
        t = np.linspace(0.0, 0.4, 41)
        out[form] = np.array([K.activity(s, 0.013, 0.015, kind, a) for s in sol.sol(t)[0]])
    np.testing.assert_allclose(out["compact"], out["gamma"], rtol=1e-7, atol=1e-10)


def test_q_stays_in_q0_one(piglet):
    r = hillmj.simulate(piglet, "isometric", stimulation=hillmj.Stimulation.pulse(0.05, 0.3))
    assert r.q.min() >= piglet.activation.q0 and r.q.max() <= 1.0
