"""The MuJoCo rig as a stimulation-reconstruction engine (hillmj.reconstruction.mujoco_engine).

Replay agreement with the reference forward model, the adjoint OCP optimised through the rig,
ASM with the rig as fine model, apparatus effects, input errors. Numbers measured when the
tests were written are in the comments; the bounds leave room for platform rounding only where
the number is a property of the method, and are the issue's acceptance bounds otherwise.
"""

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

import hillmj
from hillmj.control.ocp import TrackingProblem
from hillmj.mujoco import IsometricRig, PulleyRig, run
from hillmj.reconstruction import (
    EngineError,
    MuscleSystem,
    ReferenceForwardModel,
    reconstruct_asm,
    reconstruct_ocp,
)
from hillmj.reconstruction.mujoco_engine import MujocoForwardModel, MujocoSystem
from hillmj.reconstruction.problem import evaluate_stimulation
from hillmj.stimulation import Stimulation
from hillmj.targets import synthesize

F_MAX = 30.0
ISO = hillmj.Isometric(l_mtc_rel=1.0)
CONC = hillmj.Concentric(mass=0.1, l_mtc_rel=0.97, t_stim=0.034, t_span=(0.0, 0.5))


@pytest.fixture(scope="module")
def zajac():
    return hillmj.load_muscle("piglet_soleus", activation="ch7_zajac")


@pytest.fixture(scope="module")
def hatze():
    return hillmj.load_muscle("piglet_soleus", activation="start")


@pytest.fixture(scope="module")
def iso_rec(zajac):
    return synthesize(zajac, ISO, 1, force_noise=0.05)


@pytest.fixture(scope="module")
def conc_rec(hatze):
    return synthesize(hatze, CONC, length_noise=0.0)


def rms(a, b):
    return float(np.sqrt(np.mean((np.asarray(a) - np.asarray(b)) ** 2)))


def wiggly(t):
    """A σ like a reconstructed one: a rise, a plateau with sample-level wiggles, a fall."""
    rng = np.random.default_rng(3)
    base = np.clip((t - 0.1) / 0.05, 0, 1) * np.clip((1.15 - t) / 0.05, 0, 1)
    return np.clip(0.8 * base + 0.05 * rng.standard_normal(t.size), 0.0, 1.0)


# ------------------------------------------------------------------------------------------
# replay


def test_exact_stimulation_replay_agrees_between_engines_and_with_the_protocol(hatze, conc_rec):
    """replay(Stimulation) runs the exact pulse on both engines (what J of the truth uses): the
    rig agrees with the reference model, and the reference with a plain simulate() of the lift."""
    t = conc_rec.t
    pulse = Stimulation.step(0.034)
    ref = ReferenceForwardModel(hatze, CONC, t)
    rig = MujocoForwardModel(hatze, CONC, t)
    y_ref, y_rig = ref.replay(pulse), rig.replay(pulse)
    direct = hillmj.simulate(hatze, dataclasses.replace(CONC, stimulation=pulse), t_eval=t,
                             initial_state=ref.initial_state)  # fmt: skip
    assert np.max(np.abs(y_ref - direct.l_MTC)) < 1e-9
    assert rms(y_rig, y_ref) < 1e-6  # 1 µm; the sampled σ (a 2 ms ramp at the switch) is 36 µm off
    assert rms(ref(pulse(t)), y_ref) > 1e-5


@pytest.mark.parametrize("activation", ["start", "ch7_zajac"])
def test_isometric_replay_agrees_with_the_reference_forward_model(activation, iso_rec):
    m = hillmj.load_muscle("piglet_soleus", activation=activation)
    t = iso_rec.t
    ref = ReferenceForwardModel(m, ISO, t)
    fwd = MujocoForwardModel(m, ISO, t)
    assert fwd.name == "mujoco" and fwd.output_name == "force_N" and fwd.timestep == pytest.approx(1e-4)
    for sigma in (iso_rec.sigma, wiggly(t)):
        err = 100 * rms(fwd(sigma), ref(sigma)) / F_MAX
        # measured 6e-5 % (Hatze 7e-5 %) of F_max; the bound is 0.5 %
        assert err < 1e-3
    # MuJoCo holds ctrl over each 0.1 ms step: σ at the step start lags by h/2 (first order,
    # 0.014 %); the step mean (default) is second order
    lagging = MujocoForwardModel(m, ISO, t, rig=fwd.rig, hold="step_start")
    err_start = 100 * rms(lagging(iso_rec.sigma), ref(iso_rec.sigma)) / F_MAX
    assert 5e-3 < err_start < 0.05
    assert fwd.n_calls == 2 and lagging.n_calls == 1


