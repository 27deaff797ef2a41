"""The σ band: its formula checked where the answer is exact, its derivatives by
finite differences, and what it says on the bundled recordings checked against an independent
computation of the steady-state force."""

import dataclasses

import numpy as np
import pytest

import hillmj
from hillmj.control import ocp
from hillmj.examples import toy
from hillmj.reconstruction import MuscleSystem, reconstruct_ocp, setup_for
from hillmj.reconstruction.methods.ocp import reconstruct_ocp_tv
from hillmj.reconstruction.scoring import residual_diagnostics, saturation_sigma
from hillmj.reconstruction.uncertainty import band_coverage, sensitivity_matrix, sigma_band, window_matrix
from hillmj.recordings import bundled_recordings, read_recording


def _bundled(stem):
    return read_recording(next(p for p in bundled_recordings() if p.stem == stem))


def test_band_is_calibrated_exactly_for_a_linear_gaussian_problem():
    # x' = -x + σ, y = x (Example 6.2.2's system): the Laplace approximation is the posterior,
    # so for σ drawn from the prior exp(-R/c) and noise of sd s (scaled by √(h/w_i) at the
    # trapezoid's half-weight ends) the band holds the truth's window mean in 90 % of the cases
    system, _ = toy.example_6_2_2_system(100)
    t = system.t
    n = t.shape[0]
    alpha, s = 0.05, 0.02
    h = float(t[1] - t[0])
    w = ocp.trapezoid_weights(t)
    prior_sd = np.sqrt(h * s**2 / (alpha * w))  # c/(α w_i) with c = h W s², W = 1
    rng = np.random.default_rng(3)
    hits, total, widths = 0, 0, []
    for _ in range(150):
        truth = rng.normal(0.0, prior_sd)
        clean = system.simulate(truth[:, None])[1][:, 0]
        y = clean + rng.normal(0.0, s * np.sqrt(h / w))
        problem = ocp.TrackingProblem(system, y, alpha=alpha)
        sol = ocp.solve_tracking(problem, np.zeros((n, 1)), gtol=1e-12, ftol=1e-15, max_iterations=50)
        band = sigma_band(problem, sol.controls[:, 0], s, window_s=0.1)
        inside = band.contains(truth)
        hits += int(inside.sum())
        total += inside.size
        widths.append(np.median(band.half_width))
    coverage = hits / total
    assert 0.87 <= coverage <= 0.93, coverage
    # and the window matters: a 0.1 s mean is determined much better than one sample
    single = sigma_band(problem, sol.controls[:, 0], s, window_s=0.0)
    assert np.median(single.half_width) > 1.5 * np.median(widths)


def test_sensitivity_matrix_matches_finite_differences_of_the_muscle_model():
    m = hillmj.load_muscle("piglet_soleus", activation="model5b")
    t = np.linspace(0.0, 0.4, 101)
    system = MuscleSystem(m, hillmj.Isometric(l_mtc_rel=1.0), t)
    U = 0.3 + 0.4 * np.sin(np.linspace(0, 5, t.shape[0])) ** 2
    S = sensitivity_matrix(system, system.linearise(U[:, None]))
    for j in (5, 40, 90):
        e = np.zeros_like(U)
        e[j] = 1e-6
        fd = (system.simulate((U + e)[:, None])[1][:, 0] - system.simulate((U - e)[:, None])[1][:, 0]) / 2e-6
        assert np.allclose(S[:, j], fd, rtol=1e-5, atol=1e-7 * np.abs(fd).max())
    assert np.allclose(np.triu(S, 1), 0.0)  # causal: σ_j acts on the force from t_j on


def test_window_matrix_is_a_centred_running_mean():
    t = np.linspace(0.0, 1.0, 11)
    L = window_matrix(t, 0.2)
    assert np.allclose(L.sum(axis=1), 1.0)
    assert np.allclose(L[5, 4:7], 1 / 3) and L[5, 3] == 0 and L[5, 7] == 0
    assert np.allclose(L[0, :2], 0.5)
    assert np.array_equal(window_matrix(t, 0.0), np.eye(11))


@pytest.mark.parametrize("bad", [dict(level=1.0), dict(window_s=-0.01), dict(tolerance=0.0)])
def test_band_rejects_bad_options_by_name(bad):
    system, target = toy.example_6_2_2_system(20)
    problem = ocp.TrackingProblem(system, target, alpha=0.1)
    with pytest.raises(ValueError, match=next(iter(bad))):
        sigma_band(problem, np.zeros(21), 0.01, **bad)
    with pytest.raises(ValueError, match="noise_std"):
        sigma_band(problem, np.zeros(21), 0.0)


