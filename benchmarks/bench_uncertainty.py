"""Calibration of the σ band: how often the true σ lies in the 90 % band of the main
job's adjoint reconstruction, over seeded synthetic recordings.

Each recording: the piglet soleus with Hatze's Model 5b (the bundled recordings' muscle) at a
length drawn from 0.85-1.10 l_ref, 1.0 s at 500 Hz with 0.05 N noise, and a stimulation drawn
from three shapes that the bundled sets contain: a pulse of random height 0.3-1 and duration,
a ramp, and a doublet of two pulses. α is chosen by the discrepancy principle, as in
``hillmj reconstruct``; the band is that of the 20 ms running mean
(:mod:`hillmj.reconstruction.uncertainty`), and "covered" means that the true σ's running
mean lies in it. Coverage is reported over all samples, over the samples where the true σ is
strictly inside (0, 1) (the clipped band contains a bound whenever it reaches it), and per
shape and length range; the goal is 85-95 %.

A second set (``--lab``) is what a physiologist brings: the study's muscle with Zajac
activation (ch7_zajac) at 0.90-1.05 l_ref, 1.6 s digitised at 100 Hz, coloured noise (AR(1),
20 ms correlation: lag-1 0.61 at 100 Hz) of 0.06-0.1 N, the noise level estimated from the
recording (:func:`hillmj.recordings.estimate_noise`); σ is optimised on the 500 Hz internal
grid and the band's coverage is that of the exact true stimulation's running mean on that grid.
Its table goes to ``benchmarks/results/bench_uncertainty_100hz.md`` (docs/control.md quotes it).

A third set (``--lab-prescribed``) is the same lab's length servo: the MTC follows a stretch by
2-4 mm and hold, a release by 2-4 mm and hold (half-sine velocity profiles over 0.1-0.2 s) or a
sinusoidal work loop of 1-2 mm at 1.5-3 Hz, within 0.91-1.04 l_ref; the truth follows the
trajectory at 1 kHz, the recording holds force (AR(1) noise as above) and length (white noise of
2-5 µm) at 100 Hz, and the reconstruction follows the recorded lengths as ``hillmj reconstruct
--mode prescribed`` does (:class:`hillmj.Prescribed`, window chosen from the length noise). Its
table goes to ``benchmarks/results/bench_uncertainty_100hz_prescribed.md``.

Usage: ``python benchmarks/run.py bench_uncertainty`` (about 10 s per recording on the 2-core
machine), or ``python benchmarks/bench_uncertainty.py [N_RECORDINGS] [--tv] [--widths] [--lab] [--lab-prescribed]``
(``--tv``: also the band of ``ocp_tv``; ``--widths``: only the table of band widths by window;
``--lab``: the 100 Hz coloured-noise set, ``--lab-prescribed``: the prescribed-length set,
each written to its results file).
"""

from __future__ import annotations

import sys
import time

import numpy as np

import hillmj
from hillmj.control.ocp import TrackingProblem
from hillmj.reconstruction import MuscleSystem, discrepancy_alpha, setup_for
from hillmj.reconstruction.methods.ocp import reconstruct_ocp_tv
from hillmj.reconstruction.uncertainty import sigma_band, window_matrix
from hillmj.recordings import bundled_recordings, read_recording, stimulation_from_truth
from hillmj.stimulation import Stimulation
from hillmj.targets import synthesize

N_RECORDINGS = 100
DURATION = 1.0
SHAPES = ("pulse", "ramp", "doublet")


def stimulation(shape: str, rng: np.random.Generator) -> Stimulation:
    """A random stimulation of the given shape within [0.1, 0.75] s (the rest relaxes)."""
    if shape == "pulse":
        on = rng.uniform(0.08, 0.2)
        return Stimulation.pulse(on, on + rng.uniform(0.25, 0.5), amplitude=rng.uniform(0.3, 1.0))
    if shape == "ramp":
        on, top = rng.uniform(0.08, 0.15), rng.uniform(0.4, 1.0)
        return Stimulation.piecewise_linear([0.0, on, on + rng.uniform(0.3, 0.45), 0.75, 0.7501, DURATION],
                                            [0.0, 0.0, top, top, 0.0, 0.0])  # fmt: skip
    a, b = rng.uniform(0.4, 1.0, 2)
    on = rng.uniform(0.08, 0.15)
    return Stimulation.piecewise_constant([on, on + 0.15, on + 0.25, on + 0.45], [0.0, a, 0.0, b, 0.0])