def test_replay_starts_at_rest_whatever_sigma_t0_is(zajac, iso_rec):
    t = iso_rec.t
    ones = np.ones(t.size)
    f_pas = hillmj.find_equilibrium(zajac, ISO.initial_length(zajac), 0.0).f_mtc
    f_act = hillmj.find_equilibrium(zajac, ISO.initial_length(zajac), 1.0).f_mtc
    r = MujocoForwardModel(zajac, ISO, t).simulate(ones)
    assert r.F_MTC[0] == pytest.approx(f_pas, abs=1e-6)
    assert r.F_MTC[-1] == pytest.approx(f_act, abs=0.01)  # 1.6 s of σ = 1 settle
    np.testing.assert_allclose(r.F_MTC, ReferenceForwardModel(zajac, ISO, t).simulate(ones).F_MTC, atol=1e-3)
    np.testing.assert_array_equal(r.sigma, ones)
    assert r.engine == "mujoco" and r.extra["hold"] == "step_mean"
    # the ctrl of the step starting at each sample is the step's mean of the linear σ
    h = 1e-4
    sig = wiggly(t)
    r = MujocoForwardModel(zajac, ISO, t).simulate(sig)
    np.testing.assert_allclose(r.extra["ctrl"][:-1], np.interp(t[:-1] + h / 2, t, sig), atol=1e-12)


def test_run_initial_sigma_sets_the_starting_equilibrium(zajac):
    proto = hillmj.Isometric(l_mtc_rel=1.0, stimulation=Stimulation.constant(1.0), t_span=(0.0, 0.01))
    rig = IsometricRig(zajac)
    l0 = proto.initial_length(zajac)
    default = run(rig, proto, dt=1e-3)  # σ(t0) = 1: starts fully active, as hillmj.simulate
    at_rest = run(rig, proto, dt=1e-3, initial_sigma=0.0)
    assert default.F_MTC[0] == pytest.approx(hillmj.find_equilibrium(zajac, l0, 1.0).f_mtc, abs=1e-6)
    assert at_rest.F_MTC[0] == pytest.approx(hillmj.find_equilibrium(zajac, l0, 0.0).f_mtc, abs=1e-6)
    assert at_rest.sigma[0] == 1.0 and at_rest.F_MTC[-1] > at_rest.F_MTC[0] + 0.05
    with pytest.raises(ValueError, match=r"initial_sigma = 1.5 is invalid"):
        run(rig, proto, initial_sigma=1.5)


def test_concentric_replay_agrees_with_the_reference_forward_model(hatze, conc_rec):
    t = conc_rec.t
    ref = ReferenceForwardModel(hatze, CONC, t).simulate(conc_rec.sigma)
    fwd = MujocoForwardModel(hatze, CONC, t)
    r = fwd.simulate(conc_rec.sigma)
    assert fwd.output_name == "l_mtc_m"
    np.testing.assert_array_equal(fwd(conc_rec.sigma), r.l_MTC)
    # measured: 0.0008 % F_max (issue's bound 1 %), l_MTC 0.18 µm RMS over a 9.2 mm lift
    assert 100 * rms(r.F_MTC, ref.F_MTC) / F_MAX < 0.01
    assert rms(r.l_MTC, ref.l_MTC) < 1e-6
    assert ref.l_MTC[0] - ref.l_MTC.min() > 9e-3
    # lift-off within one sample (2 ms) of the reference's located event
    assert r.events[0].t == pytest.approx(ref.events[0].t, abs=2e-3)


