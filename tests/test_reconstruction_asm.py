"""Aggressive space mapping on the muscle (Ch 9.2): the coarse models and their inverses, the
reconstruction of isometric and concentric recordings, a pluggable fine model."""

import numpy as np
import pytest

import hillmj
from hillmj.reconstruction import ConcentricCoarseModel, IsometricCoarseModel, ReferenceForwardModel, reconstruct_asm
from hillmj.reconstruction.methods.asm import FINE_TOL_NOISE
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


def test_fine_tol_noise_does_not_call_the_noisy_lift_converged():
    from hillmj.reconstruction import setup_for
    from hillmj.recordings import bundled_recordings, read_recording

    rec = read_recording(next(p for p in bundled_recordings("concentric") if p.stem == "conc_100g"))
    setup = setup_for(rec)
    thesis = reconstruct_asm(setup.muscle, setup.protocol, rec)
    # the thesis' stop in σ̂ space is met while the length is still far from the recording
    assert thesis.converged and thesis.output_rmse > 5 * thesis.noise_std
    res = reconstruct_asm(setup.muscle, setup.protocol, rec, fine_tol="noise")
    assert res.details["fine_tolerance"] == pytest.approx(FINE_TOL_NOISE * res.noise_std)
    assert res.converged == (res.raw.fine_cost <= FINE_TOL_NOISE * res.noise_std)
    assert not res.converged and res.iterations == 30
    with pytest.raises(ValueError, match="fine_tol = 'loud'"):
        reconstruct_asm(setup.muscle, setup.protocol, rec, fine_tol="loud")


def test_grid_coarse_model_decimates_interpolates_and_inverts_itself():
    from hillmj.reconstruction import GridCoarseModel

    m = hillmj.load_muscle("piglet_soleus", activation="ch7_zajac")
    proto = hillmj.Isometric(l_mtc_rel=1.0)
    t = np.arange(201) * 0.002
    c = GridCoarseModel.for_muscle(m, proto, t, factor=3, alpha=1e-6)
    assert c.nodes[-1] == 200 and np.all(np.diff(c.nodes) <= 3) and c.nodes[1] == 3
    # D y: node k averages the samples nearer to it than to its neighbours (3 inside, 2 at the ends)
    y = np.arange(201.0)
    d = c.decimate(y)
    assert d[0] == pytest.approx(0.5) and d[1] == pytest.approx(3.0) and d.shape == c.nodes.shape
    assert c.noise_factor == pytest.approx(np.sqrt(201 / c.nodes.size))
    x = np.clip(np.sin(8 * c.t_coarse) + 0.4, 0.0, 1.0)
    np.testing.assert_allclose(c.to_fine(x)[c.nodes], x)
    # its own noise-free output is fitted: the extraction recovers a σ that reproduces it to 1e-3 N
    target = c(x)
    sol = c.solve(target, np.full(x.shape, 0.5), gtol=1e-8, ftol=1e-12, max_iterations=200)
    assert c.misfit(sol.controls[:, 0], target) < 1e-3
    with pytest.raises(ValueError, match="factor = 0"):
        GridCoarseModel.for_muscle(m, proto, t, factor=0)


def test_asm_with_the_model_as_coarse_model_fits_a_hatze_recording_to_the_noise():
    m = hillmj.load_muscle("piglet_soleus")  # Hatze: saturating, length dependent
    proto = hillmj.Isometric(l_mtc_rel=1.0)
    rec = synthesize(m, proto, 2, force_noise=0.05)
    thesis = reconstruct_asm(m, proto, rec, alpha=0.02, fine_tol="noise")
    res = reconstruct_asm(m, proto, rec, alpha=0.02, coarse="model", fine_tol="noise")
    assert res.converged and res.raw.fine_cost <= FINE_TOL_NOISE * res.noise_std
    assert res.output_rmse < 1.55 * res.noise_std
    # the 4 ms grid comes to 1.49 × the estimated noise, above FINE_TOL_NOISE: fitted on the recording's grid
    assert [lv["grid_factor"] for lv in res.details["levels"]] == [2, 1] and res.details["coarse_alpha"] == 0.02
    assert res.details["levels"][0]["fine_misfit"] < 1.5 * res.noise_std
    assert res.sigma_rmse < 0.1
    # the thesis' linear scaling cannot follow Hatze's saturation: 10 × the misfit or worse
    assert thesis.output_rmse > 10 * res.output_rmse and not thesis.converged
    with pytest.raises(ValueError, match="coarse = 'fancy'"):
        reconstruct_asm(m, proto, rec, coarse="fancy")
    with pytest.raises(ValueError, match="coarse_alpha = 'auto'"):
        reconstruct_asm(m, proto, rec, coarse="model", coarse_alpha="auto")


