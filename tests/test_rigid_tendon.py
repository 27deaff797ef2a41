"""The rigid-tendon form of the MTC (Muscle.tendon = "rigid"): its force law in closed form, against
the elastic tendon's where the tendon's compliance is all that parts them, and where it is refused."""

from dataclasses import replace

import numpy as np
import pytest

import hillmj
from hillmj import kernels as K


@pytest.fixture(scope="module")
def rigid():
    return replace(hillmj.load_muscle("mus01", activation="haeufle"), tendon="rigid")


def test_the_rigid_tendon_is_held_where_the_elastic_one_carries_f_max(rigid):
    # Eq 7.11 at l_SEE(F_max): F_SEE = F_max exactly (mus01: ΔF_SEE,0 = 568 N < F_max, the linear part)
    l_see = rigid.l_see_loaded
    f = hillmj.mtc_forces(replace(rigid, tendon="elastic"), 0.05, 0.05 + l_see, 0.0, 1.0)
    assert float(f.F_SEE) == pytest.approx(rigid.ce.f_max, rel=1e-12)
    see = rigid.see
    assert l_see == pytest.approx(
        see.l_see0 * (1 + see.delta_u_nll + (rigid.ce.f_max / see.delta_f_see0 - 1) * see.delta_u_l)
    )
    # the toe part: a force below ΔF_SEE,0 stretches the SEE by ΔU_nll (F/ΔF_SEE,0)^(1/ν_SEE)
    assert see.strain_at(0.25 * see.delta_f_see0) == pytest.approx(see.delta_u_nll * 0.25 ** (1 / see.nu_see))


def test_the_rigid_force_law_is_hills_hyperbola_on_the_path(rigid):
    ce, q = rigid.ce, 0.6
    l_opt, l_see = ce.l_ce_opt, rigid.l_see_loaded
    l_ce = np.array([0.8, 1.0, 1.1]) * l_opt
    l_mtc = l_ce + l_see
    f0 = hillmj.rigid_tendon_forces(rigid, l_mtc, 0.0, q)
    # isometric: q F_isom F_max + F_PEE; the tendon carries it all, the SDE nothing, v_CE = v_MTC
    np.testing.assert_allclose(f0.F_MTC, ce.f_max * q * f0.F_isom + f0.F_PEE, rtol=1e-13)
    np.testing.assert_array_equal(f0.F_SEE, f0.F_MTC)
    assert np.all(f0.F_SDE == 0.0) and np.all(f0.v_CE == 0.0)
    x = l_ce / l_opt - 1.0
    f_isom = np.where(
        x < 0, np.exp(-(np.abs(x / ce.delta_w_asc) ** ce.nu_asc)), np.exp(-(np.abs(x / ce.delta_w_des) ** ce.nu_des))
    )
    np.testing.assert_allclose(f0.F_isom, f_isom, rtol=1e-14)
    # shortening at a tenth of the unloaded speed: Eq 7.5's concentric hyperbola, a_rel = a_rel,0(1+3q)/4 F_isom
    # on the descending limb, b_rel = b_rel,0 (3+4q)/7
    a = ce.a_rel0 * (1 + 3 * q) / 4 * np.where(x >= 0, f_isom, 1.0)
    b = ce.b_rel0 * (3 + 4 * q) / 7
    v_max = b * l_opt * q * f_isom / a
    v = -0.1 * v_max
    fc = hillmj.rigid_tendon_forces(rigid, l_mtc, v, q)
    np.testing.assert_allclose(fc.F_CE, ce.f_max * ((q * f_isom + a) / (1 - v / (b * l_opt)) - a), rtol=1e-12)
    np.testing.assert_array_equal(fc.v_CE, v)
    assert np.all(fc.branch == K.BRANCH_CONCENTRIC)
    # faster than the CE can shorten the hyperbola turns negative: the CE then carries nothing, as
    # an elastic tendon gone slack would, and the PEE what it does
    fast = hillmj.rigid_tendon_forces(rigid, l_mtc, -2.0 * v_max, q)
    assert np.all(fast.F_CE == 0.0)
    np.testing.assert_array_equal(fast.F_MTC, fast.F_PEE)
    # lengthening: the eccentric branch, tending to F_e q F_isom F_max (its slope S_e times the concentric one at 0)
    slow = hillmj.rigid_tendon_forces(rigid, l_mtc, 1e3 * l_opt, q)
    np.testing.assert_allclose(slow.F_CE, ce.f_e * ce.f_max * q * f_isom, rtol=1e-3)
    assert np.all(slow.branch == K.BRANCH_ECCENTRIC)
    dv = 1e-7 * l_opt
    conc = (
        hillmj.rigid_tendon_forces(rigid, l_mtc, 0.0, q).F_CE - hillmj.rigid_tendon_forces(rigid, l_mtc, -dv, q).F_CE
    ) / dv
    ecc = (
        hillmj.rigid_tendon_forces(rigid, l_mtc, dv, q).F_CE - hillmj.rigid_tendon_forces(rigid, l_mtc, 0.0, q).F_CE
    ) / dv
    np.testing.assert_allclose(ecc / conc, ce.s_e, rtol=1e-5)
    # the damping bound the converter uses: the concentric slope at v = 0, l_CE,opt
    assert conc[1] == pytest.approx(rigid.ce_damping(q), rel=1e-5)


