"""Aggressive space mapping on the muscle (Ch 9.2): the coarse models and their inverses, the
reconstruction of isometric and concentric recordings, a pluggable fine model."""

import numpy as np
import pytest

import hillmj
from hillmj.reconstruction import ConcentricCoarseModel, IsometricCoarseModel, ReferenceForwardModel, reconstruct_asm
from hillmj.targets import synthesize


def test_isometric_coarse_model_inverts_itself():
    m = hillmj.load_muscle("piglet_soleus", activation="ch7_zajac")
    t = np.arange(801) * 0.002
    sig = np.clip(np.sin(3 * t) + 0.3, 0, 1)
    for kind in ("linear", "static"):
        c = IsometricCoarseModel.for_muscle(m, m.l_mtc_ref, t, kind=kind)
        assert c.f_act > c.f_pas > 0
        ok = t < t[-1] - 0.03  # the shift leaves the last δ of the window undetermined
        np.testing.assert_allclose(c.extract(c(sig))[ok], sig[ok], atol=1e-9)
    # F_act is the σ = 1 equilibrium force at the length, not the parameter F_max
    assert c.f_act == pytest.approx(hillmj.find_equilibrium(m, m.l_mtc_ref, 1.0).f_mtc)
    assert c.f_act < m.ce.f_max


def test_concentric_coarse_model_inverse_has_the_weight_term():
    m = hillmj.load_muscle("piglet_soleus")
    proto = hillmj.Concentric(mass=0.1, l_mtc_rel=0.97, t_stim=0.034, t_span=(0.0, 0.5))
    t = np.arange(251) * 0.002
    c = ConcentricCoarseModel.for_muscle(m, proto, t)
    sig = np.full(t.size, 0.6)
    np.testing.assert_allclose(c.extract(c(sig))[1:], sig[1:], atol=1e-12)  # t = t0 is undetermined
    # with the mass held still (l = l0) the coarse σ̂ is mg/F_max, the corrected term
    np.testing.assert_allclose(c.extract(np.full(t.size, c.l0)), 0.1 * 9.81 / 30.0)


def test_asm_isometric_zajac_recovers_the_stimulation():
    m = hillmj.load_muscle("piglet_soleus", activation="ch7_zajac")
    proto = hillmj.Isometric(l_mtc_rel=1.0)
    rec = synthesize(m, proto, 1, force_noise=0.05)
    res = reconstruct_asm(m, proto, rec)
    assert res.method == "asm" and res.iterations <= 30
    assert res.output_rmse < 2 * 0.05
    assert res.sigma_rmse < 0.06
    coarse_only = res.details["sigma_coarse_optimum"]
    first = res.log[0].fine_cost
    assert res.raw.fine_cost < 0.1 * first  # ASM improves a lot on the coarse optimum
    assert coarse_only.shape == rec.t.shape


def test_asm_concentric_lift_fits_the_length():
    m = hillmj.load_muscle("piglet_soleus")
    proto = hillmj.Concentric(mass=0.1, l_mtc_rel=0.97, t_stim=0.034, t_span=(0.0, 0.5))
    rec = synthesize(m, proto, length_noise=0.0)
    res = reconstruct_asm(m, proto, rec)  # with the 20 ms EMD shift in the coarse model
    assert res.mode == "concentric" and res.converged
    assert res.output_rmse < 5e-5  # m, against a lift of ~9 mm
    assert res.sigma_rmse < 0.1
    # the thesis' coarse model (no delay) cannot advance the lift-off: ASM stalls with the
    # lift-off late, at an L2 misfit close to the thesis' 4.2e-4
    thesis = reconstruct_asm(m, proto, rec, concentric_delay=0.0)
    assert 2e-4 < thesis.details["fine_l2_misfit"] < 1e-3
    assert thesis.output_rmse > 10 * res.output_rmse


def test_asm_accepts_a_pluggable_fine_model():
    m = hillmj.load_muscle("piglet_soleus", activation="ch7_zajac")
    proto = hillmj.Isometric(l_mtc_rel=1.0)
    rec = synthesize(m, proto, force_noise=0.0)
    calls = []

    def fine(sigma):
        calls.append(1)
        return ReferenceForwardModel(m, proto, rec.t)(sigma)

    res = reconstruct_asm(m, proto, rec, fine=fine, max_iterations=4)
    assert len(calls) == res.n_model_evaluations == 5
