"""The four contraction modes against an independent solve_ivp implementation, and solver behaviour."""

import dataclasses
import math

import independent_model as IM
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hillmj
from hillmj import Concentric, Isometric, Isotonic, QuickRelease, Stimulation
from hillmj.dynamics import CLAMPED, INERTIAL, ISOTONIC, PRESCRIBED
from hillmj.equilibrium import find_equilibrium
from hillmj.forces import invalid_state_reason

CASES = [
    ("isometric", Isometric(l_mtc_rel=0.88), dict(stim=IM.PiecewiseStim([0.1, 1.1], [0, 1, 0]), t_end=1.6)),
    ("isometric", Isometric(l_mtc_rel=1.06), dict(stim=IM.PiecewiseStim([0.1, 1.1], [0, 1, 0]), t_end=1.6)),
    ("isotonic", Isotonic(load=5.0), dict(stim=IM.PiecewiseStim([0.1, 1.1], [0, 1, 0]), t_end=1.6, load=5.0, t_ramp=1.1, v_ramp=0.05)),
    ("isotonic", Isotonic(load=16.0), dict(stim=IM.PiecewiseStim([0.1, 1.1], [0, 1, 0]), t_end=1.6, load=16.0, t_ramp=1.1, v_ramp=0.05)),
    ("quick_release", QuickRelease(mass=0.2), dict(stim=IM.PiecewiseStim([], [1.0]), t_end=0.5, mass=0.2, t_release=0.2)),
    ("quick_release", QuickRelease(mass=1.0), dict(stim=IM.PiecewiseStim([], [1.0]), t_end=0.5, mass=1.0, t_release=0.2)),
    ("concentric", Concentric(mass=0.1), dict(stim=IM.PiecewiseStim([0.5], [0, 1]), t_end=1.0, mass=0.1)),
    ("concentric", Concentric(mass=1.0), dict(stim=IM.PiecewiseStim([0.5], [0, 1]), t_end=1.0, mass=1.0)),
]  # fmt: skip


@pytest.mark.parametrize("mode,proto,kw", CASES, ids=[f"{c[0]}-{i}" for i, c in enumerate(CASES)])
@pytest.mark.parametrize("activation", ["ch7_zajac", "start"])
def test_modes_match_independent_solve_ivp(mode, proto, kw, activation):
    m = hillmj.load_muscle("piglet_soleus", activation=activation)
    P = IM.params_of(m)
    l0 = proto.initial_length(m)
    q_start = None
    initial = None
    if activation == "start" and kw["stim"](0.0) == 0.0:
        # the plain q-form cannot start at q0 (semi-stable point): both start just above it
        q_start = m.activation.q0 + 1e-12
        eq = find_equilibrium(m, l0, 0.0)
        initial = (q_start, eq.l_ce, l0, 0.0)
    r = hillmj.simulate(m, proto, rtol=1e-10, dt=2e-3, initial_state=initial)
    F, L = IM.run_mode(P, mode, l0, r.t, q_start=q_start, **kw)
    err_f = np.max(np.abs(F - r.F_MTC)) / m.ce.f_max
    err_l = np.max(np.abs(L - r.l_MTC)) / m.ce.l_ce_opt
    # Zajac is smooth; Hatze from rest is limited by the plain q-form's resolution of q - q0 ~ 1e-12
    tol = 2e-7 if activation == "ch7_zajac" else 3e-5
    assert err_f < tol and err_l < tol, (err_f, err_l)


def test_isotonic_phase_holds_the_load(piglet):
    r = hillmj.simulate(piglet, Isotonic(load=8.0), dt=1e-3)
    iso = r.phase == ISOTONIC
    assert iso.sum() > 100
    np.testing.assert_allclose(r.F_MTC[iso], 8.0, atol=1e-6)
    kinds = [(e.phase_before, e.phase_after) for e in r.events]
    assert (
        kinds[0] == ("clamped", "isotonic")
        and ("isotonic", "prescribed") in kinds
        and kinds[-1] == ("prescribed", "clamped")
    )
    assert r.l_MTC.max() <= piglet.l_mtc_ref * (1 + 1e-12)  # the stop holds the initial length
    ramp = r.phase == PRESCRIBED
    np.testing.assert_allclose(np.gradient(r.l_MTC[ramp], r.t[ramp])[2:-2], 0.05, rtol=1e-6)