def test_at_rest_the_rigid_form_is_the_elastic_one_to_within_the_tendon_s_stretch():
    """Isometric equilibria of a short-tendon muscle (l_SEE,0 = 0.1 l_CE,opt): the elastic tendon at
    force F differs from the rigid one by l_SEE(F) - l_SEE(F_max), and the elastic CE by as much the
    other way; the forces part by at most that length times the largest slope of F_CE + F_PEE over
    l_CE between the two CE lengths (the mean value theorem): below 1 % of F_max here."""
    base = hillmj.load_muscle("mus01", activation="haeufle")
    elastic = base.with_parameters(l_see0=0.1 * base.ce.l_ce_opt)
    rigid = replace(elastic, tendon="rigid")
    l_opt = elastic.ce.l_ce_opt
    worst = 0.0
    for l_rel in (0.8, 0.95, 1.05, 1.2):
        l_mtc = rigid.l_see_loaded + l_rel * l_opt
        for sigma in (0.0, 0.3, 1.0):
            eq = hillmj.find_equilibrium(elastic, l_mtc, sigma)
            f_rigid = float(hillmj.rigid_tendon_forces(rigid, l_mtc, 0.0, eq.q).F_MTC)
            l_r = l_mtc - rigid.l_see_loaded
            assert abs(l_r - eq.l_ce) <= rigid.l_see_loaded - elastic.see.l_see0  # F <= F_max here, or nearly
            between = np.linspace(l_r, eq.l_ce, 201)
            f = hillmj.rigid_tendon_forces(rigid, between + rigid.l_see_loaded, 0.0, eq.q).F_MTC
            slope = np.max(np.abs(np.diff(f))) / max(abs(between[1] - between[0]), 1e-300)
            bound = slope * abs(eq.l_ce - l_r) * 1.01 + 1e-9 * elastic.ce.f_max
            assert abs(f_rigid - eq.f_mtc) <= bound, (l_rel, sigma, f_rigid, eq.f_mtc, bound)
            worst = max(worst, abs(f_rigid - eq.f_mtc) / elastic.ce.f_max)
    assert 1e-3 < worst < 1e-2


def test_a_rigid_tendon_is_refused_where_it_cannot_hold():
    base = hillmj.load_muscle("mus01", activation="haeufle")
    with pytest.raises(ValueError, match=r"Muscle.tendon = 'springy' is invalid: expected 'elastic' or 'rigid'"):
        replace(base, tendon="springy")
    model1 = replace(base, ce=replace(base.ce, eccentric=False))
    with pytest.raises(ValueError, match=r"tendon = 'rigid' is invalid with ContractileElement.eccentric = False"):
        replace(model1, tendon="rigid")
    rigid = replace(base, tendon="rigid")
    # the reference model's simulations and analyses integrate the elastic tendon
    with pytest.raises(ValueError, match=r"has tendon = 'rigid', which the reference model's simulations"):
        hillmj.simulate(rigid, hillmj.Isometric(l_mtc_rel=1.0))
    with pytest.raises(ValueError, match=r"has tendon = 'rigid', which the reference model"):
        hillmj.find_equilibrium(rigid, 0.26, 0.5)
    with pytest.raises(ValueError, match=r"has tendon = 'elastic': expected 'rigid'"):
        hillmj.rigid_tendon_forces(base, 0.26, 0.0, 0.5)
    with pytest.raises(ValueError, match=r"q = 1.5 is invalid"):
        hillmj.rigid_tendon_forces(rigid, 0.26, 0.0, 1.5)
