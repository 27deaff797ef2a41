"""What a reconstructed σ shows, in the thesis' terms (Ch 7.4), and the identifiability
measures that explain where it cannot match the truth."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..equilibrium import find_equilibrium
from ..params import Muscle
from ..presets import parameter_values
from ..protocols import protocol_fields
from .history import HISTORY_EFFECTS, stretch_check
from .job import RecordingJob
from .uncertainty import band_coverage

__all__ = [
    "StimulationFeatures",
    "stimulation_features",
    "saturation_sigma",
    "stimulation_gain",
    "job_summary",
    "quality_verdict",
    "observations",
    "END_WINDOW_S",
    "QUALITY_SIGMA_RMSE",
    "QUALITY_OUTPUT_OVER_NOISE",
]

END_WINDOW_S = 0.05
"""The end of a recording whose σ the reconstruction cannot see: the activation and the
electro-mechanical delay take longer than this to show in the output."""


@dataclass(frozen=True)
class StimulationFeatures:
    """What the thesis discusses about a reconstructed isometric σ(t) (Ch 7.4, Figs 7.2/7.4).

    The windows are placed relative to the stimulation period [t_on, t_off] of a reference σ
    (the truth when known, else σ itself), D = t_off - t_on; for the thesis' pulse on
    [0.1, 1.1) s they are the times in parentheses.

    Attributes:
        reference_onset_s, reference_offset_s: t_on and t_off [s].
        plateau: mean σ over [t_on + 0.2 D, t_on + 0.6 D] (0.3-0.7 s: after the rise, before a
            fatigue-like decline matters); the thesis' "σ* < 0.6 at short lengths with Zajac".
        onset_s: when σ first stays at half the plateau or above for 10 ms [s]; earlier than
            the true onset is the thesis' "early rise".
        offset_s: when σ last leaves that level after at least 10 ms above it [s].
        peak: largest σ in [t_on + 0.7 D, t_off + 0.1 D] (0.8-1.2 s).
        peak_time_s: when it occurs [s]; rising above ``before_peak`` late in the stimulation
            is the thesis' "local peak of σ* at t ≈ 1 s".
        before_peak: mean σ over [t_on + 0.65 D, t_on + 0.75 D] (0.75-0.85 s).
        pre_onset: mean σ over the first half of the time before t_on: σ > 0 there is the
            thesis' answer to a recorded passive force above the model's (Fig 7.4).
    """

    reference_onset_s: float
    reference_offset_s: float
    plateau: float
    onset_s: float
    offset_s: float
    peak: float
    peak_time_s: float
    before_peak: float
    pre_onset: float


def _switch_times(t: np.ndarray, sigma: np.ndarray, level: float, persistence: float) -> tuple[float, float]:
    """First and last time σ stays >= level for at least ``persistence`` seconds."""
    # k samples span (k - 1) intervals: 10 ms at 500 Hz needs 6 samples, not 5
    k = max(1, int(math.ceil(persistence / float(np.median(np.diff(t))) - 1e-9)) + 1)
    runs = np.convolve((sigma >= level).astype(int), np.ones(k, dtype=int), mode="valid") == k
    hits = np.flatnonzero(runs)
    if not hits.size:
        return math.nan, math.nan
    return float(t[hits[0]]), float(t[hits[-1] + k - 1])


def stimulation_features(
    t: np.ndarray, sigma: np.ndarray, reference: np.ndarray | None = None, *, persistence: float = 0.01
) -> StimulationFeatures | None:
    """Features of a pulse-like σ(t) against ``reference`` (the true σ; default σ itself).

    None if σ is not finite or the reference has no stimulation period (it never stays at half
    its maximum for ``persistence`` seconds).
    """
    t, sigma = np.asarray(t, float), np.asarray(sigma, float)
    ref = sigma if reference is None else np.asarray(reference, float)
    if not (np.all(np.isfinite(sigma)) and np.all(np.isfinite(ref))) or np.max(ref) <= 0:
        return None
    on, off = _switch_times(t, ref, 0.5 * float(np.max(ref)), persistence)
    if not (math.isfinite(on) and off > on):
        return None
    d = off - on

    def mean(a, b):
        w = (t >= a) & (t <= b)
        return float(np.mean(sigma[w])) if w.any() else math.nan

    plateau = mean(on + 0.2 * d, on + 0.6 * d)
    onset, offset = _switch_times(t, sigma, 0.5 * plateau, persistence) if plateau > 0 else (math.nan, math.nan)
    late = (t >= on + 0.7 * d) & (t <= off + 0.1 * d)
    k = int(np.argmax(np.where(late, sigma, -np.inf)))
    return StimulationFeatures(
        on, off, plateau, onset, offset, float(sigma[k]), float(t[k]),
        mean(on + 0.65 * d, on + 0.75 * d), mean(t[0], t[0] + 0.5 * (on - t[0])),
    )  # fmt: skip


def stimulation_gain(muscle: Muscle, l_mtc: float, low: float = 0.8, high: float = 1.0) -> float:
    """F_eq(high) - F_eq(low) [N]: how much the steady isometric force at ``l_mtc`` changes
    between two constant stimulations. Where it is below the recording's noise, σ in that
    range is weakly determined and the regularisation biases it towards ``low`` (Model 5b:
    0.2-0.3 N for 0.8 -> 1 up to 1.00 l_ref, 0.03-0.07 N at 1.06-1.10 l_ref)."""
    return float(find_equilibrium(muscle, l_mtc, high).f_mtc - find_equilibrium(muscle, l_mtc, low).f_mtc)


def saturation_sigma(muscle: Muscle, l_mtc: float, fraction: float = 0.99) -> float:
    """The smallest constant σ whose isometric equilibrium force at ``l_mtc`` reaches
    ``fraction`` of the active range F(σ = 1) - F(σ = 0).

    Above it σ hardly changes the force, so a reconstruction cannot tell σ from 1 and the
    regularisation settles near it. With Hatze activation it falls with length (the activity
    saturates earlier at long CE lengths): 0.97 at 0.85 l_ref but 0.59 at 1.10 l_ref for
    Model 5b (99 %); with Zajac (ch7_zajac) it is 0.98-1.0 everywhere.
    """
    if not 0.0 < fraction < 1.0:
        raise ValueError(f"fraction = {fraction!r} is invalid: expected a number in (0, 1)")
    sig = np.linspace(0.0, 1.0, 101)
    force = np.array([find_equilibrium(muscle, l_mtc, float(x)).f_mtc for x in sig])
    reached = force >= force[0] + fraction * (force[-1] - force[0])
    return float(sig[int(np.argmax(reached))])


def _experiment_fields(protocol) -> dict:
    """The protocol's fields for summary.json, without the ones the reconstruction ignores:
    the stimulation and the onset ``t_stim`` that only builds its default (σ is what is
    reconstructed), and ``l_mtc_rel`` when an explicit ``l_mtc`` overrides it; their defaults
    would otherwise be reported as if used."""
    fields = {k: v for k, v in protocol_fields(protocol).items() if k != "t_stim"}
    if fields.get("l_mtc") is not None:
        fields.pop("l_mtc_rel", None)
    return fields


def job_summary(jobs: Sequence[RecordingJob], *, engine: str, alpha: float | str) -> dict:
    """Every method of every recording scored alike, with what explains the scores: the
    content of ``summary.json``. Per recording: the muscle's parameter values, the experiment,
    the α and how it was chosen, J of the true σ, the identifiability measures (:func:`saturation_sigma`,
    :func:`stimulation_gain`) and the true σ's features; per method the result's
    :meth:`~hillmj.reconstruction.problem.ReconstructionResult.summary`, the output RMSE over
    the true noise, σ RMSE without the last :data:`END_WINDOW_S`, the distance of the output to
    the true σ's and the σ's features (isometric)."""
    recs = {}
    for j in jobs:
        rec, setup, run = j.recording, j.setup, j.run
        truth_noise = (rec.truth.get("noise") or {}) if rec.truth else {}
        noise = truth_noise.get("force_N_sd", truth_noise.get("l_mtc_m_sd"))
        entry = {
            "source": rec.source,
            "mode": setup.mode,
            "family": rec.meta.get("family"),
            "muscle": f"{setup.muscle.name}/{setup.muscle.variant}",
            # every value the model used, as a parameter file holds them (--params reads this back)
            "muscle_parameters": parameter_values(setup.muscle),
            "experiment": _experiment_fields(setup.protocol),
            "l_mtc_m": setup.protocol.initial_length(setup.muscle),
            "l_mtc_rel": setup.protocol.initial_length(setup.muscle) / setup.muscle.l_mtc_ref,
            "noise_std_true": noise,
            "artefacts": (rec.truth or {}).get("artefacts"),
            "warnings": list(j.warnings),
            "alpha": run.alpha,
            "methods": {},
        }
        if run.alpha_choice is not None:
            c = run.alpha_choice
            entry["alpha_choice"] = {"rule": "discrepancy principle (largest α with output RMSE <= target)",
                                     "target_rmse": c.target_rmse, "noise_std_estimate": c.noise_std,
                                     "trials": [{"alpha": a, "output_rmse": e} for a, e in c.trials],
                                     "wall_time_s": c.wall_time_s, "at_bound": c.at_bound}  # fmt: skip
        if run.truth_objective is not None:
            entry["truth_objective"] = dataclasses.asdict(run.truth_objective)
        reach = next((r.achievable for r in run.results if r.achievable is not None), None)
        if setup.mode == "isometric" and reach is not None:
            rest = rec.t <= rec.t[0] + 0.05  # before any stimulation of the bundled protocols
            entry["passive_excess_N"] = float(np.mean(rec.force[rest] - reach.lower[rest]))
        if setup.mode == "isometric":
            entry["saturation_sigma"] = saturation_sigma(setup.muscle, entry["l_mtc_m"])
            entry["force_gain_0.8_to_1_N"] = stimulation_gain(setup.muscle, entry["l_mtc_m"])
            truth_muscle = (rec.truth or {}).get("muscle") or {}
            entry["generated_by"] = truth_muscle.get("variant")
            if rec.sigma is not None:
                f = stimulation_features(rec.t, rec.sigma, rec.sigma)
                entry["truth_features"] = None if f is None else dataclasses.asdict(f)
        for r in run.results:
            s = r.summary()
            if noise:
                s["output_rmse_over_noise"] = r.output_rmse / noise
            if rec.sigma is not None:
                inner = r.t <= r.t[-1] - END_WINDOW_S
                s[f"sigma_rmse_without_last_{END_WINDOW_S * 1e3:.0f}ms"] = float(
                    np.sqrt(np.mean((r.sigma[inner] - rec.sigma[inner]) ** 2))
                )
            if run.truth_output is not None:
                # how far the true σ's output is from this σ's: below the noise, no recording tells them apart
                s["output_rms_vs_true_sigma"] = float(np.sqrt(np.mean((r.output - run.truth_output) ** 2)))
            if setup.mode == "isometric":
                f = stimulation_features(r.t, r.sigma, rec.sigma)
                s["features"] = None if f is None else dataclasses.asdict(f)
            if r.band is not None and rec.sigma is not None:
                s["band"]["truth_coverage"] = band_coverage(r.band, rec.sigma)
            if np.all(np.isfinite(r.output)):
                lag1 = r.noise.lag1 if r.noise is not None else 0.0
                s["residuals"] = residual_diagnostics(r.t, r.output - r.target, r.noise_std, lag1)
                check = stretch_check(setup.protocol, r.t, r.sigma, r.target - r.output, r.noise_std,
                                      setup.muscle.ce.l_ce_opt)  # fmt: skip
                if check is not None:
                    s["after_stretch"] = check.summary()
            entry["methods"][r.method] = s
        checks = [s["after_stretch"] for s in entry["methods"].values() if "after_stretch" in s]
        if checks:
            # what the model lacks is said whatever the residual; whether the data show it, per method
            entry["history_effects"] = {"not_modelled": list(HISTORY_EFFECTS),
                                        "exceeds_noise": any(c["exceeds_noise"] for c in checks)}  # fmt: skip
        recs[j.stem] = entry
    return {
        "engine": engine,
        "alpha": alpha,
        "methods": list(dict.fromkeys(r.method for j in jobs for r in j.run.results)),
        "objective": "J = ½∫((y - ȳ)/y_scale)² dt + α/2 ∫σ² dt (Eq 7.18), y_scale 1 N (force) or 0.1 mm (length)",
        "recordings": recs,
    }


RESIDUAL_WINDOW_S = 0.05
"""Window [s] of the residual's running mean in :func:`residual_diagnostics`."""


