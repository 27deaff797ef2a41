"""The muscle optimal control problem (Eqs 7.18-7.23): discretisation, gradients, recovery of σ
from synthetic recordings (MODEL.md §5 twin experiment), and the named input errors."""

import json
import warnings

import numpy as np
import pytest

import hillmj
from hillmj.control import TrackingProblem
from hillmj.reconstruction import (
    InvalidRegularisationError,
    MuscleSystem,
    RecordingTooShortError,
    ReferenceForwardModel,
    TargetOutOfReachWarning,
    reconstruct_ocp,
)
from hillmj.reconstruction.problem import estimate_noise_std, settling_time
from hillmj.recordings import Recording, RecordingError
from hillmj.stimulation import Stimulation
from hillmj.targets import synthesize

T_500HZ = np.arange(801) * 0.002
CONCENTRIC = hillmj.Concentric(mass=0.1, l_mtc_rel=0.97, t_stim=0.034, t_span=(0.0, 0.5))


@pytest.fixture(scope="module")
def hatze():
    return hillmj.load_muscle("piglet_soleus", activation="start")


@pytest.fixture(scope="module")
def zajac():
    return hillmj.load_muscle("piglet_soleus", activation="ch7_zajac")


def _pulse_samples(t, t_on=0.1, t_off=1.1):
    return np.where((t >= t_on) & (t < t_off), 1.0, 0.0)


# ------------------------------------------------------------------------------------------
# the discretised forward model


@pytest.mark.parametrize("variant", ["start", "ch7_zajac", "ch7_hatze"])
@pytest.mark.parametrize("rel", [0.85, 1.0, 1.1])
def test_rk4_at_500_hz_matches_the_adaptive_reference(variant, rel):
    m = hillmj.load_muscle("piglet_soleus", activation=variant)
    proto = hillmj.Isometric(l_mtc_rel=rel)
    sigma = _pulse_samples(T_500HZ)
    F = MuscleSystem(m, proto, T_500HZ).forces(sigma)
    ref = ReferenceForwardModel(m, proto, T_500HZ, rtol=1e-10)(sigma)
    assert np.abs(F - ref).max() < 1e-3  # N, against peaks of 3-38 N


def test_concentric_discretisation_matches_the_event_located_reference(hatze):
    t = np.arange(251) * 0.002
    sigma = np.clip((t - 0.034) / 0.002 + 1.0, 0.0, 1.0)
    _, Y = MuscleSystem(hatze, CONCENTRIC, t).simulate(sigma)
    ref = ReferenceForwardModel(hatze, CONCENTRIC, t)(sigma)
    assert ref.min() < CONCENTRIC.initial_length(hatze) - 5e-3  # the mass is lifted by > 5 mm
    assert np.abs(Y[:, 0] - ref).max() < 2e-5  # m; O(h) at lift-off


# ------------------------------------------------------------------------------------------
# gradients of the discretised objective


def _fd(problem, U, i, eps=1e-6):
    Up, Um = U.copy(), U.copy()
    Up[i] += eps
    Um[i] -= eps
    return (problem.evaluate(Up, False).objective - problem.evaluate(Um, False).objective) / (2 * eps)


@pytest.mark.parametrize("variant", ["start", "ch7_zajac", "model5b"])
def test_isometric_reduced_gradient_matches_central_differences(variant):
    m = hillmj.load_muscle("piglet_soleus", activation=variant)
    proto = hillmj.Isometric(l_mtc_rel=1.0)
    system = MuscleSystem(m, proto, T_500HZ)
    target = system.forces(_pulse_samples(T_500HZ)) + 0.05 * np.random.default_rng(0).standard_normal(801)
    problem = TrackingProblem(system, target, alpha=0.1, lower=0, upper=1)
    U = np.clip(0.5 + 0.3 * np.sin(7 * T_500HZ), 0, 1)[:, None]
    G = problem.evaluate(U).G
    for i in (0, 10, 50, 200, 400, 700, 799, 800):
        assert G[i, 0] == pytest.approx(_fd(problem, U, i), rel=3e-5, abs=1e-9)


