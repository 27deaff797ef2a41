"""The force law against the original MATLAB code, an independent implementation, and its own identities."""

import independent_model as IM
import numpy as np
import pytest
from conftest import load_grid

import hillmj
from hillmj import kernels as K

COLS = ("F_MTC", "v_CE", "F_SEE", "F_PEE", "F_isom", "F_CE", "F_SDE")


@pytest.mark.parametrize("preset,fname", [("piglet_soleus", "piglet_grid_a.csv"), ("mus01", "mus01_grid_a.csv")])
def test_reproduces_matlab_peer_grid(preset, fname):
    grid = load_grid(fname)
    m = hillmj.load_muscle(preset)
    f = hillmj.mtc_forces(m, grid["l_CE"], grid["l_MTC"], grid["v_MTC"], grid["q"])
    for c in COLS:
        ref = grid[c]
        got = getattr(f, c)
        # relative error with a floor at 1e-12 of the column's scale (exact zeros, e.g. slack SEE)
        denom = np.maximum(np.abs(ref), 1e-12 * np.abs(ref).max())
        rel = np.abs(got - ref) / denom
        assert rel.max() <= 1e-9, (c, rel.max(), int(rel.argmax()))
    # both velocity branches are exercised by the grid
    assert set(np.unique(f.branch)) >= {K.BRANCH_CONCENTRIC, K.BRANCH_ECCENTRIC}


def test_force_balance_holds(piglet):
    grid = load_grid("piglet_grid_a.csv")
    f = hillmj.mtc_forces(piglet, grid["l_CE"], grid["l_MTC"], grid["v_MTC"], grid["q"])
    ok = f.branch != K.BRANCH_NO_REAL_ROOT
    np.testing.assert_allclose((f.F_CE + f.F_PEE)[ok], (f.F_SEE + f.F_SDE)[ok], atol=1e-9 * piglet.ce.f_max)


def test_agrees_with_independent_implementation(piglet, mus01):
    rng = np.random.default_rng(3)
    for m in (piglet, mus01):
        P = IM.params_of(m)
        lo = m.ce.l_ce_opt
        for _ in range(300):
            l_ce = rng.uniform(0.4, 1.6) * lo
            l_mtc = l_ce + m.see.l_see0 * rng.uniform(0.95, 1.3)
            v = rng.uniform(-2, 2) * lo
            q = rng.uniform(m.activation.q0, 1.0)
            ours = hillmj.mtc_forces(m, l_ce, l_mtc, v, q)
            ref = IM.forces(l_ce, l_mtc, v, q, P)
            for c, r in zip(COLS, ref):
                assert float(getattr(ours, c)) == pytest.approx(r, rel=1e-9, abs=1e-9 * m.ce.f_max), c


def test_broadcasting_and_scalar_path_agree(piglet):
    l_ce = np.linspace(0.008, 0.02, 7)[:, None]
    q = np.array([0.01, 0.5, 1.0])[None, :]
    f = hillmj.mtc_forces(piglet, l_ce, 0.0615, 0.01, q)
    assert f.F_MTC.shape == (7, 3) and f.branch.shape == (7, 3)
    p, _, _ = K.pack(piglet)
    for i in range(7):
        for j in range(3):
            r = K.force_law(float(l_ce[i, 0]), 0.0615, 0.01, float(q[0, j]), p)
            assert f.F_MTC[i, j] == r[0] and f.v_CE[i, j] == r[1]


def test_ce_force_velocity_identities(piglet):
    """F_CE(0) = F_max q F_isom on both branches; slope ratio S_e at v = 0; asymptote F_e."""
    p, _, _ = K.pack(piglet)
    for l_ce in (0.010, 0.015, 0.018):
        for q in (0.2, 1.0):
            f_isom = K.isometric_force(l_ce, p)[0]
            f0 = piglet.ce.f_max * q * f_isom
            assert K.ce_force(l_ce, 0.0, q, p) == pytest.approx(f0, rel=1e-12)
            h = 1e-9
            s_ecc = (K.ce_force(l_ce, h, q, p) - f0) / h
            s_con = (f0 - K.ce_force(l_ce, -h, q, p)) / h
            assert s_ecc / s_con == pytest.approx(piglet.ce.s_e, rel=1e-5)
            assert K.ce_force(l_ce, 1e6, q, p) == pytest.approx(piglet.ce.f_e * f0, rel=1e-4)