def test_realistic_apparatus_replays_measurably_differently(zajac, hatze, iso_rec, conc_rec):
    t = iso_rec.t
    ref = ReferenceForwardModel(zajac, ISO, t)(iso_rec.sigma)
    real = MujocoForwardModel(zajac, ISO, t, apparatus="realistic")
    r = real.simulate(iso_rec.sigma)
    # the 50 kN/m transducer lets the MTC shorten (≈ 0.5 mm at the plateau): measured 2.8 % F_max
    # RMS below the clamped reference (ideal rig: 6e-5 %)
    assert 1.0 < 100 * rms(real.output(r), ref) / F_MAX < 5.0
    assert np.mean(real.output(r) - ref) < 0
    assert 3e-4 < ISO.initial_length(zajac) - r.l_MTC.min() < 8e-4
    assert MujocoSystem(zajac, ISO, t, forward=real).linearise_along_mode == "reference"
    # pulley rig: compliant rope, pulley inertia, friction, 5 g hook: measured 62 µm RMS of
    # l_MTC (ideal rig: 0.18 µm)
    tc = conc_rec.t
    ref_l = ReferenceForwardModel(hatze, CONC, tc)(conc_rec.sigma)
    real_c = MujocoForwardModel(hatze, CONC, tc, apparatus="realistic")
    assert 2e-5 < rms(real_c(conc_rec.sigma), ref_l) < 2e-4
    assert MujocoSystem(hatze, CONC, tc, forward=real_c).linearise_along_mode == "rig"


# ------------------------------------------------------------------------------------------
# the OCP through the rig


def test_rig_gradient_matches_finite_differences_of_the_rig_objective(zajac, iso_rec):
    t = iso_rec.t
    sig = 0.4 + 0.2 * np.sin(2 * np.pi * t / 0.8)
    d = np.cos(2 * np.pi * t / 0.5) * np.exp(-(((t - 0.6) / 0.3) ** 2))
    system = MujocoSystem(zajac, ISO, t)
    assert system.linearise_along_mode == "rig"
    problem = TrackingProblem(system, iso_rec.force, alpha=0.1, lower=0.0, upper=1.0)
    ev = problem.evaluate(sig[:, None])
    slope = float(np.sum(ev.G[:, 0] * d))
    eps = 1e-3
    fd = (
        problem.evaluate((sig + eps * d)[:, None], False).objective
        - problem.evaluate((sig - eps * d)[:, None], False).objective
    ) / (2 * eps)
    assert slope == pytest.approx(fd, rel=1e-3)  # measured 1.9e-4
    # and it is the reference model's discrete-adjoint gradient to the rig-reference mismatch
    ref_ev = TrackingProblem(MuscleSystem(zajac, ISO, t), iso_rec.force, alpha=0.1, lower=0.0, upper=1.0).evaluate(
        sig[:, None]
    )
    assert np.linalg.norm(ev.G - ref_ev.G) < 1e-4 * np.linalg.norm(ref_ev.G)
    assert ev.objective == pytest.approx(ref_ev.objective, rel=1e-4)
    assert system.n_linearisations == 1 and system.n_simulations == 2 and system.forward.n_calls == 3


def test_ocp_through_the_isometric_rig_matches_the_reference_ocp(zajac, iso_rec):
    ref = reconstruct_ocp(zajac, ISO, iso_rec)
    system = MujocoSystem(zajac, ISO, iso_rec.t)
    res = reconstruct_ocp(zajac, ISO, iso_rec, system=system, engine=system.forward)
    assert res.engine == "mujoco" and res.converged
    # measured: J 0.051619 on the rig against 0.0516189, σ RMSE vs truth 0.0456 both, the two σ
    # 6e-5 apart (RMS)
    assert res.objective.total == pytest.approx(ref.objective.total, rel=1e-3)
    assert res.internal_objective == pytest.approx(res.objective.total, rel=1e-9)
    assert abs(res.sigma_rmse - ref.sigma_rmse) < 2e-3
    assert rms(res.sigma, ref.sigma) < 5e-3
    # optimised for the rig: at least as good there as the reference optimum replayed on it
    _, on_rig = evaluate_stimulation(system.forward, iso_rec.t, ref.sigma, ref.target, 0.1, 1.0)
    assert res.objective.total <= on_rig.total * (1 + 1e-5)


