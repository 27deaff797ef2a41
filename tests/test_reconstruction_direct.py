"""The direct comparator (CasADi/IPOPT collocation, Ch 7.5) against the kernels and the adjoint
method."""

import numpy as np
import pytest

import hillmj
from hillmj import kernels as K
from hillmj.reconstruction import reconstruct_direct, reconstruct_ocp
from hillmj.targets import synthesize

casadi = pytest.importorskip("casadi", reason="the direct method needs the 'direct' extra (CasADi)")

from hillmj.reconstruction.methods.direct import smoothed_model  # noqa: E402


@pytest.mark.parametrize("variant", ["start", "ch7_zajac", "model1"])
def test_smoothed_model_equals_the_kernels_away_from_the_switches(variant):
    m = hillmj.load_muscle("piglet_soleus", activation=variant)
    p, kind, a = K.pack(m)
    l_opt = p[K.L_OPT]
    rng = np.random.default_rng(0)
    checked = 0
    for rel in (0.9, 1.0, 1.1):
        l_mtc = rel * m.l_mtc_ref
        f = smoothed_model(m, l_mtc)
        for _ in range(40):
            state = rng.uniform(0.05, 0.95)
            l_ce = rng.uniform(0.5, 1.3) * l_opt
            v = rng.uniform(-0.5, 0.5) * l_opt * p[K.B_REL0]
            sigma = rng.uniform(0, 1)
            x = l_ce / l_opt - 1
            e = (l_mtc - l_ce - p[K.L_SEE0]) / (p[K.DU_NLL] * p[K.L_SEE0])
            s = (l_ce / l_opt - p[K.L_PEE0_REL]) / (1 + p[K.DW_DES] - p[K.L_PEE0_REL])
            # Θ_k with k = 3000 is within 1e-12 of the step beyond |x| > 0.005 (dimensionless)
            if min(abs(x), abs(e), abs(e - 1), abs(s), abs(v / (l_opt * p[K.B_REL0]))) < 5e-3 or e < 0:
                continue
            rate, res, F, q = (float(z) for z in f(state, l_ce, v, sigma))
            qk = K.activity(state, l_ce, l_opt, kind, a)
            assert q == pytest.approx(qk, rel=1e-12)
            assert rate == pytest.approx(K.activation_rate(state, sigma, l_ce, l_opt, kind, a), rel=1e-10, abs=1e-12)
            r = K.force_law_full(l_ce, l_mtc, 0.0, qk, p)
            f_ce = K.ce_force(l_ce, v, qk, p)
            f_sde = r[K.FL_D_SE_MAX] * ((1 - p[K.R_SE]) * (f_ce + r[K.FL_F_PEE]) / p[K.F_MAX] + p[K.R_SE]) * (-v)
            assert res == pytest.approx(f_ce + r[K.FL_F_PEE] - r[K.FL_F_SEE] - f_sde, rel=1e-9, abs=1e-9)
            assert F == pytest.approx(r[K.FL_F_SEE] + f_sde, rel=1e-9, abs=1e-9)
            # at the kernel's own velocity the residual vanishes: the DAE form is Eq 7.13's root
            v_k = K.force_law(l_ce, l_mtc, 0.0, qk, p)[1]
            if abs(v_k / (l_opt * p[K.B_REL0])) > 5e-3:
                assert abs(float(f(state, l_ce, v_k, sigma)[1])) < 1e-8
            checked += 1
    assert checked > 50


def test_direct_and_adjoint_methods_agree_on_a_coarse_collocation_grid():
    # a quick version of the Table 7.1 comparison: 201 collocation nodes (8 ms), Zajac
    m = hillmj.load_muscle("piglet_soleus", activation="ch7_zajac")
    proto = hillmj.Isometric(l_mtc_rel=1.0)
    rec = synthesize(m, proto, 2, force_noise=0.05)
    direct = reconstruct_direct(m, proto, rec, n_nodes=201)
    adjoint = reconstruct_ocp(m, proto, rec)
    assert direct.converged, direct.message
    assert direct.details["n_variables"] == 4 * 201 and direct.details["n_constraints"] == 3 * 201 - 2
    # both evaluated by the same replay on the reference model; the adjoint is the better optimum
    assert adjoint.objective.total <= direct.objective.total * 1.001
    assert direct.objective.total == pytest.approx(adjoint.objective.total, rel=0.05)
    assert np.sqrt(np.mean((direct.sigma - adjoint.sigma) ** 2)) < 0.08


@pytest.mark.slow
@pytest.mark.parametrize("variant", ["start", "ch7_zajac"])
def test_direct_method_on_the_recording_grid_matches_the_adjoint_objective(variant):
    m = hillmj.load_muscle("piglet_soleus", activation=variant)
    proto = hillmj.Isometric(l_mtc_rel=1.0)
    rec = synthesize(m, proto, 1, force_noise=0.05)
    direct = reconstruct_direct(m, proto, rec)
    adjoint = reconstruct_ocp(m, proto, rec)
    assert direct.converged
    assert direct.objective.total == pytest.approx(adjoint.objective.total, rel=0.01)
    assert np.sqrt(np.mean((direct.sigma - adjoint.sigma) ** 2)) < 0.03


def test_direct_method_refuses_concentric_recordings():
    m = hillmj.load_muscle("piglet_soleus")
    proto = hillmj.Concentric(mass=0.1, l_mtc_rel=0.97, t_stim=0.034, t_span=(0.0, 0.5))
    rec = synthesize(m, proto)
    with pytest.raises(NotImplementedError, match="force recordings .isometric or along a prescribed length. only"):
        reconstruct_direct(m, proto, rec)


def test_ctrl_c_inside_ipopt_is_a_keyboard_interrupt(monkeypatch, capsys):
    """CasADi catches the KeyboardInterrupt of a Ctrl-C inside IPOPT and returns as if IPOPT had
    failed (NonIpopt_Exception_Thrown); the direct method raises it again instead of reporting a
    failed solve, leaves the SIGINT handler as it found it and CasADi's warning out of stderr."""
    import os
    import signal
    import threading

    m = hillmj.load_muscle("piglet_soleus", activation="ch7_zajac")
    proto = hillmj.Isometric(l_mtc_rel=1.0)
    rec = synthesize(m, proto, 2, force_noise=0.05)
    nlpsol = casadi.nlpsol
    timers = []

    def interrupted_solver(*args, **kwargs):
        solver = nlpsol(*args, **kwargs)

        def solve(**inputs):
            # 0.3 s into IPOPT's iterations (the solve takes tens of seconds on this grid)
            timers.append(threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT)))
            timers[-1].start()
            return solver(**inputs)

        solve.stats = solver.stats
        return solve

    monkeypatch.setattr(casadi, "nlpsol", interrupted_solver)
    before = signal.signal(signal.SIGINT, signal.default_int_handler)  # a pytest worker may ignore it
    try:
        with pytest.raises(KeyboardInterrupt):
            reconstruct_direct(m, proto, rec, uncertainty=False)
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        for t in timers:
            t.cancel()
        signal.signal(signal.SIGINT, before)
    assert len(timers) == 1 and "KeyboardInterruptException" not in capsys.readouterr().err