def test_quick_release_obeys_newton(piglet):
    r = hillmj.simulate(piglet, QuickRelease(mass=0.6), dt=1e-4, rtol=1e-10)
    free = (r.phase == INERTIAL) & (r.t > 0.21)
    acc = np.gradient(r.v_MTC, r.t)
    np.testing.assert_allclose(acc[free][5:-5], 9.81 - r.F_MTC[free][5:-5] / 0.6, rtol=1e-3, atol=1e-2)
    assert r.phase[r.t < 0.2].max() == CLAMPED
    # fully stimulated from the σ = 1 equilibrium: force constant until release
    assert np.ptp(r.F_MTC[r.t < 0.2]) < 1e-8


def test_concentric_lift_off_at_the_weight_and_table_constraint(piglet):
    mass = 0.4
    r = hillmj.simulate(piglet, Concentric(mass=mass), dt=1e-4)
    lift = r.events[0]
    assert lift.phase_after == "inertial"
    i = np.searchsorted(r.t, lift.t)
    assert r.F_MTC[i - 1] <= mass * 9.81 + 1e-6 and r.F_MTC[i + 1] >= mass * 9.81 - 1e-3
    assert r.l_MTC.max() <= 0.97 * piglet.l_mtc_ref * (1 + 1e-12)
    assert r.l_MTC.min() < 0.97 * piglet.l_mtc_ref - 1e-3  # it was lifted


def test_isometric_error_shrinks_with_tolerance(piglet):
    """The adaptive integrator's error falls by about 10 per decade of rtol (5th order)."""
    ref = hillmj.simulate(piglet, "isometric", rtol=1e-13, dt=2e-3)
    errs, steps = [], []
    for rtol in (1e-6, 1e-7, 1e-8, 1e-9):
        r = hillmj.simulate(piglet, "isometric", rtol=rtol, dt=2e-3)
        errs.append(np.abs(r.F_MTC - ref.F_MTC).max() / np.abs(ref.F_MTC).max())
        steps.append(r.stats.n_steps)
    errs = np.array(errs)
    assert np.all(np.diff(np.log10(errs)) < -0.5)
    assert errs[2] < 1e-6  # the benchmark's accuracy target at the default rtol
    slope = np.polyfit(np.log(steps), np.log(errs), 1)[0]
    assert -7.0 < slope < -4.0, slope  # error ∝ steps^-5


def test_fixed_step_order_five(piglet):
    """With rejections disabled and a fixed step, the global error converges at order 5."""
    eq = find_equilibrium(piglet, piglet.l_mtc_ref, 0.3)
    proto = Isometric(stimulation=Stimulation.constant(1.0), t_span=(0.0, 0.2))
    init = (eq.q, eq.l_ce, eq.l_mtc, 0.0)
    ref = hillmj.simulate(piglet, proto, rtol=1e-13, initial_state=init, dt=0.01)
    errs = []
    hs = (4e-3, 2e-3, 1e-3)
    for h in hs:
        r = hillmj.simulate(piglet, proto, rtol=0.9, atol=1e3, max_step=h, initial_state=init, dt=0.01)
        assert r.stats.n_rejected == 0
        assert r.branch.max() == 0  # concentric throughout: a smooth problem
        errs.append(np.abs(r.l_CE - ref.l_CE).max())
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all((orders > 4.5) & (orders < 7.5)), orders  # at least 5th order


