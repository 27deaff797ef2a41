"""Chapter 3: activation-only sensitivities against closed forms, finite differences and the thesis."""

import numpy as np
import pytest

from hillmj import kernels as K
from hillmj.sensitivity import activation as A
from hillmj.sensitivity.thesis_values import CH3


def _zajac_params(**kw):
    return {"q_init": 0.2, "sigma": 0.4, "q0": 0.005, "tau": 1 / 40, "beta": 1 / 3, **kw}


def _hatze_params(**kw):
    return {"q_init": 0.05, "sigma": 0.1, "q0": 0.005, "m": 10.0, "rho_c": 7.24, "nu": 3.0, "l_rho": 2.9,
            "l_ce_rel": 0.8, **kw}  # fmt: skip


def test_rate_values_are_the_core_kernels():
    rng = np.random.default_rng(0)
    for _ in range(50):
        q, s = rng.uniform(0.01, 0.95), rng.uniform(0, 1)
        a = np.zeros(K.N_ACT)
        a[K.Q0], a[K.TAU], a[K.BETA] = 0.005, 0.03, rng.uniform(0.1, 1)
        f, _, _ = A.rate_derivatives("zajac", [q - a[K.Q0], s, a[K.Q0], a[K.TAU], a[K.BETA]])
        assert f == pytest.approx(K.activation_rate(q, s, 0.015, 0.015, K.ZAJAC, a), rel=1e-12, abs=1e-12)
        a[K.L_RHO], a[K.RHO_C], a[K.M_HATZE], a[K.NU_HATZE] = 2.9, rng.uniform(4, 11), 10.0, rng.uniform(1.5, 4)
        lrel = rng.uniform(0.5, 1.5)
        f, _, _ = A.rate_derivatives("hatze", [q - a[K.Q0], s, a[K.Q0], 10.0, a[K.RHO_C], a[K.NU_HATZE], 2.9, lrel])
        assert f == pytest.approx(K.compact_rate_q(q, s, lrel, a), rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("model,x0", [("zajac", [0.3, 0.6, 0.005, 0.03, 0.4]),
                                      ("hatze", [0.3, 0.6, 0.005, 10.0, 7.24, 2.5, 2.9, 0.9])])  # fmt: skip
def test_rate_gradient_and_hessian_against_differences(model, x0):
    x0 = np.array(x0)
    f0, g, h = A.rate_derivatives(model, x0)
    for j in range(x0.size):
        step = 1e-5 * abs(x0[j])
        xp, xm = x0.copy(), x0.copy()
        xp[j] += step
        xm[j] -= step
        fp, gp, _ = A.rate_derivatives(model, xp)
        fm, gm, _ = A.rate_derivatives(model, xm)
        assert g[j] == pytest.approx((fp - fm) / (2 * step), rel=1e-7, abs=1e-8)
        np.testing.assert_allclose(h[:, j], (gp - gm) / (2 * step), rtol=1e-6, atol=1e-6 * np.abs(h).max())


@pytest.mark.parametrize(
    "model,params,solution",
    [
        ("zajac", _zajac_params(), A.zajac_solution),
        ("hatze", _hatze_params(), A.hatze_solution),
        ("hatze", _hatze_params(nu=2.0, rho_c=9.1, q_init=0.5, sigma=1.0, l_ce_rel=1.2), A.hatze_solution),
    ],
)
def test_sensitivity_equations_match_differences_of_the_closed_form(model, params, solution):
    """Eq 3.9/3.12 (first order) and Eq 3.11 (second order) against the closed-form solutions."""
    t = np.linspace(0.0, 0.4, 201)
    res = A.activation_sensitivities(model, params, t, order=2)
    names = res.parameter_names
    th = res.parameter_values
    np.testing.assert_allclose(res.q, solution(t, *th), rtol=1e-8)

    def q_at(theta):
        return solution(t, *theta)

    for i in range(len(names)):
        e1 = np.zeros_like(th)
        e1[i] = 1e-6 * abs(th[i])
        s_fd = (q_at(th + e1) - q_at(th - e1)) / (2 * e1[i])
        np.testing.assert_allclose(res.S[:, i], s_fd, atol=1e-6 * max(np.abs(s_fd).max(), 1e-3))
        hi = 3e-3 * abs(th[i])
        ei = np.zeros_like(th)
        ei[i] = hi
        for j in range(i, len(names)):
            hj = 3e-3 * abs(th[j])
            ej = np.zeros_like(th)
            ej[j] = hj
            r_fd = (q_at(th + ei + ej) - q_at(th + ei - ej) - q_at(th - ei + ej) + q_at(th - ei - ej)) / (4 * hi * hj)
            scale = max(np.abs(r_fd).max(), 1e-2)
            np.testing.assert_allclose(res.R[:, i, j], r_fd, atol=1e-3 * scale, err_msg=f"{names[i]}, {names[j]}")
            np.testing.assert_allclose(res.R[:, i, j], res.R[:, j, i])


def test_closed_forms_3_19_to_3_21():
    """MODEL.md §4C: S̃σ + S̃q0 = 1; at t = τ/2: 0.0716 / 0.9284 / -0.680; |S̃τ| peaks at 0.287τ with 0.713."""
    tau = 1 / 40
    t = np.linspace(0, 6 * tau, 60001)
    s = A.simplified_zajac(t, sigma=1.0, tau=tau, q_init=0.05)
    np.testing.assert_allclose(s["sigma"] + s["q_init"], 1.0, atol=1e-14)
    half = A.simplified_zajac(np.array([tau / 2]), 1.0, tau, 0.05)
    assert half["q_init"][0] == pytest.approx(0.0716, abs=5e-5)
    assert half["sigma"][0] == pytest.approx(0.9284, abs=5e-5)
    assert half["tau"][0] == pytest.approx(-0.680, abs=5e-4)
    i = np.argmax(np.abs(s["tau"]))
    assert t[i] / tau == pytest.approx(0.287, abs=1e-3)
    assert abs(s["tau"][i]) == pytest.approx(0.713, abs=5e-4)
    # [!] the thesis' "S̃q0 has fallen to about 0.1 after τ/2": 0.1 is reached only at 0.372 τ
    assert t[np.argmax(s["q_init"] <= 0.1)] / tau == pytest.approx(0.372, abs=1e-3)
    # the general sensitivity equations reproduce Eqs 3.19-3.21 for β = 1, q0 = 0
    res = A.activation_sensitivities(
        "zajac", {"q_init": 0.05, "sigma": 1.0, "q0": 0.0, "tau": tau, "beta": 1.0}, t[::100]
    )
    for name in ("sigma", "tau", "q_init"):
        np.testing.assert_allclose(res.S_rel[:, res.index(name)], s[name][::100], atol=1e-8)


def test_zajac_second_order_extremes():
    """MODEL.md §4D: R̃_ββ max 1.557, R̃_σβ min -0.783 (β = 1/3, row i); R̃_σβ also reaches +0.995 = 1 - q0."""
    ex = A.second_order_extremes("zajac")
    lo, arg_lo, hi, arg_hi = ex[("sigma", "beta")]
    assert lo == pytest.approx(-0.783, abs=1e-3) and arg_lo == ("beta=1/3", 0)
    assert hi == pytest.approx(0.995, abs=1e-3) and arg_hi == ("beta=1", 3)
    assert ex[("beta", "beta")][2] == pytest.approx(1.557, abs=1e-3)
    everything = max(max(abs(v[0]), abs(v[2])) for v in ex.values())
    assert everything == pytest.approx(1.557, abs=1e-3)  # the thesis' ≈1.6 is the largest |R̃|


def test_hatze_second_order_extremes_against_the_thesis():
    """MODEL.md §4E: R̃_νν (13.9) matches the thesis' 13.4 and R̃_νℓ (-6.95) is 87 % of its -8,
    but R̃_ℓℓ, the largest positive entry besides R̃_νν, is 48 % of 13.4 (README, docs)."""
    ex = A.second_order_extremes("hatze")
    low, high = CH3["hatze_R_extremes"]
    assert round(ex[("nu", "l_ce_rel")][0] / low, 2) == 0.87
    assert round(ex[("l_ce_rel", "l_ce_rel")][2] / high, 2) == 0.48
    assert ex[("nu", "nu")][2] == pytest.approx(13.9, abs=0.05) and ex[("nu", "nu")][3] == ("nu=2", 0)
    assert ex[("nu", "l_ce_rel")][0] == pytest.approx(-6.95, abs=0.05)
    assert ex[("l_ce_rel", "l_ce_rel")][2] == pytest.approx(6.38, abs=0.05)
    assert ex[("rho_c", "l_ce_rel")][2] == pytest.approx(5.11, abs=0.05)
    assert ex[("sigma", "l_ce_rel")][2] == pytest.approx(ex[("rho_c", "l_ce_rel")][2], rel=1e-9)
    assert ex[("sigma", "nu")][0] == pytest.approx(-4.55, abs=0.05)
    assert ex[("rho_c", "nu")][0] == pytest.approx(ex[("sigma", "nu")][0], rel=1e-9)


def test_hatze_first_order_identities_and_the_thesis_ratios():
    """MODEL.md §4F: S̃σ ≡ S̃ρc; at ℓ = 1 S̃ℓ/S̃σ = ℓρ/(ℓρ-1) and S̃ℓρ ≡ 0 (not the thesis' 1.2 and 3)."""
    t = np.linspace(0, 0.5, 101)
    for lrel, ratio_sigma in ((1.0, 2.9 / 1.9), (0.5, 2.9 / 2.4)):
        res = A.activation_sensitivities("hatze", _hatze_params(l_ce_rel=lrel, q_init=0.2, sigma=0.4), t)
        s = res.S_rel
        np.testing.assert_allclose(s[:, res.index("sigma")], s[:, res.index("rho_c")], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(s[1:, res.index("l_ce_rel")] / s[1:, res.index("sigma")], ratio_sigma, rtol=1e-6)
        if lrel == 1.0:
            assert np.abs(s[:, res.index("l_rho")]).max() < 1e-9
        else:  # the thesis' ratios ≈1.2 and ≈3 belong to ℓ_CE,rel ≈ 0.5
            ratio_l_rho = s[1:, res.index("l_ce_rel")] / s[1:, res.index("l_rho")]
            np.testing.assert_allclose(ratio_l_rho, 3.8, rtol=1e-6)


def test_hatze_m_sensitivity_is_never_negative_on_the_rise():
    """[!] The thesis reads S̃_m < 0 at low activity (rows i, ii). In the exact solution
    q = q_H(γ), γ = σ + (γ0 - σ)e^{-mt}, a larger m raises q sooner whenever γ0 < σ, so S̃_m >= 0 in
    all four rising rows; a negative S̃_m can only be a numerical artefact of the start at q0 + eps."""
    for variant in A.CH3_HATZE:
        for row in range(4):
            res = A.chapter3_sensitivities("hatze", variant, row)
            assert res.S_rel[:, res.index("m")].min() > -1e-6, (variant, row)


def test_chapter3_rows_and_bad_input():
    res = A.chapter3_sensitivities("hatze", "nu=3", 0)
    assert res.parameter_values[0] == pytest.approx(0.005 + 2**-52)
    assert res.q[-1] > 0.005
    with pytest.raises(ValueError, match="q0 < q_init < 1"):
        A.activation_sensitivities("hatze", _hatze_params(q_init=0.005), [0.0, 0.1])
    with pytest.raises(ValueError, match="unknown \\['tau'\\]"):
        A.activation_sensitivities("hatze", _hatze_params(tau=0.02), [0.0, 0.1])
    with pytest.raises(ValueError, match="variant 'nu=4'"):
        A.chapter3_sensitivities("hatze", "nu=4", 0)
    with pytest.raises(ValueError, match="R_rel|second-order"):
        _ = res.R_rel