def test_concentric_reduced_gradient_matches_central_differences(hatze):
    t = np.arange(251) * 0.002
    system = MuscleSystem(hatze, CONCENTRIC, t)
    target = ReferenceForwardModel(hatze, CONCENTRIC, t)(np.clip((t - 0.034) / 0.002 + 1.0, 0.0, 1.0))
    problem = TrackingProblem(system, target, alpha=0.1, lower=0, upper=1, output_weights=[1e6])
    U = np.clip(0.6 + 0.3 * np.sin(20 * t), 0, 1)[:, None]
    G = problem.evaluate(U).G
    for i in (5, 20, 60, 150, 249):
        assert G[i, 0] == pytest.approx(_fd(problem, U, i), rel=1e-5)


# ------------------------------------------------------------------------------------------
# reconstruction on synthetic recordings


def test_ocp_recovers_rectangular_stimulation_zajac(zajac):
    proto = hillmj.Isometric(l_mtc_rel=1.0)
    rec = synthesize(zajac, proto, force_noise=0.0)
    res = reconstruct_ocp(zajac, proto, rec, alpha=0.1)
    assert res.converged
    assert res.sigma_rmse < 0.06
    assert res.output_rmse < 0.03  # N
    J = np.array([r.objective for r in res.log])
    assert np.all(np.diff(J) <= 0.0)  # monotone decrease
    assert J[-1] < 1e-3 * J[0]
    # the uniform replay and the method's own discretisation agree
    assert res.objective.total == pytest.approx(res.internal_objective, rel=1e-3)


@pytest.mark.parametrize("rel", [1.0, 1.1])
def test_ocp_recovers_rectangular_stimulation_hatze_with_small_alpha(hatze, rel):
    # Hatze's q*(σ) saturates (at l_ref, σ = 0.5 already gives q* ≈ 0.98), so α = 0.1 pulls
    # the plateau of σ* below 1 at little cost in force (to 0.66 at 1.1 l_ref); α = 2e-4
    # (≈ the thesis' α = 0.1 with the tracking term summed over 500 Hz samples) recovers σ
    proto = hillmj.Isometric(l_mtc_rel=rel)
    rec = synthesize(hatze, proto, force_noise=0.0)
    small = reconstruct_ocp(hatze, proto, rec, alpha=2e-4)
    assert small.sigma_rmse < 0.08 and small.output_rmse < 0.01
    big = reconstruct_ocp(hatze, proto, rec, alpha=0.1)
    plateau = (rec.t > 0.3) & (rec.t < 1.0)
    assert big.sigma[plateau].mean() < 0.95 < small.sigma[plateau].mean()
    assert big.sigma_rmse > 0.1 and big.output_rmse < 0.1


def test_ocp_fits_noisy_recording_to_the_noise_level(zajac):
    proto = hillmj.Isometric(l_mtc_rel=0.94)
    rec = synthesize(zajac, proto, 3, force_noise=0.05)
    res = reconstruct_ocp(zajac, proto, rec)
    assert res.converged
    assert 0.8 * 0.05 < res.output_rmse < 1.2 * 0.05
    assert res.noise_std == pytest.approx(0.05, rel=0.15)
    assert res.sigma_rmse < 0.1


@pytest.mark.parametrize("method", ["lbfgsb", "projected_gradient"])
def test_other_optimisers_reach_the_same_objective(zajac, method):
    proto = hillmj.Isometric(l_mtc_rel=1.0)
    rec = synthesize(zajac, proto, 1, force_noise=0.05)
    ref = reconstruct_ocp(zajac, proto, rec)
    other = reconstruct_ocp(zajac, proto, rec, method=method, max_iterations=2000)
    assert other.objective.total == pytest.approx(ref.objective.total, rel=1e-2)
    J = np.array([r.objective for r in other.log])
    assert np.all(np.diff(J) <= 0.0)


def test_concentric_ocp_tracks_the_lift(hatze):
    rec = synthesize(hatze, CONCENTRIC, length_noise=0.0)
    res = reconstruct_ocp(hatze, CONCENTRIC, rec)
    assert res.mode == "concentric" and res.output_name == "l_mtc_m"
    assert res.output_rmse < 2e-4  # m
    # the mass must be lifted at about the right time: σ is on before lift-off
    assert res.sigma[(rec.t > 0.04) & (rec.t < 0.06)].mean() > 0.5