def test_piecewise_linear_stimulation(piglet):
    stim = Stimulation.piecewise_linear([0.1, 0.3, 0.6, 0.8], [0.0, 0.7, 0.7, 0.0])
    r = hillmj.simulate(piglet, "isometric", stimulation=stim)
    np.testing.assert_allclose(r.sigma, np.interp(r.t, [0.1, 0.3, 0.6, 0.8], [0, 0.7, 0.7, 0]))
    assert r.F_MTC.max() > 10


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    scale=st.lists(st.floats(0.8, 1.25), min_size=19, max_size=19),
    activation=st.sampled_from(["start", "ch7_zajac", "model5b", "model1"]),
    levels=st.lists(st.floats(0.0, 1.0), min_size=2, max_size=6),
    l_rel=st.floats(0.85, 1.12),
)
def test_property_no_nan_q_bounded_see_nonnegative(scale, activation, levels, l_rel):
    m = hillmj.load_muscle("piglet_soleus", activation=activation)
    arr = m.to_array()
    arr[:19] *= np.array(scale)
    try:
        m = m.from_array(arr)
    except ValueError:
        return  # e.g. a PEE slack beyond its normalisation length: rejected at construction
    times = np.linspace(0.1, 1.0, len(levels))
    stim = Stimulation.piecewise_constant(times, [0.0, *levels])
    try:
        r = hillmj.simulate(m, Isometric(l_mtc_rel=l_rel, stimulation=stim), dt=2e-3)
    except hillmj.NoEquilibriumError:
        assert l_rel * m.l_mtc_ref <= m.see.l_see0 * 1.05  # only when the tendon is (nearly) slack
        return
    except ValueError as exc:
        # a soft tendon stretched past the model's range at rest is refused (#16), and only then
        assert "outside the model's valid region" in str(exc)
        eq = find_equilibrium(m, l_rel * m.l_mtc_ref, 0.0)
        assert invalid_state_reason(m, float(eq.state[1]), float(eq.state[2])) is not None
        return
    cols = r.columns()
    for name, col in cols.items():
        assert np.all(np.isfinite(col)), name
    # q in [q0, 1] up to the integration tolerance (Zajac at σ = 1 approaches q* = 1 itself)
    assert r.q.min() >= m.activation.q0 - 1e-9 and r.q.max() <= 1.0 + 1e-9
    assert r.F_SEE.min() >= 0.0


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(mode="isometric", rtol=0.0), "rtol = 0.0 is invalid"),
        (dict(mode="isometric", t_eval=[0.0, 0.5, 0.4]), "strictly increasing"),
        (dict(mode="isometric", t_eval=[0.0, 2.0]), "outside the protocol window"),
        (dict(mode="isometric", dt=-1.0), "dt = -1.0 is invalid"),
        (dict(mode="isometric", initial_state=(0.5, 0.01)), "initial_state"),
        (dict(mode="isometric", initial_state=(2.0, 0.01, 0.06, 0.0)), "initial_state q = 2.0"),
        (dict(mode="isometric", l_mtc_rel=-1.0), "Isometric.l_mtc_rel = -1.0"),
        (dict(mode="isotonic", load=-5.0), r"Isotonic.load = -5.0 is invalid: expected a value > 0 \(lever load, N\)"),
        (dict(mode="isotonic", load=1.0), "passive force is already"),
        (dict(mode="quick_release", mass=0.0), r"QuickRelease.mass = 0.0 is invalid: expected a value > 0 \(released"),
        (dict(mode="concentric", mass=math.nan), "Concentric.mass = nan is invalid: expected a finite number"),
        (dict(mode="concentric", mass=0.05, l_mtc_rel=1.0), "already exceeds its weight"),
        (dict(mode="flying"), "unknown contraction mode 'flying'"),
        (dict(mode="isometric", mass=1.0), "unknown option"),
        (dict(mode="isometric", l_mtc_rel=0.6), "no equilibrium at l_mtc"),
    ],
)
def test_bad_input_gives_named_errors(piglet, kwargs, match):
    kwargs = dict(kwargs)
    mode = kwargs.pop("mode")
    with pytest.raises(ValueError, match=match):
        hillmj.simulate(piglet, mode, **kwargs)


