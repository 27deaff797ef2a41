"""A 100 Hz force recording and a parameter file through ``hillmj reconstruct`` in a fresh process,
as a user runs it: a CSV with time_s, force_N (and l_mtc_m), no sidecar and no true σ, the muscle
from ``--params``, the experiment from ``--mode`` (and ``--l-mtc``)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np

import hillmj
from hillmj import Isometric, Prescribed, Stimulation
from hillmj.io import read_csv_columns, write_csv
from hillmj.reconstruction.uncertainty import window_matrix
from hillmj.targets import synthesize

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
STUDY = {"preset": "piglet_soleus", "activation": "ch7_zajac", "f_max": 31.2, "l_see0": 0.0438}
MUSCLE = hillmj.load_muscle("piglet_soleus", activation="ch7_zajac", f_max=31.2, l_see0=0.0438)
NOISE = 0.08  # N, AR(1) with 20 ms correlation (lag-1 0.61 at 100 Hz)
STIM = Stimulation.pulse(0.15, 1.0, 0.7)  # sub-maximal: the band is tested where σ is not clipped


def stretch_hold(t: np.ndarray, start: float, step: float) -> np.ndarray:
    """A servo's stretch by ``step`` [m] over 0.15 s from 0.5 s with a half-sine velocity profile."""
    x = np.clip((t - 0.5) / 0.15, 0.0, 1.0)
    return start + step * 0.5 * (1.0 - np.cos(np.pi * x))


def _recordings(tmp_path) -> dict[str, tuple]:
    """The two CSVs at 100 Hz, each with the true σ at its samples and the command's extra options."""
    t_fine = np.linspace(0.0, 1.6, 1601)  # the servo's trajectory at 1 kHz; the CSV has it at 100 Hz
    truth = Prescribed(t_fine, stretch_hold(t_fine, 0.95 * MUSCLE.l_mtc_ref, 3e-3), stimulation=STIM, window=3)
    pre = synthesize(MUSCLE, truth, 11, sample_rate=100.0, force_noise=NOISE, length_noise=4e-6,
                     noise_correlation_s=0.02)  # fmt: skip
    iso_proto = Isometric(l_mtc_rel=1.0, stimulation=STIM, t_span=(0.0, 1.6))
    iso = synthesize(MUSCLE, iso_proto, 12, sample_rate=100.0, force_noise=NOISE, noise_correlation_s=0.02)
    out = {}
    for stem, rec, extra in (
        ("stretch_100hz", pre, ["--mode", "prescribed"]),
        ("iso_100hz", iso, ["--mode", "isometric", "--l-mtc", repr(iso_proto.initial_length(MUSCLE))]),
    ):
        cols = {"time_s": rec.t, "force_N": rec.force}
        if rec.l_mtc is not None:
            cols["l_mtc_m"] = rec.l_mtc
        write_csv(tmp_path / f"{stem}.csv", cols)  # what a lab exports: no sidecar, no sigma
        out[stem] = (rec, extra)
    return out


def test_a_100_hz_recording_with_a_parameter_file_through_reconstruct_in_both_modes(tmp_path):
    params = tmp_path / "soleus.json"
    params.write_text(json.dumps(STUDY))
    recordings = _recordings(tmp_path)
    env = {**os.environ, "PYTHONPATH": ROOT}
    runs = {}
    for stem, (_, extra) in recordings.items():  # both at once: two cores
        argv = [sys.executable, "-m", "hillmj", "reconstruct", str(tmp_path / f"{stem}.csv"), *extra,
                "--params", str(params), "--method", "ocp", "--no-progress", "--out", str(tmp_path / stem)]  # fmt: skip
        runs[stem] = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for stem, (rec, extra) in recordings.items():
        stdout, stderr = runs[stem].communicate(timeout=300)
        assert runs[stem].returncode == 0, stderr
        res = tmp_path / stem
        entry = json.loads((res / "summary.json").read_text())["recordings"][stem]
        assert entry["mode"] == extra[1] and entry["muscle"] == "piglet_soleus/ch7_zajac"
        used = entry["muscle_parameters"]
        assert used["f_max"] == 31.2 and used["l_see0"] == 0.0438  # the file's values, not the preset's
        assert used == hillmj.presets.parameter_values(MUSCLE)
        ocp = entry["methods"]["ocp"]
        assert ocp["status"] == "converged", ocp["message"]
        assert ocp["noise_std_source"] == "estimated"
        # the estimate of AR(1) noise from one 1.6 s recording: 0.6-1.2 x the true SD on the isometric
        # recordings of bench_uncertainty --lab and the stretch-hold and release ones of --lab-prescribed
        # (these two seeds: 1.25 and 1.20)
        assert 0.6 < ocp["noise_std_estimate"] / NOISE < 1.4
        assert ocp["band"]["level"] == 0.9
        cols = read_csv_columns(res / "ocp.csv")
        assert cols["time_s"].shape == (161,)
        lo, sigma, hi = cols["sigma_lo"], cols["sigma"], cols["sigma_hi"]
        assert np.all(lo <= hi) and 0.0 < np.median(hi - lo) < 0.3
        # the band is that of σ's 20 ms running mean: the truth's, on the 500 Hz internal grid, at the
        # samples (every fifth node); one recording's coverage, so below the benchmarks' 85-95 %
        grid = np.linspace(0.0, 1.6, 801)
        truth_mean = (window_matrix(grid, 0.02) @ STIM(grid))[::5]
        assert np.mean((lo <= truth_mean + 1e-9) & (truth_mean <= hi + 1e-9)) > 0.75
        # σ at the samples against the truth: the band's half-width (about 0.05) on the plateau,
        # plus the two switches, which the force places to within one 10 ms interval: two samples
        # off by up to the amplitude 0.7 add √(2 · 0.7² / 161) = 0.08 (these two seeds: 0.053, 0.052)
        rmse = float(np.sqrt(np.mean((sigma - STIM(cols["time_s"])) ** 2)))
        assert rmse < 0.1, rmse
        report = (res / "report.md").read_text()
        assert "## Noise level" in report and f"| {stem} |" in report and "converged" in report
