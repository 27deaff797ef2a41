"""The recording format (reader errors), the bundled recordings and the target generator."""

import json

import numpy as np
import pytest

import hillmj
from hillmj.recordings import RecordingError, bundled_recordings, estimate_noise, read_recording, stimulation_from_truth
from hillmj.targets import PATTERNS, Artefacts, random_stimulation, synthesize


def _write(tmp_path, text, name="rec.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    "text,match",
    [
        ("", "the file is empty"),
        ("t,force_N\n0,1\n", "missing column time_s"),
        ("time_s,force_N\n0,1\n0.001,x\n0.002,1\n", "line 3, column force_N: 'x' is not a number"),
        ("time_s,force_N\n0,1\n0.001\n", "line 3 has 1 fields"),
        (
            "time_s,force_N\n0,1\n0.001,1\n0.001,1\n",
            "strictly increasing, but sample 3 .0.001 s. does not exceed sample 2",
        ),
        ("time_s,force_N\n0,1\n0.001,nan\n0.002,1\n", "NaN or infinite value at sample 2"),
        (
            "time_s,force_N\n0,1\n0.002,1\n0.032,1\n",
            "sampling too coarse: 30 ms between samples 2 and 3; at most 20 ms",
        ),
        ("time_s,other\n0,1\n0.001,1\n0.002,1\n", "needs a force_N or an l_mtc_m column"),
        ("time_s,force_N\n0,1\n", "at least 3 samples"),
    ],
)
def test_malformed_recordings_name_the_problem(tmp_path, text, match):
    with pytest.raises(RecordingError, match=match) as exc:
        read_recording(_write(tmp_path, text))
    assert "rec.csv" in str(exc.value) or "empty" in str(exc.value)