def test_band_marks_the_saturated_plateau_at_1_08_lref_and_not_at_0_94():
    # at 1.08 l_ref Hatze's steady force saturates from σ ≈ 0.6: the band must say that the
    # plateau is not determined, with an interval reaching down to where saturation begins;
    # at 0.94 l_ref the same pulse is determined to ±0.1 on its plateau
    rec = _bundled("iso_clean_1.08")
    setup = setup_for(rec)
    r = reconstruct_ocp(setup.muscle, setup.protocol, rec, alpha=2.7e-3, sigma0="coarse")
    segs = [g for g in r.band.unidentified_segments() if g.t_end - g.t_start > 0.5]
    assert len(segs) == 1
    g = segs[0]
    assert g.t_start < 0.2 and g.t_end > 1.0
    s_sat = saturation_sigma(setup.muscle, setup.protocol.initial_length(setup.muscle))
    assert g.sigma_high == pytest.approx(1.0) and g.sigma_low < s_sat  # independent: the equilibrium force
    assert r.band.contains(rec.sigma)[(rec.t > 0.2) & (rec.t < 1.0)].all()
    cols = r.columns()
    assert np.array_equal(cols["sigma_lo"], r.band.lower) and "sigma_identified" in cols
    long = [d for d in r.summary()["band"]["unidentified_segments"] if d["t_end"] - d["t_start"] > 0.5]
    assert [d["t_start"] for d in long] == [pytest.approx(g.t_start)]

    rec = _bundled("iso_clean_0.94")
    setup = setup_for(rec)
    r = reconstruct_ocp(setup.muscle, setup.protocol, rec, alpha=1.8e-2, sigma0="coarse")
    plateau = (rec.t > 0.3) & (rec.t < 0.9)
    assert np.mean(r.band.identified[plateau]) > 0.9
    assert np.median(r.band.half_width[plateau]) < 0.1


def test_total_variation_gradient_and_hessian_match_finite_differences():
    rec = _bundled("iso_clean_1.08")
    setup = setup_for(rec)
    system = MuscleSystem(setup.muscle, setup.protocol, rec.t)
    problem = ocp.TrackingProblem(system, rec.force, alpha=0.01, lower=0, upper=1, total_variation=3e-3)
    rng = np.random.default_rng(0)
    U = np.clip(0.8 * rec.sigma + 0.1 + 0.05 * rng.standard_normal(rec.t.shape[0]), 0, 1)[:, None]
    G = problem.evaluate(U).G
    V = rng.standard_normal(U.shape)
    eps = 1e-6
    fd = (problem.evaluate(U + eps * V, False).objective - problem.evaluate(U - eps * V, False).objective) / (2 * eps)
    assert float(np.sum(G * V)) == pytest.approx(fd, rel=1e-5)
    # the lagged-diffusivity matrix equals its matrix-free product
    H = problem.regularisation_hessian(U)
    tv = problem._tv_product(U, V) + 0.01 * problem.weights[:, None] * V
    assert np.allclose(H @ V[:, 0], tv[:, 0], rtol=1e-12, atol=1e-15)
    with pytest.raises(ocp.InvalidRegularisationError, match="total_variation"):
        dataclasses.replace(problem, total_variation=-1.0)


@pytest.mark.parametrize(
    ("stem", "alpha", "beta"),
    [("iso_clean_1.06", 5.62e-3, 1.334e-3), ("iso_clean_1.08", 2.74e-3, 7.5e-4), ("iso_clean_1.10", 2.05e-3, 5.62e-4)],
)
def test_total_variation_keeps_a_saturated_plateau_near_its_true_level(stem, alpha, beta):
    # where the force saturates (α and β as the discrepancy principle chose them on these
    # recordings with the white-noise estimate; fixed here so the test does not search): α∫σ² brings σ = 1 back low on the plateau (σ RMSE
    # 0.102-0.130), the total variation near 1 at the same force fit, and its band still holds
    # the truth on about 90 % of the samples
    rec = _bundled(stem)
    setup = setup_for(rec)
    l2 = reconstruct_ocp(setup.muscle, setup.protocol, rec, alpha=alpha, sigma0="coarse", uncertainty=False)
    tv = reconstruct_ocp_tv(setup.muscle, setup.protocol, rec, alpha=alpha, total_variation=beta)
    plateau = (rec.t > 0.3) & (rec.t < 0.9)
    assert np.mean(l2.sigma[plateau]) < 0.93 < 0.96 < np.mean(tv.sigma[plateau])
    assert tv.sigma_rmse < 0.1 < l2.sigma_rmse and tv.sigma_rmse < l2.sigma_rmse - 0.02
    assert tv.output_rmse / tv.noise_std < 1.1
    assert 0.88 <= band_coverage(tv.band, rec.sigma) <= 0.96
    assert tv.method == "ocp_tv" and tv.details["total_variation"] == beta