def test_result_columns_and_summary_are_serialisable(zajac):
    proto = hillmj.Isometric(l_mtc_rel=1.0)
    rec = synthesize(zajac, proto)
    res = reconstruct_ocp(zajac, proto, rec, max_iterations=3)
    cols = res.columns()
    assert list(cols) == ["time_s", "sigma", "force_N", "force_N_recorded", "sigma_lo", "sigma_hi", "sigma_identified"]
    assert all(len(v) == 801 for v in cols.values())
    assert np.all(cols["sigma_lo"] <= cols["sigma_hi"]) and np.all((cols["sigma_lo"] >= 0) & (cols["sigma_hi"] <= 1))
    summary = json.loads(json.dumps(res.summary()))
    assert summary["band"]["level"] == 0.9 and summary["band"]["window_s"] == 0.02
    assert summary["method"] == "ocp" and summary["iterations"] == 3 and summary["status"] == "max_iterations"
    assert set(summary["objective"]) == {"tracking", "regularisation", "total", "alpha", "output_scale"}
    with pytest.raises(AttributeError):
        res.sigma = None  # frozen


# ------------------------------------------------------------------------------------------
# bad input


def test_bad_alpha_short_recording_and_coarse_sampling_are_named_errors(zajac):
    proto = hillmj.Isometric(l_mtc_rel=1.0)
    rec = synthesize(zajac, proto)
    for alpha in (0.0, -0.1):
        with pytest.raises(InvalidRegularisationError, match="alpha"):
            reconstruct_ocp(zajac, proto, rec, alpha=alpha)
    short = Recording(t=rec.t[:50], force=rec.force[:50])
    with pytest.raises(RecordingTooShortError, match="settling time"):
        reconstruct_ocp(zajac, proto, short)
    with pytest.raises(RecordingError, match="needs the l_mtc_m column"):
        reconstruct_ocp(zajac, CONCENTRIC, rec)


def test_settling_time_is_the_95_percent_rise_time(zajac):
    ts = settling_time(zajac, hillmj.Isometric(l_mtc_rel=1.0))
    assert 0.3 < ts < 0.6
    r = hillmj.simulate(zajac, hillmj.Isometric(stimulation=hillmj.Stimulation.step(0.05), t_span=(0, 3)), dt=1e-3)
    rise = r.F_MTC - r.F_MTC[0]
    assert np.interp(ts + 0.05, r.t, rise) == pytest.approx(0.95 * rise[-1], rel=0.01)


