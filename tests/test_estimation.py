"""Chapter 4: switching times, EMD, least-squares estimation and the twin experiment."""

import numpy as np
import pytest

import hillmj
from hillmj.sensitivity import estimation as E

M5B = hillmj.load_muscle("piglet_soleus", activation="model5b")
T500 = np.arange(0.0, 1.6 + 1e-9, 0.002)  # the thesis' 500 Hz


def _pulse_force(rel, t_off, muscle=M5B, t=T500):
    protocol = hillmj.Isometric(l_mtc_rel=rel, stimulation=hillmj.Stimulation.pulse(0.1, t_off))
    return hillmj.simulate(muscle, protocol, t_eval=t, rtol=1e-10).F_MTC


@pytest.mark.parametrize("rel,t_off", [(0.85, 1.054), (0.88, 1.08), (0.94, 1.08), (0.97, 1.1)])
def test_curvature_method_on_model_data(rel, t_off):
    st = E.switching_times(T500, _pulse_force(rel, t_off), f_max=30.0)
    assert -0.0041 <= st.t_on - 0.1 <= 0  # within two samples (the thesis: ±1 for t*_start)
    assert abs(st.t_off - t_off) <= 0.0041
    # the EMD is the time until the force has changed by F_max/100 (checked on a 0.1 ms grid)
    fine = np.arange(0.0, 1.6 + 1e-9, 1e-4)
    f = _pulse_force(rel, t_off, t=fine)
    f_on = np.interp(st.t_on, fine, f)
    expected = fine[np.argmax((fine > st.t_on) & (f >= f_on + 0.3))] - st.t_on
    assert st.emd_on == pytest.approx(expected, abs=0.0021)
    assert st.threshold == pytest.approx(0.3)


def test_the_late_switch_off_at_long_lengths_was_the_threshold_not_the_physics():
    """#14: from 1.00 l_ref on, a zero band of 1 % of the largest |d²F/dt²| put t*_end 10-32 ms
    late; the noise-relative band (with its 1e-3 floor) finds it within two samples at every
    length, and any floor in [1e-4, 1e-3] gives the same times to one sample (1e-6 does not: the plateau's
    own drift then counts as the switch)."""
    for rel, t_off in ((1.00, 1.1), (1.03, 1.108), (1.10, 1.1)):
        f = _pulse_force(rel, t_off)
        assert 0.01 < E.switching_times(T500, f, f_max=30.0, curvature_tol=0.01).t_off - t_off < 0.032
        st = E.switching_times(T500, f, f_max=30.0)
        assert -0.0041 <= st.t_off - t_off <= 0 and -0.0041 <= st.t_on - 0.1 <= 0
        floors = [E.switching_times(T500, f, f_max=30.0, curvature_tol=tol).t_off for tol in (1e-4, 3e-4, 1e-3)]
        assert max(floors) - min(floors) <= 0.0021 and all(-0.0041 <= x - t_off <= 0 for x in floors)
    f = _pulse_force(1.00, 1.1)
    assert E.switching_times(T500, f, f_max=30.0, curvature_tol=1e-6).t_off < 0.2


def test_curvature_method_on_noisy_data():
    rng = np.random.default_rng(3)
    f = _pulse_force(0.94, 1.08) + 0.05 * rng.standard_normal(T500.size)
    st = E.switching_times(T500, f, f_max=30.0, smooth=0.02)
    assert abs(st.t_on - 0.1) <= 0.006 and abs(st.t_off - 1.08) <= 0.025
    with pytest.raises(ValueError, match="never rises"):
        E.switching_times(T500, np.zeros_like(T500), f_max=30.0)


def test_fit_recovers_parameters_from_noise_free_data():
    recs = E.twin_recordings(M5B, (0.91, 1.0, 1.06), noise=0.0)
    names = ("b_rel0", "m", "rho_c")
    start = M5B.with_parameters(b_rel0=1.2, m=18.0, rho_c=8.5)
    fit = E.fit_parameters(start, recs, names)
    np.testing.assert_allclose(fit.estimate, [M5B.get(n) for n in names], rtol=1e-6)
    assert fit.total_residual < 1e-4 < 1.0 < sum(fit.start_residual_norms.values())
    assert fit.success and set(fit.residual_norms) == {"0.91", "1.00", "1.06"}


def test_fit_uncertainties_are_consistent_with_the_noise():
    recs = E.twin_recordings(M5B, (0.94, 1.03), noise=0.1, seed=7)
    names = ("a_rel0", "b_rel0", "m", "nu")
    fit = E.fit_parameters(M5B, recs, names)
    truth = np.array([M5B.get(n) for n in names])
    assert np.all(np.abs(fit.estimate - truth) < 4 * fit.standard_errors)
    assert fit.rms == pytest.approx(0.1, rel=0.1)  # the residual is the noise
    assert np.allclose(np.diag(fit.correlation), 1.0)


