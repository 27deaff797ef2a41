"""Electro-mechanical equilibria (Eq 2.13, MODEL.md §3, §2.4, §4G)."""

import numpy as np
import pytest

import hillmj
from hillmj.equilibrium import NoEquilibriumError, find_equilibrium
from hillmj.params import ZajacActivation


@pytest.mark.parametrize("q,expected", [(0.01, 0.0893970), (0.02, 0.0891390), (0.5, 0.0840122), (1.0, 0.0806197)])
def test_mus01_equilibria_of_haeufle_init(mus01, q, expected):
    """Haeufle's init_muscle.m at l_MTC = 0.264 m with q given (MODEL.md §2.4).

    A Zajac activation with β = 1 has q* = q0 + σ(1 - q0), which gives the prescribed q.
    """
    import dataclasses

    q0 = 0.005
    m = dataclasses.replace(mus01, activation=ZajacActivation(tau=0.01, beta=1.0, q0=q0))
    sigma = (q - q0) / (1 - q0)
    eq = find_equilibrium(m, 0.264, sigma)
    assert eq.q == pytest.approx(q)
    assert eq.l_ce == pytest.approx(expected, abs=5e-8)


CH2 = [  # (l_see0, activation, l_mtc_rel, sigma, l_ce/l_opt) from MODEL.md §4G
    (0.045, "start", 0.9, 0.0, 0.646), (0.045, "start", 0.9, 1.0, 0.426), (0.045, "ch7_zajac", 0.9, 1.0, 0.422),
    (0.045, "start", 1.0, 0.0, 0.973), (0.045, "start", 1.0, 1.0, 0.702),
    (0.045, "start", 1.1, 0.0, 1.125), (0.045, "start", 1.1, 1.0, 1.056),
    (0.040, "start", 0.9, 0.0, 0.947), (0.040, "start", 0.9, 1.0, 0.675), (0.040, "ch7_zajac", 0.9, 1.0, 0.673),
    (0.040, "start", 1.1, 0.0, 1.269), (0.040, "start", 1.1, 1.0, 1.269),
    (0.040, "start", 1.2, 0.0, 1.389), (0.040, "start", 1.2, 1.0, 1.389),
    (0.040, "ch7_zajac", 0.8, 0.2, 0.463), (0.040, "start", 0.8, 0.2, 0.485),
]  # fmt: skip


@pytest.mark.parametrize("l_see0,act,rel,sigma,expected", CH2)
def test_chapter_2_equilibria(l_see0, act, rel, sigma, expected):
    m = hillmj.load_muscle("piglet_soleus", activation=act, l_mtc_ref=0.06155, l_see0=l_see0)
    eq = find_equilibrium(m, rel * 0.06155, sigma)
    assert eq.l_ce / 0.015 == pytest.approx(expected, abs=6e-4)
    assert eq.stable and len(eq.roots) == 1


def test_zajac_vs_hatze_ordering_of_fig_2_8():
    """At σ = 0.2: Zajac below Hatze at 0.8 l_ref, above at 0.9-1.0 (thesis §2.3.2)."""
    kw = dict(l_mtc_ref=0.06155, l_see0=0.040)
    h = hillmj.load_muscle(activation="start", **kw)
    z = hillmj.load_muscle(activation="ch7_zajac", **kw)
    f = lambda m, r: find_equilibrium(m, r * 0.06155, 0.2).l_ce  # noqa: E731
    assert f(z, 0.8) < f(h, 0.8)
    assert f(z, 0.9) > f(h, 0.9) and f(z, 1.0) > f(h, 1.0)
    # identical at σ = 0 (q* = q0 for both)
    assert f(z, 0.9) != f(h, 0.9)
    assert find_equilibrium(z, 0.9 * 0.06155, 0.0).l_ce == pytest.approx(find_equilibrium(h, 0.9 * 0.06155, 0.0).l_ce)


def test_equilibrium_is_a_rest_state(piglet):
    for rel in (0.85, 1.0, 1.1):
        for s in (0.0, 0.5, 1.0):
            eq = find_equilibrium(piglet, rel * piglet.l_mtc_ref, s)
            model = hillmj.Model(piglet)
            dy = model.rhs(eq.state, s)
            assert abs(dy[1]) < 1e-12 and abs(dy[0]) < 1e-9
            f = hillmj.mtc_forces(piglet, eq.l_ce, eq.l_mtc, 0.0, eq.q)
            assert float(f.F_MTC) == pytest.approx(eq.f_mtc)


def test_no_equilibrium_below_slack_length(piglet):
    with pytest.raises(NoEquilibriumError, match=r"l_mtc = 0.04305 m.*l_see0 = 0.045 m"):
        find_equilibrium(piglet, 0.7 * piglet.l_mtc_ref, 0.0)
    with pytest.raises(ValueError, match="sigma = 1.5 is invalid"):
        find_equilibrium(piglet, 0.06, 1.5)
    with pytest.raises(ValueError, match="l_mtc = -0.06 is invalid"):
        find_equilibrium(piglet, -0.06, 0.0)


def test_three_roots_are_found_and_classified():
    """Remark 2.3.2: a PEE slack length above l_opt can give a local min/max pair of Φ."""
    m = hillmj.load_muscle("piglet_soleus", activation="ch7_zajac")
    # a steep, narrow descending limb, a late PEE and a soft SEE make Φ rise on the descending limb
    m = m.with_parameters(delta_w_des=0.25, nu_des=8.0, l_pee0_rel=1.2, f_pee=0.5, delta_f_see0=20.0)
    found = None
    for l_mtc in np.linspace(0.070, 0.074, 81):
        for s in (1.0,):
            try:
                eq = find_equilibrium(m, l_mtc, s, select=0)
            except NoEquilibriumError:
                continue
            if len(eq.roots) == 3:
                found = (l_mtc, s, eq)
                break
        if found:
            break
    assert found is not None, "a three-root configuration exists for this parameter set"
    l_mtc, s, eq = found
    assert eq.stable_roots == (True, False, True)
    with pytest.raises(ValueError, match="2 stable equilibria"):
        find_equilibrium(m, l_mtc, s)
    low = find_equilibrium(m, l_mtc, s, select="lowest")
    high = find_equilibrium(m, l_mtc, s, select="highest")
    assert low.l_ce == eq.roots[0] and high.l_ce == eq.roots[2]
    # each root is a zero of Φ
    from hillmj.equilibrium import equilibrium_residual

    np.testing.assert_allclose(equilibrium_residual(m, np.array(eq.roots), l_mtc, s), 0.0, atol=1e-9)