def residual_diagnostics(t: np.ndarray, residual: np.ndarray, noise_std: float, noise_lag1: float = 0.0) -> dict:
    """Whether a fit's residual looks like the noise: for noise of the recording's level and
    lag-1 correlation ρ (0: white; the recording's estimate, :attr:`NoiseEstimate.lag1`, where
    it is coloured) the RMSE is 1 × the noise, the residual's lag-1 autocorrelation ρ₁ is
    ρ ± 2/√N, and the running mean over :data:`RESIDUAL_WINDOW_S` (n samples) has the RMS of an
    AR(1)'s n-mean, noise·√((1 + 2Σ_j (1 - j/n) ρ^j)/n), i.e. a ratio of 1. A model that cannot
    represent the muscle leaves residuals structured in time: ρ₁ well above ρ and a smoothed
    ratio of several. Judged against white noise, coloured noise alone looked structured."""
    res = np.asarray(residual, dtype=float)
    n = res.shape[0]
    rho = float(noise_lag1) if math.isfinite(noise_lag1) else 0.0
    centred = res - res.mean()
    denom = float(np.sum(centred * centred))
    rho1 = float(np.sum(centred[1:] * centred[:-1]) / denom) if denom > 0 else 0.0
    h = float((t[-1] - t[0]) / (n - 1))
    k = max(1, int(round(RESIDUAL_WINDOW_S / h)))
    smooth = np.convolve(res, np.ones(k) / k, mode="valid")
    j = np.arange(1, k)
    inflation = 1.0 + 2.0 * float(np.sum((1.0 - j / k) * rho**j))
    expected = noise_std * math.sqrt(inflation / k) if noise_std > 0 else float("nan")
    bound = 2.0 / math.sqrt(n)
    return {
        "rmse_over_noise_estimate": float(np.sqrt(np.mean(res * res)) / noise_std) if noise_std > 0 else None,
        "lag1_autocorrelation": rho1,
        "noise_lag1": rho,
        "white_noise_lag1_bound": bound,
        "smoothed_rms_over_expected": float(np.sqrt(np.mean(smooth * smooth)) / expected) if noise_std > 0 else None,
        "window_s": k * h,
        "structured": bool(
            rho1 - rho > bound and noise_std > 0 and np.sqrt(np.mean(smooth * smooth)) > 2.0 * expected
        ),  # fmt: skip
    }