def test_residual_diagnostics_tell_noise_from_structure():
    rng = np.random.default_rng(1)
    t = np.linspace(0, 1.6, 801)
    white = residual_diagnostics(t, rng.normal(0, 0.05, t.shape[0]), 0.05)
    assert not white["structured"] and abs(white["lag1_autocorrelation"]) < white["white_noise_lag1_bound"]
    assert white["smoothed_rms_over_expected"] == pytest.approx(1.0, abs=0.3)
    drift = residual_diagnostics(t, rng.normal(0, 0.05, t.shape[0]) + 0.05 * np.sin(6 * t), 0.05)
    assert drift["structured"] and drift["smoothed_rms_over_expected"] > 3


def test_mismatch_set_is_revealed_by_structured_residuals_except_on_a_submaximal_plateau():
    # made by Model 5a (Zajac), reconstructed with Model 5b as the sidecar says (α as the
    # discrepancy principle chose it on this recording; fixed here so the test does not search)
    rec = _bundled("iso_mismatch_1.00")
    setup = setup_for(rec)
    assert setup.muscle.variant == "model5b" and rec.truth["muscle"]["variant"] == "model5a"
    r = reconstruct_ocp(setup.muscle, setup.protocol, rec, alpha=0.205, sigma0="coarse")
    diag = residual_diagnostics(r.t, r.output - r.target, r.noise_std)
    assert diag["structured"] and diag["lag1_autocorrelation"] > 0.9 and r.output_rmse > 5 * r.noise_std
    assert band_coverage(r.band, rec.sigma) < 0.8  # the band assumes the model is right
    rec = _bundled("iso_mismatch_plateau_0.94")
    setup = setup_for(rec)
    r = reconstruct_ocp(setup.muscle, setup.protocol, rec, alpha=1.0, sigma0="coarse")
    diag = residual_diagnostics(r.t, r.output - r.target, r.noise_std)
    on = (rec.t > 0.2) & (rec.t < 0.8)
    assert not diag["structured"] and r.output_rmse < 1.1 * r.noise_std
    assert np.median(rec.sigma[on]) == pytest.approx(0.44, abs=0.01)
    assert np.mean(r.sigma[on]) == pytest.approx(0.29, abs=0.03)  # the same force from a lower σ


def test_ocp_tv_names_a_bad_weight_or_range():
    rec = _bundled("iso_clean_1.08")
    setup = setup_for(rec)
    with pytest.raises(ValueError, match=r"bounds = \(0.01, 0.001\)"):
        reconstruct_ocp_tv(setup.muscle, setup.protocol, rec, bounds=(1e-2, 1e-3))
    with pytest.raises(ValueError, match="total_variation = 'yes'"):
        reconstruct_ocp_tv(setup.muscle, setup.protocol, rec, total_variation="yes")
    with pytest.raises(ocp.InvalidRegularisationError, match="total_variation = -1"):
        reconstruct_ocp_tv(setup.muscle, setup.protocol, rec, total_variation=-1.0)