def test_ocp_through_the_pulley_rig_matches_the_reference_ocp(hatze, conc_rec):
    ref = reconstruct_ocp(hatze, CONC, conc_rec)
    system = MujocoSystem(hatze, CONC, conc_rec.t, timestep=5e-4)  # 4x faster, l_MTC within 0.5 µm
    res = reconstruct_ocp(hatze, CONC, conc_rec, system=system, engine=system.forward)
    assert res.converged and res.output_name == "l_mtc_m"
    # measured: J 0.02131 against 0.021316, σ RMSE vs truth 0.2397 against 0.2399
    assert res.objective.total == pytest.approx(ref.objective.total, rel=5e-3)
    assert abs(res.sigma_rmse - ref.sigma_rmse) < 0.01
    assert res.output_rmse < 2 * ref.output_rmse + 1e-6


@pytest.mark.slow
def test_ocp_through_the_realistic_isometric_rig_beats_the_reference_optimum(zajac, iso_rec):
    real = MujocoForwardModel(zajac, ISO, iso_rec.t, apparatus="realistic")
    ref = reconstruct_ocp(zajac, ISO, iso_rec, engine=real)  # optimised on the reference, scored on the rig
    auto = reconstruct_ocp(zajac, ISO, iso_rec, system=MujocoSystem(zajac, ISO, iso_rec.t, forward=real), engine=real)
    along_rig = reconstruct_ocp(
        zajac, ISO, iso_rec, system=MujocoSystem(zajac, ISO, iso_rec.t, forward=real, linearise_along="rig"),
        engine=real,
    )  # fmt: skip
    # measured: 0.6217 (reference σ on the rig), 0.5151 (auto = along the reference), 0.5172 (along the rig)
    assert auto.objective.total < 0.9 * ref.objective.total
    assert auto.objective.total <= along_rig.objective.total * (1 + 1e-3)
    assert along_rig.objective.total < 0.9 * ref.objective.total


# ------------------------------------------------------------------------------------------
# ASM with the rig as fine model


def test_asm_with_the_rig_as_fine_model_isometric_zajac(zajac, iso_rec):
    ref = reconstruct_asm(zajac, ISO, iso_rec)
    fwd = MujocoForwardModel(zajac, ISO, iso_rec.t)
    res = reconstruct_asm(zajac, ISO, iso_rec, engine=fwd)  # the engine is the fine model
    assert res.converged and res.engine == "mujoco"
    assert fwd.n_calls == res.n_model_evaluations + 1  # the fine evaluations and the final replay
    # the thresholds of the reference test; measured J 0.05291 (reference 0.05296), 21 steps each
    assert res.output_rmse < 2 * 0.05
    assert res.sigma_rmse < 0.06
    assert res.objective.total == pytest.approx(ref.objective.total, rel=0.05)
    assert abs(res.iterations - ref.iterations) <= 5


def test_asm_with_the_rig_as_fine_model_concentric(hatze, conc_rec):
    ref = reconstruct_asm(hatze, CONC, conc_rec)
    fwd = MujocoForwardModel(hatze, CONC, conc_rec.t)
    res = reconstruct_asm(hatze, CONC, conc_rec, fine=fwd, engine=fwd)
    assert res.converged and ref.converged
    # measured: output RMSE 4.7 µm (reference 8.3 µm), σ RMSE 0.064 both, 14 steps each
    assert res.output_rmse < 5e-5
    assert res.sigma_rmse < 0.1
    assert abs(res.iterations - ref.iterations) <= 5


# ------------------------------------------------------------------------------------------
# one rig across calls, errors