QUALITY_SIGMA_RMSE = 0.10
"""The quality bar on recordings without artefacts: OCP σ RMSE against the truth at most this..."""
QUALITY_OUTPUT_OVER_NOISE = 1.5
"""... and its output RMSE at most this many times the noise level (stated for forces; lifts
are judged too)."""


def quality_verdict(entry: dict) -> tuple[bool, str] | None:
    """The quality bar for one recording of :func:`job_summary`: ``(passed, why not)``, or None
    where it does not apply (artefacts, no true noise level, no ``ocp`` result). "Why not" names
    the cause of a miss where the numbers show it: the output misfit, σ near 1 being weakly
    determined where the force saturates, or σ in the last :data:`END_WINDOW_S`."""
    s = entry
    art = s.get("artefacts") or {}
    clean = s.get("noise_std_true") and not any(art.get(k) for k in ("decline_per_s", "passive_offset"))
    if not (clean and "ocp" in s["methods"]):
        return None
    r = s["methods"]["ocp"]
    sigma_ok = r["sigma_rmse"] is not None and r["sigma_rmse"] <= QUALITY_SIGMA_RMSE
    output_ok = r.get("output_rmse_over_noise") is not None and r["output_rmse_over_noise"] <= QUALITY_OUTPUT_OVER_NOISE
    ok = sigma_ok and output_ok
    # both explanations are about σ: they do not excuse a fit that misses the data
    why = "" if output_ok else "the output misfit is above the bar"
    gain, noise = s.get("force_gain_0.8_to_1_N"), s.get("noise_std_true")
    if not ok and output_ok and gain is not None and gain < 2 * noise:
        why = (f"lowering σ from 1 to 0.8 changes the steady force by only {gain:.3f} N here (noise {noise:g} N; "
               f"the force saturates from σ ≈ {s['saturation_sigma']:.2f}): σ near 1 is weakly determined and the "
               "regularisation biases it low")  # fmt: skip
    inner = r.get(f"sigma_rmse_without_last_{END_WINDOW_S * 1e3:.0f}ms")
    if not ok and output_ok and not why and inner is not None and inner <= QUALITY_SIGMA_RMSE:
        why = (f"σ in the last {END_WINDOW_S * 1e3:.0f} ms cannot act on the recorded output before the window "
               f"ends (the co-state vanishes at T), so the regularisation drives it down there; without them "
               f"σ RMSE = {inner:.3f}")  # fmt: skip
    return ok, why