def test_missing_file_and_bad_sidecar(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        read_recording(tmp_path / "nope.csv")
    p = _write(tmp_path, "time_s,force_N\n0,1\n0.001,1\n0.002,1\n")
    (tmp_path / "rec.json").write_text("{not json")
    with pytest.raises(RecordingError, match="not valid JSON"):
        read_recording(p)


def test_sidecar_metadata_and_overrides(tmp_path):
    p = _write(tmp_path, "time_s,force_N\n0,1\n0.001,1.5\n0.002,2\n")
    (tmp_path / "rec.json").write_text(json.dumps({"mode": "isometric", "l_mtc_rel": 0.9, "truth": {"x": 1}}))
    rec = read_recording(p, l_mtc_rel=1.03)
    assert rec.meta == {"mode": "isometric", "l_mtc_rel": 1.03} and rec.truth == {"x": 1}
    assert rec.sample_rate == pytest.approx(1000.0)
    np.testing.assert_array_equal(rec.output(), [1, 1.5, 2])


def test_bundled_recordings_are_valid_and_self_consistent():
    files = bundled_recordings()
    assert len(files) == 29
    for f in files:
        rec = read_recording(f)
        assert rec.sample_rate == pytest.approx(500.0)
        assert rec.meta["preset"] == "piglet_soleus" and rec.meta["activation"] == "model5b"
        # the model that made it: Model 5b, except the mismatch set's (made by Model 5a and
        # reconstructed with Model 5b, as its sidecar says)
        generator = "model5a" if rec.meta["family"] == "mismatch" else "model5b"
        assert rec.truth["muscle"]["variant"] == generator
        if generator != "model5b":
            assert rec.meta["generated_by"] == generator
        stim = stimulation_from_truth(rec.truth)
        np.testing.assert_allclose(rec.sigma, stim(rec.t))
        clean = np.asarray(rec.truth["clean_output"])
        noise = rec.output() - clean
        sd = rec.truth["noise"].get("force_N_sd", rec.truth["noise"].get("l_mtc_m_sd"))
        if not rec.truth["artefacts"]["passive_offset"] and not rec.truth["artefacts"]["decline_per_s"]:
            assert np.std(noise) == pytest.approx(sd, rel=0.15)


def test_bundled_recordings_regenerate_from_the_script(tmp_path):
    """The committed data are what scripts/make_recordings.py produces.

    Up to the generator's integration tolerance (rtol 1e-8): a rounding-level change in the
    kernels moves the adaptive step sequence and so the samples by about that much.
    """
    import runpy
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "scripts" / "make_recordings.py"
    assert runpy.run_path(str(script), run_name="make_recordings")["main"](["--out", str(tmp_path)]) == 0
    for f in bundled_recordings():
        a, b = read_recording(f), read_recording(tmp_path / f.name)
        scale = np.abs(a.output()).max()
        np.testing.assert_allclose(a.output(), b.output(), rtol=0, atol=1e-7 * scale)


@pytest.mark.parametrize("pattern", PATTERNS)
def test_random_stimulation_patterns(pattern):
    rng = np.random.default_rng(7)
    for _ in range(20):
        stim, desc = random_stimulation(rng, (0.0, 1.6), pattern=pattern, max_level=0.8)
        t = np.linspace(0, 1.6, 1601)
        s = stim(t)
        assert s.min() >= 0.0 and s.max() <= 0.8 + 1e-12 and s.max() > 0.0
        assert s[0] == 0.0 and desc
    # seeded: the same draws
    a = random_stimulation(np.random.default_rng(1))[0]
    b = random_stimulation(np.random.default_rng(1))[0]
    np.testing.assert_array_equal(a.values, b.values)


def test_synthesize_artefacts():
    m = hillmj.load_muscle(activation="model5b")
    rng = np.random.default_rng(0)
    proto = hillmj.Isometric(l_mtc_rel=1.0)
    clean = synthesize(m, proto, rng, force_noise=0.0)
    art = synthesize(
        m, proto, np.random.default_rng(0), force_noise=0.0, artefacts=Artefacts(decline_per_s=0.05, passive_offset=2.0)
    )
    t = clean.t
    np.testing.assert_allclose(art.force[t < 0.1], clean.force[t < 0.1] + 2.0)
    i = np.searchsorted(t, 1.0)
    active = clean.force[i] - clean.force[0]
    assert art.force[i] - 2.0 - clean.force[0] == pytest.approx(active * (1 - 0.05 * 0.5), rel=1e-9)


def test_sidecar_must_be_an_object_bom_is_accepted_and_bad_values_are_located(tmp_path):
    p = _write(tmp_path, "\ufefftime_s,force_N,sigma\n0,1,0\n0.001,1,0.5\n0.002,1,1.5\n")
    with pytest.raises(
        RecordingError, match=r"column sigma is 1.5 at sample 3 \(t = 0.002 s\): expected a stimulation"
    ):
        read_recording(p)
    p = _write(tmp_path, "\ufefftime_s,force_N\n0,1\n0.001,1\n0.002,1\n")
    assert read_recording(p).t[-1] == 0.002  # the byte-order mark of a spreadsheet export is not part of the header
    (tmp_path / "rec.json").write_text("[1, 2]")
    with pytest.raises(RecordingError, match="expected a JSON object of metadata, got a list"):
        read_recording(p)


# ------------------------------------------------------------------------------------------
# the noise level


def _noisy_force(rate, correlation_s, seed, onset=0.1, sd=0.08):
    import hillmj
    from hillmj.stimulation import Stimulation
    from hillmj.targets import synthesize

    muscle = hillmj.load_muscle("piglet_soleus", activation="ch7_zajac")
    proto = hillmj.Isometric(l_mtc_rel=1.0, stimulation=Stimulation.pulse(onset, onset + 1.0, 1.0), t_span=(0.0, 1.6))
    return synthesize(muscle, proto, seed, sample_rate=rate, force_noise=sd, noise_correlation_s=correlation_s)


@pytest.mark.parametrize(
    "rate, correlation_s, onset, low, high",
    [
        (500, 0.0, 0.1, 0.95, 1.1),  # white: measured 1.00-1.06 over 5 seeds
        (100, 0.02, 0.1, 0.75, 1.15),  # AR(1), lag-1 0.61: 0.83-1.02
        (500, 0.01, 0.1, 0.7, 1.15),  # AR(1), lag-1 0.82: 0.77-1.02
        (100, 0.02, 0.03, 0.65, 1.2),  # 30 ms of rest only: 0.74-1.12
    ],
)
def test_noise_estimate_holds_on_coloured_noise_and_short_rests(rate, correlation_s, onset, low, high):
    from hillmj.recordings import estimate_noise

    for seed in range(3):
        rec = _noisy_force(rate, correlation_s, seed, onset)
        est = estimate_noise(rec.t, rec.force)
        assert low < est.sd / 0.08 < high, (seed, est)
        if correlation_s:
            assert est.lag1 > 0.4 and est.long_run_sd > 1.5 * est.sd  # the colour is seen


def test_noise_estimate_of_a_100_hz_recording_resampled_to_500_hz():
    # linear resampling keeps the samples and averages between them (the marginal SD of the
    # resampled noise is √(2/3) ≈ 0.82 of the original's): second differences saw 1e-3 of it
    from hillmj.recordings import estimate_noise

    ratios = []
    for seed in range(3):
        rec = _noisy_force(100, 0.0, seed)
        t = np.arange(801) * 0.002
        ratios.append(estimate_noise(t, np.interp(t, rec.t, rec.force)).sd / 0.08)
    assert 0.55 < np.mean(ratios) < 1.0 and min(ratios) > 0.45


def test_a_100_hz_recording_is_read_and_a_10_hz_one_refused(tmp_path):
    p = tmp_path / "r.csv"
    p.write_text("time_s,force_N\n" + "".join(f"{0.01 * i:g},1\n" for i in range(50)))
    assert read_recording(p).sample_rate == pytest.approx(100.0)
    p.write_text("time_s,force_N\n" + "".join(f"{0.1 * i:g},1\n" for i in range(50)))
    with pytest.raises(RecordingError, match=r"100 ms between samples \d+ and \d+; at most 20 ms \(>= 50 Hz\)"):
        read_recording(p)


def test_sidecar_noise_sd_must_be_a_number(tmp_path):
    p = tmp_path / "r.csv"
    p.write_text("time_s,force_N\n0,1\n0.01,1\n0.02,1\n")
    p.with_suffix(".json").write_text('{"noise_sd": "high"}')
    with pytest.raises(RecordingError, match="noise_sd = 'high' is invalid: expected a number"):
        read_recording(p)


def test_a_lift_s_length_noise_is_taken_as_white_because_it_never_rests():
    # the windows of a moving length keep the movement after detrending, which looks like noise
    # correlated over the window (4x the true SD on the bundled 100 g lift); the reconstruction
    # takes a lift's noise as white, which the length's 5 µm of generated noise is
    from hillmj.reconstruction.problem import noise_of

    rec = read_recording(next(p for p in bundled_recordings() if p.stem == "conc_100g"))
    true = rec.truth["noise"]["l_mtc_m_sd"]
    assert estimate_noise(rec.t, rec.l_mtc).sd > 3 * true  # why the lift is special
    est = noise_of(rec, rec.l_mtc, moving=True)
    assert 0.9 < est.sd / true < 1.2 and est.lag1 == 0.0 and "never rests" in est.detail


@pytest.mark.parametrize("hz", [15.0, 30.0])
def test_the_noise_correlation_found_is_one_a_noise_can_have(hz):
    # a sinusoid left in the detrended windows gave lag-1 0.995 (15 Hz) and -4.85 (30 Hz) from the
    # unconstrained least squares: beyond ±1 the band's spectral formula has no meaning
    t = np.arange(801) * 0.002
    est = estimate_noise(t, np.sin(2 * np.pi * hz * t))
    assert -0.99 <= est.lag1 <= 0.99
    assert np.isfinite(est.band_sd(0.002, 0.02)) and np.isfinite(est.long_run_sd)
