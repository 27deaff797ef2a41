"""Chapter 2 analyses: fold bifurcation, coupled Jacobians, the equilibrium map, slope fields."""

import numpy as np
import pytest
from scipy.optimize import brentq

import hillmj
from hillmj import stability as S
from hillmj.dynamics import Model


def test_fold_equilibria_are_roots_with_the_right_stability(piglet):
    for frac in (0.2, 0.4, 0.8):
        f_ce = frac * piglet.ce.f_max
        eqs = S.fold_equilibria(piglet, f_ce)
        assert [e.kind for e in eqs] == ["stable", "unstable"]
        for e in eqs:
            assert float(S.simplified_contraction_rate(piglet, e.l_ce, f_ce)) == pytest.approx(0.0, abs=1e-12)
            h = 1e-9
            fd = (
                S.simplified_contraction_rate(piglet, e.l_ce + h, f_ce)
                - S.simplified_contraction_rate(piglet, e.l_ce - h, f_ce)
            ) / (2 * h)
            assert e.slope == pytest.approx(float(fd), rel=1e-5)
        # the stable one is on the ascending limb
        assert eqs[0].l_ce < piglet.ce.l_ce_opt < eqs[1].l_ce
        # independent root of Eq 2.8 on the ascending limb
        root = brentq(lambda l: float(S.simplified_contraction_rate(piglet, l, f_ce)), 0.2 * 0.015, 0.015)
        assert eqs[0].l_ce == pytest.approx(root, rel=1e-10)
    assert S.fold_equilibria(piglet, piglet.ce.f_max)[0].kind == "semi-stable"
    assert S.fold_equilibria(piglet, 2 * piglet.ce.f_max) == ()


@pytest.mark.parametrize("activation", ["start", "ch7_zajac"])
@pytest.mark.parametrize("rel", [0.9, 1.0, 1.1])
@pytest.mark.parametrize("sigma", [0.0, 1.0])
def test_coupled_equilibria_are_stable_and_jacobian_matches_fd(activation, rel, sigma):
    """Thesis §2.3.2: 'the resulting Jacobian proofed to be negative definite'; here both one-sided
    Jacobians have eigenvalues with negative real part, and their l_CE row matches finite differences."""
    m = hillmj.load_muscle("piglet_soleus", activation=activation)
    cs = S.coupled_stability(m, rel * m.l_mtc_ref, sigma)
    assert cs.stable
    model = Model(m)
    eq = cs.equilibrium
    for jac, side in ((cs.jacobian_concentric, +1), (cs.jacobian_eccentric, -1)):
        # one-sided finite difference in l_CE
        h = 1e-7 * m.ce.l_ce_opt
        y0 = eq.state.copy()
        y1 = y0.copy()
        y1[1] += side * h
        fd = (model.rhs(y1, sigma)[1] - model.rhs(y0, sigma)[1]) / (side * h)
        assert jac[1, 1] == pytest.approx(fd, rel=1e-3)
    if activation == "start" and sigma == 0.0:
        # the passive Hatze activation is decoupled with slope -νm (thesis §2.2.2)
        assert cs.jacobian_concentric[0, 0] == pytest.approx(-m.activation.nu * m.activation.m)
    if activation == "ch7_zajac":
        a = m.activation
        assert cs.jacobian_concentric[0, 0] == pytest.approx(-(a.beta + sigma - a.beta * sigma) / (a.tau * (1 - a.q0)))
    # eccentric side: F_CE(v) is S_e times steeper there (plus the same damper), so relaxation is slower
    assert 1.0 < cs.jacobian_concentric[1, 1] / cs.jacobian_eccentric[1, 1] < m.ce.s_e


def test_equilibrium_map_fig_2_8():
    kw = dict(l_mtc_ref=0.06155)
    emap = S.equilibrium_map(
        {
            "hatze": hillmj.load_muscle(activation="start", **kw),
            "zajac": hillmj.load_muscle(activation="ch7_zajac", **kw),
        }
    )
    assert emap.l_ce_rel["hatze"].shape == (6, 6)
    i09 = list(emap.l_mtc_rel).index(0.9)
    assert emap.l_ce_rel["hatze"][i09, 0] == pytest.approx(0.646, abs=1e-3)
    assert emap.l_ce_rel["hatze"][i09, -1] == pytest.approx(0.426, abs=1e-3)
    assert emap.l_ce_rel["zajac"][i09, -1] == pytest.approx(0.422, abs=1e-3)
    # 0.7 l_ref lies below the SEE slack length: no equilibrium, and the reason is recorded
    assert np.all(np.isnan(emap.l_ce_rel["hatze"][0]))
    assert any("0.7" in n and "slack" in n for n in emap.notes)
    # σ = 0: identical for both activation models
    np.testing.assert_allclose(emap.l_ce_rel["hatze"][1:, 0], emap.l_ce_rel["zajac"][1:, 0])
    # more stimulation, shorter CE
    assert np.all(np.diff(emap.l_ce_rel["hatze"][1:5], axis=1) <= 1e-12)


def test_slope_fields_have_their_equilibria():
    z = S.zajac_slope_field()
    assert z.equilibria[0][0] == pytest.approx(0.56, abs=1e-4)
    # slopes vanish at the equilibrium and change sign across it
    i = np.searchsorted(z.y, 0.56)
    assert z.dydt[i - 1, 0] > 0 > z.dydt[i, 0]
    # trajectories converge to q*
    for t, y in z.trajectories:
        assert y[-1] == pytest.approx(0.56, abs=1e-3)
    h = S.hatze_slope_field()
    kinds = dict((k, v) for v, k in h.equilibria)
    assert kinds["stable"] == pytest.approx(0.422209, abs=1e-6)
    piglet = hillmj.load_muscle()
    f = S.fold_slope_field(piglet, 0.4 * piglet.ce.f_max)
    assert [k for _, k in f.equilibria] == ["stable", "unstable"]
    c = S.coupled_slope_field(piglet, piglet.l_mtc_ref, 1.0, t_end=0.6)
    for t, y in c.trajectories:
        assert y[-1] == pytest.approx(c.equilibria[0][0], rel=0.02)


def test_figures_render():
    from hillmj import plots as PL

    piglet = hillmj.load_muscle()
    figs = [
        PL.plot_slope_fields([S.zajac_slope_field(), S.hatze_slope_field()]),
        PL.plot_phi_curves(S.phi_curves(piglet), piglet.ce.l_ce_opt),
        PL.plot_equilibrium_map(S.equilibrium_map({"h": piglet}, l_mtc_rel=(0.9, 1.0), sigma=(0.0, 1.0))),
        PL.plot_simulation(hillmj.simulate(piglet, "isometric", dt=0.01)),
    ]
    for fig in figs:
        assert len(fig.axes) >= 1