def observations(entry: dict) -> list[str]:
    """What the adjoint reconstruction of one recording of :func:`job_summary` shows, in the
    thesis' terms (Ch 7.4): each effect is stated only where the numbers show it, with its
    cause. Empty without a known truth or without ``ocp`` features."""
    s = entry
    tf = s.get("truth_features")
    f = s["methods"].get("ocp", {}).get("features")
    if not (tf and f):
        return []
    art = s.get("artefacts") or {}
    notes = []
    early = (tf["onset_s"] - f["onset_s"]) * 1e3
    if early > 4 and f["pre_onset"] < 0.5 * f["plateau"]:
        notes.append(f"σ* rises {early:.0f} ms before the true onset (the thesis' early rise: a recorded rise "
                     "steeper than the model's)")  # fmt: skip
    excess = s.get("passive_excess_N")
    if excess is not None and excess > 0.1:
        notes.append(f"the recorded passive force exceeds the model's by {excess:.2f} N and σ* = {f['pre_onset']:.2f} "
                     "before the onset produces it (thesis Fig 7.4 at 1.1 l_ref)")  # fmt: skip
    elif excess is not None and excess < -0.1:
        notes.append(f"the recorded passive force lies {-excess:.2f} N below what the model produces at σ = 0: "
                     "σ* stays 0 there and the fit follows the achievable bound (thesis at 1.06 l_ref)")  # fmt: skip
    gap = tf["plateau"] - f["plateau"]
    if gap > 0.1:
        why = []
        if s.get("generated_by") and s["generated_by"] != s["muscle"].split("/")[-1]:
            why.append(f"the data come from activation {s['generated_by']}, the model uses "
                       f"{s['muscle'].split('/')[-1]}")  # fmt: skip
        if art.get("decline_per_s"):
            why.append("the fatigue-like force decline lowers the force the model must produce")
        gain = s.get("force_gain_0.8_to_1_N")
        if gain is not None and s.get("noise_std_true") and gain < 2 * s["noise_std_true"]:
            why.append(f"the model's force saturates from σ ≈ {s['saturation_sigma']:.2f} at this length (σ 0.8 -> 1 "
                       f"adds only {gain:.3f} N), so σ near 1 is weakly determined and the regularisation biases "
                       "it low")  # fmt: skip
        notes.append(f"plateau σ* = {f['plateau']:.2f} against the true {tf['plateau']:.2f}"
                     + (": " + "; ".join(why) if why else ""))  # fmt: skip
    rise = f["peak"] - f["before_peak"]
    on, d = tf["reference_onset_s"], tf["reference_offset_s"] - tf["reference_onset_s"]
    window = f"{on + 0.65 * d:.2f}-{on + 0.75 * d:.2f} s"  # StimulationFeatures.before_peak
    if rise > 0.05 and f["peak_time_s"] > on + 0.75 * d:
        notes.append(f"a local peak σ* = {f['peak']:.2f} at {f['peak_time_s']:.2f} s, {rise:.2f} above σ* over "
                     f"{window} (the thesis' peak near 1 s, Ch 7.4.1)")  # fmt: skip
    elif f["plateau"] - f["before_peak"] > 0.02:
        notes.append(f"σ* follows the decline (from {f['plateau']:.2f} to {f['before_peak']:.2f} over {window}) without a "
                     "local peak near 1 s: in these synthetic data the force decays after switch-off as the model's "
                     "does at the lowered σ; the thesis' peak came from real data whose decay it could not match "
                     "otherwise")  # fmt: skip
    late = f["offset_s"] - tf["offset_s"]
    if abs(late) > 0.006:
        notes.append(f"σ* ends {late * 1e3:+.0f} ms from the true switch-off ({tf['offset_s']:.3f} s)")
    return notes
