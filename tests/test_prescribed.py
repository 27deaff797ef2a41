"""A prescribed MTC length (``hillmj.Prescribed``, ``--mode prescribed``)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import hillmj
from hillmj import Concentric, Isometric, Prescribed, Stimulation, simulate
from hillmj.cli import main
from hillmj.io import read_csv_columns, write_csv
from hillmj.protocols import length_gain, length_noise_std, smoothing_window, velocity_gain

MUSCLE = hillmj.load_muscle("piglet_soleus")
DT = 0.002
T = np.arange(0.0, 1.6 + 1e-9, DT)
L0 = 0.0615
STRETCH = L0 + 0.003 * np.clip((T - 0.5) / 0.1, 0.0, 1.0)  # 3 mm at 30 mm/s from 0.5 s, then held
PULSE = Stimulation.pulse(0.1, 1.1)


def test_a_constant_prescribed_length_is_the_isometric_protocol():
    # the prescribed run steps from sample to sample, the isometric one freely: they agree to the
    # integration tolerance (at rtol 1e-8 both differ from their rtol 1e-10 runs by ~1e-5 N)
    iso = simulate(MUSCLE, Isometric(l_mtc=L0), t_eval=T, rtol=1e-10)
    pre = simulate(MUSCLE, Prescribed(T, np.full(T.size, L0)), t_eval=T, rtol=1e-10)
    assert np.max(np.abs(pre.F_MTC - iso.F_MTC)) < 1e-6
    assert np.all(pre.v_MTC == 0.0) and np.all(pre.l_MTC == L0)


def test_a_recorded_lift_replayed_as_a_prescribed_length_reproduces_its_force():
    # the length of a concentric lift sampled every dt; the path's central differences and cubic
    # Hermite interpolation are second order in dt, so is the force
    errors = []
    for dt in (1e-3, 5e-4):
        lift = simulate(MUSCLE, Concentric(mass=0.4), dt=dt)
        assert np.ptp(lift.l_MTC) > 5e-3  # it does lift
        replay = simulate(MUSCLE, Prescribed(lift.t, lift.l_MTC, stimulation=lift.protocol.get_stimulation()),
                          t_eval=lift.t)  # fmt: skip
        errors.append(np.max(np.abs(replay.F_MTC - lift.F_MTC)))
    assert errors[0] < 2e-4 * MUSCLE.ce.f_max
    assert errors[0] / errors[1] > 3.0  # second order: 4 in the limit


def test_smoothing_window_follows_the_length_noise():
    rng = np.random.default_rng(3)
    for s in (0.0, 2e-6, 5e-6, 20e-6):
        noisy = STRETCH + rng.normal(0.0, s, T.size)
        est = length_noise_std(noisy)
        assert est == pytest.approx(s, rel=0.15, abs=2e-7)
        w = Prescribed(T, noisy).smoothing
        assert w == smoothing_window(est, DT)
        # the narrowest window that leaves the velocity noise at the target
        assert est / DT * velocity_gain(w) <= 1e-3 or w == 51
        assert w == 3 or est / DT * velocity_gain(w - 2) > 1e-3
    assert velocity_gain(3) == pytest.approx(1 / np.sqrt(2))  # the central difference of white noise
    assert length_gain(3) == pytest.approx(1.0)  # a quadratic through 3 points is the data


def test_length_noise_does_not_drive_force_spikes_beyond_the_series_bound():
    # Linearised, the MTC is the CE in series with SEE || SDE, so a length perturbation δl makes
    # δF = Z_s Z_ce / (Z_s + Z_ce) δl with Z_s = k + iωd; both impedances are positive-real, so
    # |δF(ω)| <= |Z_s(ω)| |δl(ω)| and (Parseval, triangle inequality) RMS(δF) <= k RMS(δl) +
    # d RMS(δv), with k the SEE's largest stiffness, d the SDE's damping at the largest force and
    # RMS(δl), RMS(δv) the white length noise through the Savitzky-Golay value and derivative.
    rng = np.random.default_rng(1)
    s_l = 5e-6
    noisy = STRETCH + rng.normal(0.0, s_l, T.size)
    responses = {}
    for window in (None, 3):
        p_noisy = Prescribed(T, noisy, stimulation=PULSE, window=window)
        w = p_noisy.smoothing
        clean = simulate(MUSCLE, Prescribed(T, STRETCH, stimulation=PULSE, window=w), t_eval=T).F_MTC
        d_f = simulate(MUSCLE, p_noisy, t_eval=T).F_MTC - clean
        f_top = np.max(clean)
        k = MUSCLE.see.linear_stiffness
        d = MUSCLE.d_se_max * ((1 - MUSCLE.sde.r_se) * f_top / MUSCLE.ce.f_max + MUSCLE.sde.r_se)
        bound = k * length_gain(w) * s_l + d * velocity_gain(w) * s_l / DT
        rms = float(np.sqrt(np.mean(d_f**2)))
        assert rms <= bound, (w, rms, bound)
        assert np.max(np.abs(d_f)) <= 4.0 * bound, w  # no spike beyond four times the RMS bound
        responses[w] = rms
    chosen = Prescribed(T, noisy).smoothing
    assert chosen > 3 and responses[chosen] < 0.6 * responses[3]  # the smoothing halves the noise's force
    assert responses[chosen] < 0.1  # N: below twice the bundled recordings' force noise


def test_bad_trajectories_are_refused_by_name():
    with pytest.raises(ValueError, match="uniformly spaced"):
        Prescribed(np.r_[T[:10], T[10:] + 1e-3], STRETCH)
    with pytest.raises(ValueError, match=r"l_mtc\[4\] = -1.0 is invalid"):
        Prescribed(T, np.where(np.arange(T.size) == 4, -1.0, STRETCH))
    with pytest.raises(ValueError, match="window = 4 is invalid"):
        Prescribed(T, STRETCH, window=4)
    with pytest.raises(
        ValueError, match=r"t_span = \(0.0, 5.0\) is invalid: expected it within the recorded length's times"
    ):
        Prescribed(T, STRETCH, t_span=(0.0, 5.0))  # beyond the samples nothing was recorded


def _stretch_recording(tmp_path, offset: float = 0.0, name: str = "stretch") -> tuple:
    """A synthetic active-stretch recording at 500 Hz (force and length noise), optionally with a
    force offset after the stretch (the force enhancement a Hill model cannot make)."""
    r = simulate(MUSCLE, Prescribed(T, STRETCH, stimulation=PULSE), t_eval=T)
    rng = np.random.default_rng(7)
    force = r.F_MTC + rng.normal(0.0, 0.05, T.size) + offset * ((T >= 0.6) & (T < 1.1))
    path = tmp_path / f"{name}.csv"
    write_csv(path, {"time_s": T, "force_N": force, "l_mtc_m": STRETCH + rng.normal(0.0, 5e-6, T.size)})
    (tmp_path / f"{name}.json").write_text(json.dumps({"mode": "prescribed", "preset": "piglet_soleus"}))
    return path, r


def test_simulate_cli_follows_a_length_file(tmp_path):
    length = tmp_path / "ramp.csv"
    write_csv(length, {"time_s": T, "l_mtc_m": STRETCH})
    out = tmp_path / "sim"
    argv = ["simulate", "--mode", "prescribed", "--length", str(length), "--dt", str(DT), "--out", str(out)]
    assert main(argv) == 0
    cols = read_csv_columns(out / "simulation.csv")
    api = simulate(MUSCLE, Prescribed(T, STRETCH, stimulation=PULSE), dt=DT)
    assert np.max(np.abs(cols["force_N"] - api.F_MTC)) < 1e-6
    # at the samples the velocity is the central difference: the ramp's 30 mm/s
    assert np.max(cols["v_mtc_m_per_s"]) == pytest.approx(0.03, rel=1e-6)
    assert np.max(np.abs(cols["l_mtc_m"] - STRETCH)) < 1e-12
    protocol = json.loads((out / "simulation.json").read_text())["protocol"]
    assert protocol["samples"] == T.size and protocol["l_mtc_max_m"] == pytest.approx(L0 + 0.003)
    assert protocol["smoothing"] == 3 and protocol["noise_std"] < 1e-9  # a noise-free file: central differences


def test_reconstruct_along_a_recorded_length(tmp_path, capsys):
    path, truth = _stretch_recording(tmp_path)
    out = tmp_path / "rec"
    assert main(["reconstruct", str(path), "--method", "ocp,asm,direct,rl", "--no-progress", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    rec = s["recordings"]["stretch"]
    assert rec["mode"] == "prescribed"
    for m in ("ocp", "asm", "direct"):
        r = rec["methods"][m]
        assert r["status"] in ("converged", "max_iterations"), (m, r["message"])
        assert r["output_rmse"] < 3 * 0.05, m  # the force, within a few noise SDs
    assert rec["methods"]["rl"]["status"] == "unsupported"
    assert "no environment moves the MTC" in rec["methods"]["rl"]["message"]
    ocp = read_csv_columns(out / "ocp.csv")
    plateau = (ocp["time_s"] > 0.4) & (ocp["time_s"] < 1.0)
    assert np.mean(ocp["sigma"][plateau]) > 0.8  # the true σ is 1 there


def test_estimate_fit_along_a_recorded_length(tmp_path):
    path, _ = _stretch_recording(tmp_path)
    out = tmp_path / "fit"
    assert main(["estimate", "fit", "--recording", str(path), "--mode", "prescribed", "--fit", "f_max",
                 "--stimulation", "nominal", "--set", "f_max=27", "--max-nfev", "10", "--out", str(out)]) == 0  # fmt: skip
    fitted = json.loads((out / "params.json").read_text())["f_max"]
    assert fitted == pytest.approx(MUSCLE.ce.f_max, rel=0.01)  # the generating F_max, from 27 N


def _isometric_force_at_the_final_length() -> float:
    r = simulate(MUSCLE, Isometric(l_mtc=float(STRETCH[-1]), stimulation=PULSE), t_eval=T)
    return float(r.F_MTC[np.searchsorted(T, 1.05)])


@pytest.mark.parametrize("enhancement", [0.0, 0.10])
def test_the_report_says_what_the_model_cannot_do_after_an_active_stretch(tmp_path, enhancement):
    # residual force enhancement: the force after the stretch 10 % above the isometric force at
    # the final length while stimulated; σ is 1 there already, so no σ can follow it
    offset = enhancement * _isometric_force_at_the_final_length()
    path, _ = _stretch_recording(tmp_path, offset)
    out = tmp_path / "rec"
    assert main(["reconstruct", str(path), "--method", "ocp", "--no-progress", "--out", str(out)]) == 0
    rec = json.loads((out / "summary.json").read_text())["recordings"]["stretch"]
    check = rec["methods"]["ocp"]["after_stretch"]
    assert check["stretch_start"] == pytest.approx(0.5, abs=0.005) and check["stretch_end"] == pytest.approx(
        0.6, abs=0.005
    )
    assert check["stretch_m"] == pytest.approx(0.003, rel=0.02)
    assert check["hold_start"] == pytest.approx(0.65, abs=0.005) and check["hold_end"] > 1.0
    assert rec["history_effects"]["not_modelled"] == [
        "residual force enhancement after active stretch", "passive force enhancement after stretch"]  # fmt: skip
    report = (out / "report.md").read_text()
    assert "What the model cannot do" in report and "residual force enhancement" in report
    noise = check["noise_std"]
    assert noise == pytest.approx(0.05, rel=0.3)
    if enhancement:
        # most of the offset stays in the residual (σ cannot rise above 1)
        assert check["mean_residual"] > 0.5 * offset and check["residual_over_noise"] > 10
        assert check["exceeds_noise"] and rec["history_effects"]["exceeds_noise"]
        assert "**exceeds the noise**" in report
    else:
        assert abs(check["residual_over_noise"]) < 1 and not check["exceeds_noise"]
        assert not rec["history_effects"]["exceeds_noise"] and "within the noise" in report


def test_no_stretch_check_without_an_active_stretch():
    from hillmj.reconstruction.history import stretch_check

    sigma = PULSE(T)
    shorten = Prescribed(T, STRETCH[::-1].copy())  # shortening while active: no history effect named here
    assert stretch_check(shorten, T, sigma, np.zeros(T.size), 0.05, MUSCLE.ce.l_ce_opt) is None
    passive = Prescribed(T, STRETCH)  # the stretch while σ = 0
    assert stretch_check(passive, T, np.where(T < 0.7, 0.0, 1.0), np.zeros(T.size), 0.05, MUSCLE.ce.l_ce_opt) is None
    small = Prescribed(T, L0 + 0.11 * (STRETCH - L0))  # 0.33 mm: above 0.02 l_CE,opt, the smallest that counts
    assert stretch_check(small, T, sigma, np.zeros(T.size), 0.05, MUSCLE.ce.l_ce_opt) is not None
    tiny = Prescribed(T, L0 + 0.08 * (STRETCH - L0))
    assert stretch_check(tiny, T, sigma, np.zeros(T.size), 0.05, MUSCLE.ce.l_ce_opt) is None
    assert stretch_check(Isometric(l_mtc=L0), T, sigma, np.zeros(T.size), 0.05, MUSCLE.ce.l_ce_opt) is None


def test_asm_and_ocp_commands_take_a_prescribed_recording(tmp_path, capsys):
    path, _ = _stretch_recording(tmp_path)
    out = tmp_path / "asm"
    assert main(["asm", str(path), "--max-iterations", "3", "--out", str(out)]) == 0  # coarse model by default
    s = json.loads((out / "summary.json").read_text())
    assert "asm" in json.dumps(s) and (out / "asm.csv").exists()
    capsys.readouterr()
    assert main(["asm", str(path), "--coarse", "linear", "--out", str(tmp_path / "lin")]) == 2
    err = capsys.readouterr().err
    assert "use coarse='model'" in err and err.count("\n") == 1
    assert main(["ocp", str(path), "--mode", "prescribed", "--l-mtc", "0.06", "--out", str(tmp_path / "o")]) == 2
    assert "takes its MTC length from the l_mtc_m column" in capsys.readouterr().err


def test_synthesize_records_force_and_length_along_a_prescribed_length():
    # the force with its (coloured) noise and the length the MTC followed with white noise, both at
    # the sample rate, from a trajectory given at 500 Hz
    from hillmj.targets import synthesize

    truth = Prescribed(T, STRETCH, stimulation=PULSE)
    rec = synthesize(MUSCLE, truth, 5, sample_rate=100.0, force_noise=0.08, length_noise=4e-6,
                     noise_correlation_s=0.02)  # fmt: skip
    assert rec.mode == "prescribed" and rec.t.size == 161 and rec.force is not None and rec.l_mtc is not None
    clean = simulate(MUSCLE, truth, t_eval=rec.t).F_MTC
    assert np.allclose(rec.truth["clean_output"], clean)
    e_f, e_l = rec.force - clean, rec.l_mtc - truth.length(rec.t)
    assert np.std(e_f) == pytest.approx(0.08, rel=0.3) and np.std(e_l) == pytest.approx(4e-6, rel=0.2)
    lag1 = lambda e: float(np.corrcoef(e[:-1], e[1:])[0, 1])  # noqa: E731
    assert lag1(e_f) > 0.4 and abs(lag1(e_l)) < 0.2  # AR(1) force noise (0.61), white length noise
    assert rec.truth["noise"] == {"force_N_sd": 0.08, "l_mtc_m_sd": 4e-6, "correlation_s": 0.02}
    with pytest.raises(ValueError, match="artefacts are modelled for isometric recordings only"):
        synthesize(MUSCLE, truth, 5, artefacts=hillmj.targets.Artefacts(passive_offset=1.0))