def test_band_of_a_long_grid_in_pieces_matches_the_dense_band(monkeypatch):
    # a long recording's band is computed in overlapping pieces (the posterior is local); on a
    # grid the dense computation still handles, the pieces must give the same band
    from hillmj.reconstruction import uncertainty

    rec = _bundled("iso_clean_1.00")
    setup = setup_for(rec)
    r = reconstruct_ocp(setup.muscle, setup.protocol, rec, alpha=1e-2, sigma0="coarse", uncertainty=False)
    problem = ocp.TrackingProblem(MuscleSystem(setup.muscle, setup.protocol, rec.t), rec.force, alpha=1e-2,
                                  lower=0.0, upper=1.0)  # fmt: skip
    dense = sigma_band(problem, r.sigma, 0.05)
    monkeypatch.setattr(uncertainty, "MAX_BAND_SAMPLES", 700)  # 801 nodes: pieces of 4 × 0.3 s = 600
    pieces = sigma_band(problem, r.sigma, 0.05)
    assert dense.chunk_s == 0.0 and pieces.chunk_s == pytest.approx(0.6)  # keeps 2 × 0.3 s of each piece
    assert np.max(np.abs(pieces.sd / dense.sd - 1.0)) < 0.05
    assert np.mean(pieces.identified == dense.identified) > 0.98


def test_residual_test_judges_coloured_noise_by_its_own_correlation():
    # AR(1) noise (lag-1 0.8) is not structure: against white noise it would look structured
    rng = np.random.default_rng(4)
    t = np.arange(5001) * 0.002
    rho, s = 0.8, 0.05
    e = np.empty(t.size)
    e[0] = rng.normal(0, s)
    for i in range(1, t.size):
        e[i] = rho * e[i - 1] + rng.normal(0, s * np.sqrt(1 - rho**2))
    assert residual_diagnostics(t, e, s)["structured"]  # judged as white: the old verdict
    coloured = residual_diagnostics(t, e, s, rho)
    assert not coloured["structured"] and 0.7 < coloured["smoothed_rms_over_expected"] < 1.4
    drift = residual_diagnostics(t, e + 0.15 * np.sin(6 * t), s, rho)
    assert drift["structured"]


@pytest.mark.slow
def test_band_coverage_on_100_hz_recordings_with_coloured_noise():
    # a cheap version of `bench_uncertainty.py --lab`: 100 Hz, AR(1) noise, noise estimated,
    # α by the discrepancy principle; the pooled coverage of the true σ's running mean (exact
    # truth on the internal grid) must be near the nominal 90 %
    from hillmj.reconstruction import discrepancy_alpha
    from hillmj.recordings import stimulation_from_truth
    from hillmj.stimulation import Stimulation
    from hillmj.targets import synthesize

    muscle = hillmj.load_muscle("piglet_soleus", activation="ch7_zajac")
    hits = total = 0
    for k, (rel, on, off, amp) in enumerate([(0.95, 0.1, 0.6, 0.7), (1.0, 0.15, 0.9, 1.0), (1.03, 0.12, 0.5, 0.45)]):
        proto = hillmj.Isometric(l_mtc_rel=rel, stimulation=Stimulation.pulse(on, off, amp), t_span=(0.0, 1.6))
        rec = synthesize(muscle, proto, 50 + k, sample_rate=100.0, force_noise=0.08, noise_correlation_s=0.02)
        r = discrepancy_alpha(muscle, proto, rec).result
        inside = r.band.contains(stimulation_from_truth(rec.truth)(r.grid_t))
        hits, total = hits + int(inside.sum()), total + inside.size
    assert 0.8 <= hits / total <= 0.99


@pytest.mark.slow
def test_band_coverage_on_100_hz_recordings_along_a_prescribed_length():
    # a cheap version of `bench_uncertainty.py --lab-prescribed`: force and length at 100 Hz along a
    # stretch-hold, a release and a sinusoid (the truth follows them at 1 kHz, the reconstruction the
    # noisy 100 Hz lengths), AR(1) force noise, noise estimated, α by the discrepancy principle
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from bench_uncertainty import lab_prescribed_case, measure

    rows = measure(3, make=lab_prescribed_case)
    assert {r["trajectory"] for r in rows} == {"stretch-hold", "release", "sinusoid"}
    ocp_rows = [r["ocp"] for r in rows]
    interior = sum(o["covered_interior"] for o in ocp_rows) / sum(o["n_interior"] for o in ocp_rows)
    every = sum(o["covered"] for o in ocp_rows) / sum(o["n"] for o in ocp_rows)
    # over all samples higher: the clipped band holds σ = 0 at rest and σ = 1 on a full plateau
    assert 0.8 <= interior <= 0.99 and every >= 0.85
    # a work loop's force moves everywhere and the estimate reads high there (docs/control.md)
    assert all(0.6 < r["noise_ratio"] < (2.5 if r["trajectory"] == "sinusoid" else 1.4) for r in rows)