def case(k: int):
    rng = np.random.default_rng(1000 + k)
    shape = SHAPES[k % len(SHAPES)]
    rel = float(rng.uniform(0.85, 1.10))
    muscle = hillmj.load_muscle("piglet_soleus", activation="model5b")
    proto = hillmj.Isometric(l_mtc_rel=rel, stimulation=stimulation(shape, rng), t_span=(0.0, DURATION))
    return shape, rel, muscle, proto, synthesize(muscle, proto, rng, force_noise=0.05)


LAB_DURATION = 1.6
# the 100 Hz set has a results file of its own: run.py writes bench_uncertainty.md from run()
LAB_RESULTS = "bench_uncertainty_100hz"


def lab_case(k: int):
    """A 100 Hz recording with coloured noise of the study's muscle (module docstring)."""
    rng = np.random.default_rng(2800 + k)
    shape = SHAPES[k % len(SHAPES)]
    rel = float(rng.uniform(0.90, 1.05))
    muscle = hillmj.load_muscle("piglet_soleus", activation="ch7_zajac")
    stim = stimulation(shape, rng)
    proto = hillmj.Isometric(l_mtc_rel=rel, stimulation=stim, t_span=(0.0, LAB_DURATION))
    rec = synthesize(muscle, proto, rng, sample_rate=100.0, force_noise=float(rng.uniform(0.06, 0.1)),
                     noise_correlation_s=0.02)  # fmt: skip
    return shape, rel, muscle, proto, rec


PRESCRIBED_RESULTS = "bench_uncertainty_100hz_prescribed"
TRAJECTORIES = ("stretch-hold", "release", "sinusoid")


def smooth_step(t: np.ndarray, start: float, duration: float) -> np.ndarray:
    """0 before ``start``, 1 after ``start + duration``, a half-cosine between: a servo's ramp
    with a half-sine velocity profile (no velocity jump, which 100 Hz samples could not hold)."""
    x = np.clip((t - start) / duration, 0.0, 1.0)
    return 0.5 * (1.0 - np.cos(np.pi * x))


def length_trajectory(kind: str, t: np.ndarray, l_ref: float, rng: np.random.Generator) -> np.ndarray:
    """A length servo's trajectory [m] within the working range: a stretch by 2-4 mm and hold,
    a release by 2-4 mm and hold (both over 0.1-0.2 s, starting at 0.15-0.7 s), or a sinusoidal
    work loop of 1-2 mm at 1.5-3 Hz."""
    if kind == "sinusoid":
        centre, amp = rng.uniform(0.94, 1.0) * l_ref, rng.uniform(1e-3, 2e-3)
        return centre + amp * np.sin(2 * np.pi * rng.uniform(1.5, 3.0) * t + rng.uniform(0, 2 * np.pi))
    step = rng.uniform(2e-3, 4e-3) * (1.0 if kind == "stretch-hold" else -1.0)
    start = rng.uniform(0.92, 0.97) * l_ref if step > 0 else rng.uniform(0.97, 1.03) * l_ref
    return start + step * smooth_step(t, rng.uniform(0.15, 0.7), rng.uniform(0.1, 0.2))