def test_asm_goes_on_on_finer_grids_until_the_fine_fit_and_returns_the_best_level():
    m = hillmj.load_muscle("piglet_soleus")
    proto = hillmj.Isometric(l_mtc_rel=1.0)
    rec = synthesize(m, proto, 2, force_noise=0.05)
    # a bar below the noise: no level reaches it, both are tried, the better fit is returned
    res = reconstruct_asm(m, proto, rec, alpha=0.02, coarse="model", fine_tol=0.5 * 0.05, max_iterations=1)
    levels = res.details["levels"]
    assert [lv["grid_factor"] for lv in levels] == [2, 1] and not res.converged
    best = min(levels, key=lambda lv: lv["fine_misfit"])
    assert res.details["grid_factor"] == best["grid_factor"] and res.raw.fine_cost == best["fine_misfit"]
    assert res.iterations == sum(lv["iterations"] for lv in levels)
    assert res.n_model_evaluations == sum(lv["fine_evaluations"] for lv in levels)
    assert all(lv["status"] in ("max_iterations", "stalled") for lv in levels)
    assert "every 2: " in res.message and "every 1: " in res.message
    # where the coarse grid fits (1.49 × the noise: a bar of 1.6 ×), the finer one is never tried
    ok = reconstruct_asm(m, proto, rec, alpha=0.02, coarse="model", fine_tol=1.6 * 0.05, max_iterations=2)
    assert ok.converged and [lv["grid_factor"] for lv in ok.details["levels"]] == [2]


@pytest.mark.slow
@pytest.mark.parametrize("stem", ["iso_clean_1.00", "iso_clean_1.10", "conc_100g", "iso_doublet_1.03"])
def test_default_asm_meets_the_bar_of_issue_15_on_bundled_recordings(stem):
    from hillmj.reconstruction import reconstruct, setup_for
    from hillmj.recordings import bundled_recordings, read_recording

    rec = read_recording(next(p for p in bundled_recordings() if p.stem == stem))
    run = reconstruct(rec, setup_for(rec), ["ocp", "asm"])
    ocp, asm = run.results
    assert asm.converged and asm.output_rmse <= 1.5 * asm.noise_std
    assert abs(asm.sigma_rmse - ocp.sigma_rmse) <= 0.05
    assert asm.wall_time_s <= ocp.wall_time_s  # ocp's includes the α search
    if stem == "iso_doublet_1.03":
        # the 4 ms grid cannot represent the doublet: fitted on the recording's own grid
        assert [lv["grid_factor"] for lv in asm.details["levels"]] == [2, 1]
        return
    # with its own α (the discrepancy principle on the coarse model) instead of the adjoint method's:
    # σ as good, the fit not always to the bar (1.70 × the noise on iso_clean_1.00)
    own = reconstruct_asm(setup_for(rec).muscle, setup_for(rec).protocol, rec, coarse="model", fine_tol="noise",
                          max_iterations=8, coarse_alpha="discrepancy")  # fmt: skip
    assert own.output_rmse <= 2.0 * own.noise_std and abs(own.sigma_rmse - ocp.sigma_rmse) <= 0.05
    assert len(own.details["coarse_alpha_trials"]) == 7  # the bracket's ends and 5 halvings