def test_one_rig_serves_every_call(zajac, iso_rec):
    rig = IsometricRig(zajac)
    fwd = MujocoForwardModel(zajac, ISO, iso_rec.t, rig=rig)
    system = MujocoSystem(zajac, ISO, iso_rec.t, forward=fwd)
    assert system.forward is fwd and fwd.rig is rig
    y1 = fwd(iso_rec.sigma)
    X, Y = system.simulate(iso_rec.sigma)
    np.testing.assert_array_equal(Y[:, 0], y1)  # deterministic, reset per call
    assert X.shape == (iso_rec.t.size, 2) and fwd.n_calls == 2
    assert "MujocoSystem" in repr(system) and "isometric rig" in repr(fwd)


def test_hillmj_reconstruction_does_not_import_mujoco():
    code = (
        "import sys, hillmj, hillmj.control, hillmj.reconstruction as r; assert 'mujoco' not in sys.modules; "
        "r.MujocoForwardModel; assert 'mujoco' in sys.modules"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_bad_inputs_raise_named_errors(zajac, hatze, iso_rec):
    t = iso_rec.t
    with pytest.raises(EngineError, match=r"timestep 0.3 ms does not divide the sampling interval 2 ms"):
        MujocoForwardModel(zajac, ISO, t, timestep=3e-4)
    with pytest.raises(EngineError, match=r"does not divide the sampling interval"):
        MujocoForwardModel(zajac, ISO, np.r_[t[:10], t[10:] + 5e-5])
    with pytest.raises(EngineError, match="strictly increasing"):
        MujocoForwardModel(zajac, ISO, np.r_[t[:5], t[3]])
    with pytest.raises(EngineError, match="at least 2 samples"):
        MujocoForwardModel(zajac, ISO, [0.0])
    with pytest.raises(EngineError, match="experiment Isotonic is not supported"):
        MujocoForwardModel(zajac, hillmj.Isotonic(load=8.0), t)
    with pytest.raises(EngineError, match="a PulleyRig cannot run Isometric"):
        MujocoForwardModel(zajac, ISO, t, rig=PulleyRig(zajac))
    with pytest.raises(EngineError, match="rig's muscle differs"):
        MujocoForwardModel(zajac, ISO, t, rig=IsometricRig(hatze))
    with pytest.raises(EngineError, match="either rig= or apparatus=/timestep="):
        MujocoForwardModel(zajac, ISO, t, rig=IsometricRig(zajac), timestep=5e-4)
    with pytest.raises(EngineError, match="apparatus setting 'lab' is invalid"):
        MujocoForwardModel(zajac, ISO, t, apparatus="lab")
    with pytest.raises(
        EngineError, match="expected 'ideal', 'realistic' or an apparatus object of type IsometricApparatus"
    ):
        MujocoForwardModel(zajac, ISO, t, apparatus=hillmj.mujoco.PulleyApparatus())
    with pytest.raises(EngineError, match="timestep = -0.001 is invalid"):
        MujocoForwardModel(zajac, ISO, t, timestep=-1e-3)
    with pytest.raises(EngineError, match="hold = 'midpoint' is invalid"):
        MujocoForwardModel(zajac, ISO, t, hold="midpoint")
    fwd = MujocoForwardModel(zajac, ISO, t[:101])
    with pytest.raises(EngineError, match=r"σ has shape \(100,\), expected one sample per grid time \(101,\)"):
        fwd(np.zeros(100))
    with pytest.raises(EngineError, match="non-finite sample at index 7"):
        fwd(np.where(np.arange(101) == 7, np.nan, 0.0))
    with pytest.raises(EngineError, match="linearise_along = 'both' is invalid"):
        MujocoSystem(zajac, ISO, t[:101], forward=fwd, linearise_along="both")
    with pytest.raises(EngineError, match="another time grid"):
        MujocoSystem(zajac, ISO, t[:51], forward=fwd)
    with pytest.raises(EngineError, match="another muscle or experiment"):
        MujocoSystem(zajac, dataclasses.replace(ISO, l_mtc_rel=0.9), t[:101], forward=fwd)
    heavy_passive = hillmj.Concentric(mass=0.01, l_mtc_rel=1.0, t_span=(0.0, 0.5))
    with pytest.raises(ValueError, match="already exceeds its weight"):
        MujocoForwardModel(hatze, heavy_passive, t[:251])
    assert issubclass(EngineError, ValueError)