def lab_prescribed_case(k: int):
    """A 100 Hz force and length recording along a length servo's trajectory (module docstring):
    the truth follows the trajectory at 1 kHz, the reconstruction the recorded 100 Hz lengths."""
    rng = np.random.default_rng(3800 + k)
    shape, kind = SHAPES[(k // len(TRAJECTORIES)) % len(SHAPES)], TRAJECTORIES[k % len(TRAJECTORIES)]
    muscle = hillmj.load_muscle("piglet_soleus", activation="ch7_zajac")
    stim = stimulation(shape, rng)
    t_fine = np.linspace(0.0, LAB_DURATION, int(round(LAB_DURATION * 1000)) + 1)
    l_true = length_trajectory(kind, t_fine, muscle.l_mtc_ref, rng)
    truth = hillmj.Prescribed(t_fine, l_true, stimulation=stim, window=3)
    rec = synthesize(muscle, truth, rng, sample_rate=100.0, force_noise=float(rng.uniform(0.06, 0.1)),
                     length_noise=float(rng.uniform(2e-6, 5e-6)), noise_correlation_s=0.02)  # fmt: skip
    proto = setup_for(rec, muscle).protocol  # what hillmj reconstruct --mode prescribed follows
    return shape, float(np.mean(l_true) / muscle.l_mtc_ref), muscle, proto, rec, kind


def measure(n: int, with_tv: bool = False, make=case) -> list[dict]:
    rows = []
    for k in range(n):
        shape, rel, muscle, proto, rec, *kind = make(k)
        t0 = time.perf_counter()
        res = discrepancy_alpha(muscle, proto, rec).result
        row = {"k": k, "shape": shape, "l_rel": rel, "wall_s": time.perf_counter() - t0}
        if kind:
            row["trajectory"] = kind[0]
        methods = [("ocp", res)]
        if with_tv:
            methods.append(("ocp_tv", reconstruct_ocp_tv(muscle, proto, rec, alpha=res.objective.alpha)))
        # the exact truth on the grid σ was optimised on (the 100 Hz samples of a switch would ramp it)
        truth = stimulation_from_truth(rec.truth)(res.grid_t)
        row["noise_ratio"] = res.noise_std / rec.truth["noise"]["force_N_sd"]
        for name, r in methods:
            inside = r.band.contains(truth)
            grid_mean = window_matrix(res.grid_t, r.band.window_s) @ truth
            truth_mean = grid_mean if r.band.samples is None else grid_mean[r.band.samples]
            interior = (truth_mean > 1e-9) & (truth_mean < 1 - 1e-9)
            row[name] = {
                "covered": int(np.sum(inside)),
                "n": int(inside.size),
                "covered_interior": int(np.sum(inside & interior)),
                "n_interior": int(np.sum(interior)),
                "median_half_width": float(np.median(r.band.half_width)),
                "sigma_rmse": float(r.sigma_rmse),
            }
        rows.append(row)
    return rows


def _share(rows, name, key_c, key_n, pick=lambda r: True) -> tuple[float, float, float, int]:
    """Pooled coverage, and the 10th/90th percentile of the per-recording coverage."""
    sel = [r[name] for r in rows if pick(r) and r[name][key_n] > 0]
    pooled = sum(s[key_c] for s in sel) / max(1, sum(s[key_n] for s in sel))
    per = [s[key_c] / s[key_n] for s in sel]
    return (
        pooled,
        float(np.percentile(per, 10)) if per else float("nan"),
        float(np.percentile(per, 90)) if per else float("nan"),
        len(sel),
    )


def report(rows: list[dict], names=("ocp",), title: str | None = None, subsets=None) -> list[str]:
    title = title or (f"{len(rows)} seeded synthetic recordings (Model 5b, 0.85-1.10 l_ref, 0.05 N, "
                      "α by the discrepancy principle; nominal 90 %, 20 ms running mean)")  # fmt: skip
    out = [
        f"### σ band calibration: {title}",
        "",
        "| method | samples | subset | recordings | pooled coverage | per-recording 10th-90th percentile |",
        "|---|---|---|---|---|---|",
    ]
    subsets = subsets or [("all", lambda r: True)] + [(s, lambda r, s=s: r["shape"] == s) for s in SHAPES] + [
        ("0.85-0.97 l_ref", lambda r: r["l_rel"] < 0.97), ("0.97-1.03 l_ref", lambda r: 0.97 <= r["l_rel"] < 1.03),
        ("1.03-1.10 l_ref", lambda r: r["l_rel"] >= 1.03)]  # fmt: skip
    for name in names:
        for kind, kc, kn in (("all", "covered", "n"), ("true σ in (0, 1)", "covered_interior", "n_interior")):
            for label, pick in subsets:
                pooled, p10, p90, m = _share(rows, name, kc, kn, pick)
                if m == 0:
                    continue
                out.append(f"| {name} | {kind} | {label} | {m} | {pooled:.1%} | {p10:.0%}-{p90:.0%} |")
    hw = np.median([r["ocp"]["median_half_width"] for r in rows])
    ratios = [r["noise_ratio"] for r in rows]
    out += ["", f"Median band half-width (ocp): {hw:.3f}; noise estimate / true SD: median {np.median(ratios):.2f} "
            f"(range {min(ratios):.2f}-{max(ratios):.2f}); wall time per recording (α search and band): "
            f"median {np.median([r['wall_s'] for r in rows]):.1f} s."]  # fmt: skip
    return out


def lab_report(rows: list[dict]) -> list[str]:
    title = (f"{len(rows)} seeded synthetic 100 Hz recordings (ch7_zajac, 0.90-1.05 l_ref, 1.6 s, AR(1) noise of "
             "0.06-0.1 N with 20 ms correlation, noise estimated; α by the discrepancy principle; nominal 90 %, "
             "20 ms running mean)")  # fmt: skip
    return report(rows, title=title)


def lab_prescribed_report(rows: list[dict]) -> list[str]:
    title = (f"{len(rows)} seeded synthetic 100 Hz force and length recordings along a prescribed length "
             "(ch7_zajac; stretch-hold and release by 2-4 mm, sinusoid of 1-2 mm at 1.5-3 Hz; 1.6 s; AR(1) force "
             "noise of 0.06-0.1 N with 20 ms correlation and white length noise of 2-5 µm, noise estimated; α by the "
             "discrepancy principle; nominal 90 %, 20 ms running mean)")  # fmt: skip
    subsets = [("all", lambda r: True)] + [(s, lambda r, s=s: r["trajectory"] == s) for s in TRAJECTORIES] + [
        (s, lambda r, s=s: r["shape"] == s) for s in SHAPES]  # fmt: skip
    # the noise estimate detrends 0.1 s windows by a quadratic: a force that moves everywhere (a work
    # loop) leaves part of itself in the residual, so the ratio is shown by trajectory
    by = []
    for kind in TRAJECTORIES:
        ratios = [r["noise_ratio"] for r in rows if r["trajectory"] == kind]
        if ratios:
            by.append(f"{kind} median {np.median(ratios):.2f} (range {min(ratios):.2f}-{max(ratios):.2f})")
    return report(rows, title=title, subsets=subsets) + [
        "",
        "Noise estimate / true SD by trajectory: " + "; ".join(by) + ".",
    ]


def write_lab_results(lines: list[str], start, load_start, name: str = LAB_RESULTS) -> None:
    """The table under benchmarks/run.py's label line (date, machine, load)."""
    from run import label, write

    write(name, label(start, load_start), "\n".join(lines))


def window_widths(stems=("iso_clean_0.94", "iso_clean_1.08"), windows=(0.0, 0.004, 0.01, 0.02, 0.04)) -> list[str]:
    """Median band half-width over the stimulated samples for running means of several
    windows, on bundled recordings (α by the discrepancy principle): what a force determines."""
    out = [
        "### What a force determines: band half-width by the window of σ's running mean (bundled recordings)",
        "",
        "| recording | α | " + " | ".join(f"{1e3 * w:g} ms" for w in windows) + " |",
        "|---|---|" + "---|" * len(windows),
    ]
    for stem in stems:
        rec = read_recording(next(p for p in bundled_recordings() if p.stem == stem))
        setup = setup_for(rec)
        r = discrepancy_alpha(setup.muscle, setup.protocol, rec, uncertainty=False).result
        problem = TrackingProblem(MuscleSystem(setup.muscle, setup.protocol, rec.t), rec.force,
                                  alpha=r.objective.alpha, lower=0.0, upper=1.0)  # fmt: skip
        on = rec.sigma > 0
        cells = []
        for w in windows:
            band = sigma_band(problem, r.sigma, r.noise_std, window_s=w)
            cells.append(f"±{np.median(band.half_width[on]):.3f} (sd {np.median(band.sd[on]):.2f})")
        out.append(f"| {stem} | {r.objective.alpha:.3g} | " + " | ".join(cells) + " |")
    return out


# the section docs/benchmarks.md shows (run.py); the band widths by window stay in the results file
HEADLINE = "σ band calibration"


def run() -> list[str]:
    return window_widths() + [""] + report(measure(N_RECORDINGS))


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    tv = "--tv" in sys.argv
    n = int(args[0]) if args else N_RECORDINGS
    if "--widths" in sys.argv:
        print("\n".join(window_widths()))
        sys.exit(0)
    if "--lab" in sys.argv or "--lab-prescribed" in sys.argv:
        import datetime

        from run import load_average

        start, load_start = datetime.datetime.now(datetime.UTC), load_average()
        if "--lab-prescribed" in sys.argv:
            lines = lab_prescribed_report(measure(n if args else 20, make=lab_prescribed_case))
            write_lab_results(lines, start, load_start, PRESCRIBED_RESULTS)
        else:
            lines = lab_report(measure(n if args else 20, make=lab_case))
            write_lab_results(lines, start, load_start)
        print("\n".join(lines))
        sys.exit(0)
    rows = measure(n, tv)
    print("\n".join(report(rows, ("ocp", "ocp_tv") if tv else ("ocp",))))
