"""Wall time of ``hillmj reconstruct --method ocp`` on a long recording (issue #28, item 5): a
60 s isometric recording at 1 kHz (60001 samples; Zajac activation, a train of pulses of random
height, AR(1) noise of 0.08 N with 10 ms correlation), reconstructed with α = 0.1 and its band,
which is computed in overlapping pieces (:data:`hillmj.reconstruction.uncertainty.BAND_MARGIN_S`).

Usage: ``python benchmarks/bench_long_recording.py [DURATION_S] [RATE_HZ]`` (default 60 s at
1 kHz); ``python benchmarks/run.py bench_long_recording``.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import hillmj
from hillmj.io import OutputDir
from hillmj.recordings import write_recording
from hillmj.stimulation import Stimulation
from hillmj.targets import synthesize

DURATION_S = 60.0
RATE_HZ = 1000.0


def recording(duration: float, rate: float):
    rng = np.random.default_rng(28)
    muscle = hillmj.load_muscle("piglet_soleus", activation="ch7_zajac")
    on = np.arange(0.5, duration - 1.5, 2.0)
    times = np.ravel(np.column_stack([on, on + rng.uniform(0.4, 1.0, on.size)]))
    levels = np.ravel(np.column_stack([rng.uniform(0.3, 1.0, on.size), np.zeros(on.size)]))
    stim = Stimulation.piecewise_constant(times, np.concatenate([[0.0], levels]))
    proto = hillmj.Isometric(l_mtc_rel=1.0, stimulation=stim, t_span=(0.0, duration))
    return synthesize(muscle, proto, rng, sample_rate=rate, force_noise=0.08, noise_correlation_s=0.01)


def measure(duration: float = DURATION_S, rate: float = RATE_HZ) -> dict:
    import json

    rec = recording(duration, rate)
    with tempfile.TemporaryDirectory() as tmp:
        with OutputDir(Path(tmp) / "in") as out:
            csv, _ = write_recording(out, "long", rec)
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "hillmj", "reconstruct", str(csv), "--method", "ocp", "--alpha", "0.1",
                        "--out", str(Path(tmp) / "out"), "--no-progress"], check=True, capture_output=True)  # fmt: skip
        wall = time.perf_counter() - t0
        summary = json.loads((Path(tmp) / "out" / "summary.json").read_text())
    r = summary["recordings"]["long"]["methods"]["ocp"]
    return {"duration_s": duration, "rate_hz": rate, "samples": rec.t.size, "wall_s": wall,
            "method_s": r["wall_time_s"], "status": r["status"], "sigma_rmse": r["sigma_rmse"],
            "output_rmse": r["output_rmse"], "band": r["band"], "band_note": r["band_note"]}  # fmt: skip


def report(row: dict) -> list[str]:
    import re

    b = row["band"]
    took = re.search(r"\(([0-9.]+) s\)", row["band_note"] or "")
    band = (f"in pieces of {b['piece_s']:g} s, median ± {b['median_half_width']:.3f}" if b
            else f"none: {row['band_note']}")  # fmt: skip
    return [
        f"### A long recording: `hillmj reconstruct --method ocp --alpha 0.1` on {row['duration_s']:g} s at "
        f"{row['rate_hz']:g} Hz",
        "",
        "| samples | command wall time | ocp solve | band | status | σ RMSE | output RMSE | band |",
        "|---|---|---|---|---|---|---|---|",
        f"| {row['samples']} | {row['wall_s']:.1f} s | {row['method_s']:.1f} s | {took.group(1) if took else '-'} s "
        f"| {row['status']} | {row['sigma_rmse']:.3f} | {row['output_rmse']:.3f} N | {band} |",
        "",
        "The command's time beyond solve and band: reading, the input checks (settling time, achievable band), "
        "the replay of σ and of the truth on the adaptive reference model, and the report's figures.",
    ]


def run() -> list[str]:
    return report(measure())


if __name__ == "__main__":
    args = [float(a) for a in sys.argv[1:3]]
    print("\n".join(report(measure(*args))))