def test_twin_experiment_quick():
    """Two lengths, two models: the generating model fits to the noise floor, Model 3 does not."""
    recs = E.twin_recordings(M5B, (0.91, 1.03), noise=0.05, seed=1)
    tw = E.twin_experiment(recs, truth=M5B, models=("model3", "model5b"), recovery=False)
    n = T500.size
    floor = 0.05 * np.sqrt(n)
    for label in ("0.91", "1.03"):
        assert tw.residuals["model5b"][label] == pytest.approx(floor, rel=0.15)
        assert tw.residuals["model3"][label] > 10 * floor
    cols = tw.table_4_1()
    assert cols["l_mtc_rel"] == ["0.91", "1.03", "sum"]
    assert cols["model5b"][-1] == pytest.approx(cols["model5b"][:-1].sum())


@pytest.mark.slow
def test_twin_experiment_full():
    """Models 1-5b on the bundled ten-length Model 5b set; recovery of Λ_D,H plus R_SE and ν_des."""
    tw = E.twin_experiment()
    sums = {k: v[-1] for k, v in tw.table_4_1().items() if k != "l_mtc_rel"}
    assert sums["model5b"] == pytest.approx(0.05 * np.sqrt(T500.size) * 10, rel=0.1)  # the noise floor
    assert sums["model1"] > sums["model2"] > sums["model3"] > sums["model4"] > sums["model5b"]  # the thesis' order
    rel_se = dict(zip(tw.recovery()["parameter"], tw.recovery()["relative_standard_error"]))
    # R_SE is the one noise-only isometric data cannot pin down (its L∞ sensitivity is ≤ 0.1)
    assert rel_se["r_se"] > 0.3 and max(v for k, v in rel_se.items() if k != "r_se") < 0.05
    # with the model errors of the artefact set (fatigue, passive offsets) the insensitive ones drift
    bad = E.twin_experiment(E.bundled_experiments("artefact"), models=("model5b",))
    rec = bad.recovery()
    err = dict(zip(rec["parameter"], np.abs(rec["relative_error"])))
    assert err["r_se"] > 0.5 and err["s_e"] > 0.1
    # ... but ν_des, despite its small normalised sensitivity, and b_rel,0 are recovered
    assert err["nu_des"] < 0.02 and err["b_rel0"] < 0.05


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"parameters": ["m"], "bounds": {"m": (20.0, 30.0)}}, "exclude its start value 15.0"),
        ({"parameters": ["m"], "bounds": {"nu": (1.0, 4.0)}}, "not fitted"),
        ({"parameters": ["m", "m"]}, "given twice"),
        ({"parameters": []}, "empty parameter subset"),
        ({"parameters": ["m_hatze"]}, "unknown parameter name 'm_hatze'"),
    ],
)
def test_bad_fit_input(kwargs, match):
    recs = E.twin_recordings(M5B, (1.0,), noise=0.0)
    with pytest.raises(ValueError, match=match):
        E.fit_parameters(hillmj.load_muscle("piglet_soleus"), recs, **kwargs)


def test_bad_recordings():
    from hillmj.recordings import Recording, RecordingError

    p = hillmj.Isometric()
    short = Recording(np.linspace(0, 0.008, 5), np.zeros(5), None, meta={"mode": "isometric", "l_mtc_rel": 1.0},
                      source="short.csv")  # fmt: skip
    with pytest.raises(RecordingError, match="short.csv has 5 samples: too few"):
        E.Experiment(short, p)
    long = Recording(np.linspace(0, 2.0, 1001), np.zeros(1001), None, source="long.csv")
    with pytest.raises(RecordingError, match="outside its protocol's window"):
        E.Experiment(long, p)
    with pytest.raises(RecordingError, match="MTC length is unknown"):
        E.experiment_from_recording(long)
    recs = E.twin_recordings(M5B, (1.0, 1.0), noise=0.0)
    with pytest.raises(ValueError, match="labels must be unique"):
        E.fit_parameters(M5B, recs, ["m"])
    with pytest.raises(ValueError, match="no recordings"):
        E.fit_parameters(M5B, [], ["m"])


def test_bundled_recordings_and_their_truth():
    """The shipped Model 5b set: the true stimulation from the sidecar, the curvature method's estimate."""
    clean = E.bundled_experiments("clean")
    assert [e.label for e in clean] == ["0.85", "0.88", "0.91", "0.94", "0.97", "1.00", "1.03", "1.06", "1.08", "1.10"]
    artefact = E.bundled_experiments("artefact")
    assert artefact[0].protocol.get_stimulation().times[1] == pytest.approx(E.TWIN_T_END[0.85])  # 1.054 s
    res = E.residual_norms(M5B, clean[:2])
    assert res["0.85"] == pytest.approx(0.05 * np.sqrt(clean[0].t.size), rel=0.15)  # the noise floor
    est = E.experiment_from_recording(clean[3].recording, stimulation="curvature", smooth=0.02)
    assert abs(est.protocol.get_stimulation().times[0] - 0.1) < 0.01
    with pytest.raises(ValueError, match="family 'dirty'"):
        E.bundled_experiments("dirty")