def test_callable_and_sampled_stimulation(piglet):
    """A callable σ(t) or a (t, σ) pair is accepted and gives the same run as the explicit signal."""
    f = lambda t: 0.5 * (1 - np.cos(2 * np.pi * np.clip(t - 0.1, 0, 1)))  # noqa: E731
    grid = np.linspace(0.0, 1.6, 1601)
    r_call = hillmj.simulate(piglet, "isometric", stimulation=f)
    r_pair = hillmj.simulate(piglet, "isometric", stimulation=(grid, f(grid)))
    r_expl = hillmj.simulate(piglet, "isometric", stimulation=Stimulation.piecewise_linear(grid, f(grid)))
    np.testing.assert_allclose(r_call.F_MTC, r_expl.F_MTC, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(r_pair.F_MTC, r_expl.F_MTC, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(r_call.sigma, f(r_call.t), atol=2e-6)
    with pytest.raises(ValueError, match="Isometric.stimulation = 3 is invalid"):
        Isometric(stimulation=3)
    with pytest.raises(ValueError, match="stimulation value 2.0"):
        hillmj.simulate(piglet, "isometric", stimulation=lambda t: 2.0 + 0 * t)


def test_stimulation_validation():
    with pytest.raises(ValueError, match="stimulation value 1.5 at index 1"):
        Stimulation.piecewise_constant([0.1], [0.0, 1.5])
    with pytest.raises(ValueError, match="strictly increasing"):
        Stimulation.piecewise_linear([0.2, 0.1], [0, 1])
    with pytest.raises(ValueError, match="len\\(values\\) = len\\(times\\) \\+ 1"):
        Stimulation.piecewise_constant([0.1, 0.2], [0.0, 1.0])


def test_solver_failure_is_reported_not_nan(piglet):
    with pytest.raises(hillmj.SimulationError, match="exceeded the maximum number of steps at t = ") as exc:
        hillmj.simulate(piglet, "isometric", max_steps=20)
    res = exc.value.result
    assert res.status is hillmj.SolverStatus.MAX_STEPS
    assert 0 < len(res) < 1601 and np.all(np.isfinite(res.F_MTC))
    r = hillmj.simulate(piglet, "isometric", max_steps=20, throw=False)
    assert not r.success and "state a = " in r.message


def test_hatze_pole_is_named(piglet):
    """ρ(l_rel) has a pole at l_CE = ℓ_ρ l_CE,opt: a state there is refused with that cause."""
    m = piglet.with_parameters(l_rho=1.05)
    with pytest.raises(hillmj.SimulationError, match="pole l_rho"):
        hillmj.simulate(m, "isometric", l_mtc_rel=1.12)
    with pytest.raises(hillmj.NoEquilibriumError, match="pole of Hatze's rho"):
        hillmj.find_equilibrium(m.with_parameters(l_see0=0.02), 0.06, 1.0)


def test_result_is_frozen_and_columns_complete(piglet):
    r = hillmj.simulate(piglet, "isometric", dt=0.01)
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.t = None
    cols = r.columns()
    assert list(cols)[:2] == ["time_s", "sigma"] and "force_N" in cols and "l_mtc_m" in cols
    assert len(r) == 161 and r.t[-1] == 1.6


@pytest.mark.parametrize(
    "proto", [Isometric(l_mtc_rel=0.94), Isotonic(load=6.0), QuickRelease(mass=0.4), Concentric(mass=0.2)]
)
def test_incremental_run_matches_one_shot(piglet, proto):
    """ProtocolRun advanced in 10 ms control intervals (as the environments do) equals simulate()."""
    from hillmj.simulate import ProtocolRun

    ref = hillmj.simulate(piglet, proto, dt=0.01, rtol=1e-10)
    stim = proto.get_stimulation()
    run = ProtocolRun(piglet, proto, rtol=1e-10)
    forces = [run.outputs()[2]]
    for t in ref.t[1:]:
        run.advance(float(t), stim.code, stim.times, stim.values)
        forces.append(run.outputs()[2])
    assert not run.failed
    np.testing.assert_allclose(forces, ref.F_MTC, atol=1e-6 * piglet.ce.f_max)
    assert [e.description for e in run.events] == [e.description for e in ref.events]


def test_a_preset_name_or_a_wrong_protocol_is_a_named_error():
    with pytest.raises(
        TypeError, match=r"muscle = 'piglet_soleus' is invalid: expected a hillmj.Muscle \(hillmj.load_muscle"
    ):
        hillmj.simulate("piglet_soleus", hillmj.Isometric())
    with pytest.raises(TypeError, match=r"mode = 3 is invalid: expected a protocol object or a mode name"):
        hillmj.simulate(hillmj.load_muscle("piglet_soleus"), 3)