def test_target_out_of_reach_warns_and_follows_the_bound(zajac):
    proto = hillmj.Isometric(l_mtc_rel=1.0)
    rec = synthesize(zajac, proto, force_noise=0.0)
    too_big = Recording(t=rec.t, force=rec.force + np.where((rec.t > 0.5) & (rec.t < 1.0), 15.0, 0.0))
    with pytest.warns(TargetOutOfReachWarning, match="achievable band"):
        res = reconstruct_ocp(zajac, proto, too_big)
    assert res.achievable is not None and not res.achievable.reachable
    assert res.achievable.max_excess == pytest.approx(15.0, abs=1.0)
    window = (rec.t > 0.55) & (rec.t < 0.95)
    assert res.sigma[window].min() > 0.99  # at the upper bound, not diverging
    # as close to the σ ≡ 1 envelope as the history (σ* follows the recording until t = 0.5 s) allows
    assert np.all(res.output[window] <= res.achievable.upper[window] + 1e-6)
    assert np.all(res.output[window] > res.achievable.upper[window] - 1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        reconstruct_ocp(zajac, proto, rec, max_iterations=1)  # within reach: no warning


def test_noise_estimate_of_white_noise_on_a_smooth_signal():
    rng = np.random.default_rng(0)
    t = np.linspace(0, 1, 2001)
    y = 10 * np.sin(3 * t) + 0.07 * rng.standard_normal(t.size)
    assert estimate_noise_std(y, t) == pytest.approx(0.07, rel=0.1)


def test_reconstruct_ocp_optimises_through_a_pluggable_system(zajac):
    # the hook the MuJoCo rig will use: any object with the sweep interface
    proto = hillmj.Isometric(l_mtc_rel=1.0)
    rec = synthesize(zajac, proto)
    inner = MuscleSystem(zajac, proto, rec.t)
    calls = []

    class Counting:
        t, n_controls, n_outputs = inner.t, 1, 1

        def simulate(self, U):
            calls.append("simulate")
            return inner.simulate(U)

        def linearise(self, U):
            calls.append("linearise")
            return inner.linearise(U)

        def adjoint(self, bufs, R):
            return inner.adjoint(bufs, R)

        def tangent(self, bufs, dU):
            return inner.tangent(bufs, dU)

    res = reconstruct_ocp(zajac, proto, rec, system=Counting(), max_iterations=5)
    ref = reconstruct_ocp(zajac, proto, rec, max_iterations=5)
    assert "linearise" in calls and res.objective.total == pytest.approx(ref.objective.total, rel=1e-12)


def test_reduced_gradient_with_tracking_at_100_hz_samples_matches_central_differences(zajac):
    # a 100 Hz recording is optimised on the 500 Hz internal grid and tracked at its samples only
    # (weights 0 between): the adjoint gradient must be that of this discretised objective
    from hillmj.control.ocp import trapezoid_weights
    from hillmj.reconstruction.problem import internal_grid

    t_rec = np.arange(161) * 0.01
    grid, samples = internal_grid(t_rec)
    assert grid.shape == (801,) and np.array_equal(grid[samples], t_rec)
    proto = hillmj.Isometric(l_mtc_rel=1.0)
    system = MuscleSystem(zajac, proto, grid)
    weights = np.zeros(grid.shape[0])
    weights[samples] = trapezoid_weights(t_rec)
    target = system.forces(_pulse_samples(grid)) + 0.05 * np.random.default_rng(1).standard_normal(801)
    problem = TrackingProblem(system, target, alpha=0.1, lower=0, upper=1, tracking_weights=weights)
    U = np.clip(0.5 + 0.3 * np.sin(7 * grid), 0, 1)[:, None]
    ev = problem.evaluate(U)
    # between samples the target does not count: moving it there leaves J unchanged
    shifted = target.copy()
    shifted[3] += 10.0
    other = TrackingProblem(system, shifted, alpha=0.1, lower=0, upper=1, tracking_weights=weights)
    assert other.evaluate(U, False).objective == pytest.approx(ev.objective, rel=1e-14)
    for i in (0, 3, 10, 52, 200, 401, 797, 800):
        assert ev.G[i, 0] == pytest.approx(_fd(problem, U, i), rel=3e-5, abs=1e-9)
    # the Gauss-Newton product uses the same weights: vᵀ(H v) equals |W^½ S v|² + α vᵀ diag(w) v
    v = np.random.default_rng(2).standard_normal((801, 1))
    dY = system.tangent(ev.buffers, v)
    expected = float(np.sum(weights * dY[:, 0] ** 2) + 0.1 * np.sum(problem.weights * v[:, 0] ** 2))
    assert float(v[:, 0] @ problem.gauss_newton_product(ev, v)[:, 0]) == pytest.approx(expected, rel=1e-10)


def test_100_hz_and_500_hz_recordings_of_one_force_give_the_same_sigma(zajac):
    # the same noise-free force sampled at 100 Hz and at 500 Hz: both are optimised on the
    # 500 Hz grid; fewer samples track the same signal, so σ* must agree closely
    proto = hillmj.Isometric(l_mtc_rel=1.0, stimulation=Stimulation.pulse(0.1, 1.1, 0.8), t_span=(0.0, 1.6))
    fine = synthesize(zajac, proto, 0, sample_rate=500.0, force_noise=0.0)
    coarse = Recording(t=fine.t[::5], force=fine.force[::5], sigma=fine.sigma[::5], meta=fine.meta)
    r5 = reconstruct_ocp(zajac, proto, fine, alpha=1e-3, uncertainty=False)
    r1 = reconstruct_ocp(zajac, proto, coarse, alpha=1e-3, uncertainty=False)
    assert r1.t.shape == (161,) and r1.grid_t.shape == (801,)
    inner = (fine.t > 0.15) & (fine.t < 1.0)
    assert np.sqrt(np.mean((r1.grid_sigma - r5.sigma)[inner] ** 2)) < 0.02
    assert r1.output_rmse < 0.05  # N, of a 30 N muscle: it fits the samples
    assert np.abs(r1.output - r5.output[::5]).max() < 0.05