def test_isometric_force_length_curve(piglet):
    p, _, _ = K.pack(piglet)
    assert K.isometric_force(0.015, p)[0] == 1.0
    # F_isom(l_opt(1 + ΔW_des)) = exp(-1); F_isom(l_opt(1 - ΔW_asc)) = exp(-1)
    assert K.isometric_force(0.015 * 1.14, p)[0] == pytest.approx(np.exp(-1))
    assert K.isometric_force(0.015 * (1 - 0.57), p)[0] == pytest.approx(np.exp(-1))
    # PEE normalisation: F_PEE(l_opt(1+ΔW_des)) = F_max ℱ_PEE
    f = hillmj.mtc_forces(piglet, 0.015 * 1.14, 0.1, 0.0, 0.5)
    assert float(f.F_PEE) == pytest.approx(piglet.ce.f_max * piglet.pee.f_pee)


def test_see_is_c1_at_the_linear_transition(piglet):
    l_nll = piglet.see.l_see_nll
    l_ce = 0.015
    h = 1e-9
    f = lambda ls: float(hillmj.mtc_forces(piglet, l_ce, l_ce + ls, 0.0, 0.5).F_SEE)  # noqa: E731
    assert f(l_nll) == pytest.approx(piglet.see.delta_f_see0)
    left = (f(l_nll) - f(l_nll - h)) / h
    right = (f(l_nll + h) - f(l_nll)) / h
    assert left == pytest.approx(right, rel=1e-4)


def test_negative_discriminant_is_handled_and_reported(piglet):
    """C1^2 - 4 C2 C0 < 0: v_CE := 0 (as the Haeufle code), flagged, finite.

    For valid parameters (R_SE in [0, 1]) a real root always exists (C2 < 0 or C0 < 0 forces a
    sign change of the force balance), so the guard is exercised with R_SE = 2, which the
    dataclasses reject but the raw kernel accepts.
    """
    p, _, _ = K.pack(piglet)
    p[K.R_SE] = 2.0
    P = dict(IM.params_of(piglet), r_se=2.0)
    rng = np.random.default_rng(0)
    found = 0
    for _ in range(20000):
        l = rng.uniform(0.3, 1.7) * 0.015
        lm = l + rng.uniform(0.03, 0.09)
        v = rng.uniform(-1, 1)
        q = rng.uniform(0.005, 1)
        r = K.force_law(l, lm, v, q, p)
        if r[7] != K.BRANCH_NO_REAL_ROOT:
            continue
        found += 1
        assert r[1] == 0.0
        assert all(np.isfinite(r[:7]))
        ref = IM.forces(l, lm, v, q, P)
        assert r[0] == pytest.approx(ref[0], rel=1e-9, abs=1e-9)
        out = np.empty(7)
        g = np.empty((7, K.N_FORCE_IN))
        assert K.force_law_gradient(l, lm, v, q, p, out, g) == K.BRANCH_NO_REAL_ROOT
        assert np.all(g[K.OUT_V_CE] == 0.0) and np.all(np.isfinite(g))
    assert found > 10
    assert K._quadratic_root(1.0, 0.0, 1.0, False) == (0.0, False)


def test_bad_inputs_are_named(piglet):
    with pytest.raises(ValueError, match="l_ce contains a non-finite value nan"):
        hillmj.mtc_forces(piglet, np.nan, 0.06, 0.0, 0.5)
    with pytest.raises(ValueError, match=r"q = 1.5 is invalid: expected an activity in \(0, 1\]"):
        hillmj.mtc_forces(piglet, 0.01, 0.06, 0.0, 1.5)
    with pytest.raises(ValueError, match="l_ce must be positive"):
        hillmj.mtc_forces(piglet, -0.01, 0.06, 0.0, 0.5)
