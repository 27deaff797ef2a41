"""Chapter 4: switching times and delays from force recordings, and least-squares parameter estimation.

Switching times (§4.2.2, the curvature method). A step of the stimulation makes a step of
d²F_MTC/dt². The switch-on is the last sample before the force has risen by F_max/100 at which
the curvature was not positive, the switch-off the last sample before the force has fallen by
F_max/100 at which it was not negative; the electro-mechanical delay (EMD, §4.3.1) is the time
from there until the force has changed by F_max/100. Derivatives are central differences on
the sample grid (MATLAB's ``gradient``). Two practical choices the thesis leaves open: a
curvature counts as "not positive/negative" within three standard deviations of its noise
(estimated on the resting samples) and at least 1e-3 of the transition's largest |d²F/dt²| (the
model's force plateau is not exactly flat), and noisy recordings are
smoothed first (Savitzky-Golay, ``smooth`` seconds) because a second difference of 500 Hz data
amplifies noise by ~10⁵.

Estimation (§4.2.4, Eq 4.8). Λ* = argmin ½ Σ_recordings Σ_k (F(t_k; Λ) - F̄_k)², solved by
``scipy.optimize.least_squares`` with the bounded trust-region reflective method (MATLAB's
``lsqnonlin``) and the Jacobian from the forward sensitivities (Eq 4.5) — no finite
differences. The parameters are scaled by their start values. Uncertainties come from the
Jacobian at the optimum: Cov = s²(JᵀJ)⁻¹ with s² the residual variance. Per recording the
residual is reported as ‖F - F̄‖₂ over its samples [N] (Table 4.1 layout: one row per
recording, one column per model).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

import numpy as np

from ..params import PARAMETER_GROUPS, Muscle
from ..presets import load_muscle
from ..protocols import ISOMETRIC_LENGTHS, Isometric, Prescribed, Protocol
from ..recordings import Recording, RecordingError, stimulation_from_truth
from ..simulate import SimulationError, simulate
from ..stimulation import Stimulation
from ..targets import Artefacts, synthesize
from .local import forward_sensitivities, resolve_parameters

__all__ = [
    "MIN_SAMPLES",
    "Experiment",
    "experiment_from_recording",
    "bundled_experiments",
    "SwitchingTimes",
    "switching_times",
    "FitResult",
    "fit_parameters",
    "residual_norms",
    "default_bounds",
    "LAMBDA_H",
    "LAMBDA_DZ",
    "LAMBDA_DH",
    "TWIN_T_END",
    "twin_recordings",
    "TwinExperiment",
    "twin_experiment",
]

MIN_SAMPLES = 20
"""Fewest samples a recording may have (the curvature method needs several per transition)."""

LAMBDA_H = PARAMETER_GROUPS["Hatze"][1:] + ("q0",)
"""Λ_H of Eq 4.6: ℓ_ρ, ρ_c, ν, m, q0 (Model 4)."""
LAMBDA_DZ = ("a_rel0", "b_rel0", "f_e", "s_e", "q0", "beta", "tau")
"""Λ_D,Z of Eq 4.6 (Model 5a)."""
LAMBDA_DH = ("a_rel0", "b_rel0", "f_e", "s_e", "l_rho", "rho_c", "nu", "m", "q0")
"""Λ_D,H of Eq 4.6 (Model 5b)."""


@dataclass(frozen=True, eq=False)
class Experiment:
    """A recorded experiment: the data (a :class:`hillmj.recordings.Recording`) and the protocol
    the model runs to reproduce it (MTC length, the stimulation with the switching times used).

    Attributes:
        recording: the measured force.
        protocol: the experiment for the model.
        label: a name (default: the relative length).
    """

    recording: Recording
    protocol: Protocol
    label: str = ""

    def __post_init__(self) -> None:
        rec = self.recording
        where = rec.source or "recording"
        if rec.force is None:
            raise RecordingError(f"{where}: an isometric fit needs a force_N column")
        if rec.t.size < MIN_SAMPLES:
            raise RecordingError(f"{where} has {rec.t.size} samples: too few, expected at least {MIN_SAMPLES}")
        t0, t1 = self.protocol.t_span
        if rec.t[0] < t0 or rec.t[-1] > t1:
            raise RecordingError(
                f"{where} spans [{rec.t[0]:g}, {rec.t[-1]:g}] s, outside its protocol's window [{t0:g}, {t1:g}] s"
            )
        if not self.label:
            rel = rec.meta.get("l_mtc_rel")
            object.__setattr__(self, "label", f"{float(rel):.2f}" if rel is not None else Path(where).stem)

    @property
    def t(self) -> np.ndarray:
        return self.recording.t

    @property
    def force(self) -> np.ndarray:
        return self.recording.force


# ----------------------------------------------------------------------------------------------
# switching times and electro-mechanical delays


@dataclass(frozen=True)
class SwitchingTimes:
    """Switching times and delays of one isometric recording (§4.2.2, §4.3.1).

    Attributes:
        t_on, t_off: switch-on and switch-off times t*_start, t*_end [s].
        emd_on, emd_off: EMD_CC and EMD_EC: time until the force has changed by ``threshold``
            [s].
        threshold: the force change defining the EMD, F_max/100 [N].
    """

    t_on: float
    t_off: float
    emd_on: float
    emd_off: float
    threshold: float


def _curvature(t: np.ndarray, f: np.ndarray) -> np.ndarray:
    return np.gradient(np.gradient(f, t), t)


CURVATURE_NOISE_Z = 3.0
"""A curvature counts as zero within this many standard deviations of the curvature's noise."""

CURVATURE_FLOOR = 1e-3
"""...and at least within this fraction of the transition's largest |d²F/dt²|: the floor for
noise-free data, whose plateau is not exactly flat. Any floor in [1e-4, 1e-3] gives the same
switch-off times to one sample, within two of the true ones, on noise-free Model 5b data at
1.00-1.10 l_ref (tested); the former 1e-2 put
them 12-30 ms late from 1.00 l_ref on, 1e-6 lets the plateau's own drift count as the switch."""


def switching_times(
    t, force, *, f_max: float, smooth: float | None = None, curvature_tol: float | None = None
) -> SwitchingTimes:
    """Switch-on/off times and EMDs of an isometric force recording by the curvature method.

    Args:
        t, force: the recording (s, N); one stimulation pulse.
        f_max: F_max [N]; the EMD threshold is F_max/100.
        smooth: Savitzky-Golay window [s] applied before differentiating (None: raw data).
        curvature_tol: a curvature counts as zero below this fraction of the transition's
            largest |d²F/dt²|. None (default): below :data:`CURVATURE_NOISE_Z` standard
            deviations of the curvature's noise, estimated (median absolute deviation) on the
            resting samples before the force starts to rise, and at least
            :data:`CURVATURE_FLOOR` of the transition's largest |d²F/dt²|.

    Raises:
        ValueError: if the force never rises (or never falls back) by F_max/100.
    """
    t = np.asarray(t, dtype=float)
    f = np.asarray(force, dtype=float)
    if f.shape != t.shape:
        raise ValueError(f"t and force must have the same length, got {t.size} and {f.size}")
    if t.size < MIN_SAMPLES:
        raise ValueError(f"the recording has {t.size} samples: too few, expected at least {MIN_SAMPLES}")
    if not (np.isfinite(f_max) and f_max > 0):
        raise ValueError(f"f_max = {f_max!r} is invalid: expected a positive force in N")
    if smooth is not None:
        from scipy.signal import savgol_filter

        dt = float(np.median(np.diff(t)))
        window = max(5, int(round(smooth / dt)) | 1)
        f = savgol_filter(f, window, 3)
    thr = f_max / 100.0
    c = _curvature(t, f)
    base = f[0]
    rise = np.flatnonzero(f > base + thr)
    if rise.size == 0:
        raise ValueError(f"the force never rises by F_max/100 = {thr:g} N above its start {base:.4g} N")
    i1 = int(rise[0])
    scale_on = np.max(np.abs(c[: i1 + 1]))

    def zero_band(scale: float) -> float:
        if curvature_tol is not None:
            return curvature_tol * scale
        return max(CURVATURE_NOISE_Z * noise, CURVATURE_FLOOR * scale)

    # the curvature's noise on the resting samples (well before the force moves)
    quiet = np.flatnonzero(np.abs(f - base) > 0.1 * thr)
    n_quiet = max(3, (int(quiet[0]) if quiet.size else i1) - 5)
    rest = c[:n_quiet]
    noise = 1.4826 * float(np.median(np.abs(rest - np.median(rest))))
    flat = np.flatnonzero(c[:i1] <= zero_band(scale_on))
    j_on = int(flat[-1]) if flat.size else 0
    after = np.flatnonzero(f[j_on:] >= f[j_on] + thr)
    emd_on = float(t[j_on + after[0]] - t[j_on])
    i_peak = i1 + int(np.argmax(f[i1:]))
    fall = np.flatnonzero(f[i_peak:] < f[i_peak] - thr)
    if fall.size == 0:
        raise ValueError(f"the force never falls by F_max/100 = {thr:g} N from its peak {f[i_peak]:.4g} N")
    i2 = i_peak + int(fall[0])
    # the decline's curvature scale: from the peak to where the force has relaxed halfway
    half = np.flatnonzero(f[i_peak:] < 0.5 * (f[i_peak] + base))
    i_half = i_peak + int(half[0]) if half.size else t.size - 1
    scale_off = np.max(np.abs(c[i_peak : max(i_half, i2) + 1]))
    level = np.flatnonzero(c[:i2] >= -zero_band(scale_off))
    j_off = int(level[-1]) if level.size else i_peak
    after = np.flatnonzero(f[j_off:] <= f[j_off] - thr)
    emd_off = float(t[j_off + after[0]] - t[j_off])
    return SwitchingTimes(float(t[j_on]), float(t[j_off]), emd_on, emd_off, thr)


def experiment_from_recording(
    recording: Recording,
    *,
    stimulation: str | Stimulation = "curvature",
    f_max: float = 30.0,
    smooth: float | None = None,
    label: str = "",
) -> Experiment:
    """An isometric :class:`Experiment` from a recording and its metadata (``l_mtc`` [m] or
    ``l_mtc_rel``), or, for a recording of mode ``prescribed``, one in which the MTC follows its
    l_mtc_m column (:class:`~hillmj.protocols.Prescribed`).

    ``stimulation``: ``"curvature"`` (a pulse between the curvature-method switching times),
    ``"truth"`` (the generating stimulation of a synthetic recording's sidecar), ``"nominal"``
    (σ = 1 on [0.1, 1.1) s, the thesis' stated times) or a :class:`~hillmj.Stimulation`.
    """
    meta = recording.meta
    if recording.mode not in ("isometric", "prescribed"):
        raise RecordingError(
            f"{recording.source or 'recording'}: an isometric or prescribed experiment is needed, got {recording.mode}"
        )
    prescribed = recording.mode == "prescribed"
    if prescribed and recording.l_mtc is None:
        raise RecordingError(f"{recording.source or 'recording'}: a prescribed experiment needs the l_mtc_m column")
    length = {"l_mtc": float(meta["l_mtc"])} if "l_mtc" in meta else {}
    if not length and not prescribed:
        if "l_mtc_rel" not in meta:
            raise RecordingError(f"{recording.source or 'recording'}: its MTC length is unknown (give l_mtc_rel)")
        length = {"l_mtc_rel": float(meta["l_mtc_rel"])}
    if isinstance(stimulation, Stimulation):
        stim = stimulation
    elif stimulation == "curvature":
        st = switching_times(recording.t, recording.force, f_max=f_max, smooth=smooth)
        stim = Stimulation.pulse(st.t_on, st.t_off)
    elif stimulation == "truth":
        if "stimulation" not in recording.truth:
            raise RecordingError(f"{recording.source or 'recording'} has no generating stimulation (no truth sidecar)")
        stim = stimulation_from_truth(recording.truth)
    elif stimulation == "nominal":
        stim = Stimulation.pulse(0.1, 1.1)
    else:
        raise ValueError(
            f"stimulation = {stimulation!r} is invalid: expected 'curvature', 'truth', 'nominal' or a Stimulation"
        )
    span = (min(0.0, float(recording.t[0])), float(recording.t[-1]))
    if prescribed:
        return Experiment(recording, Prescribed(recording.t, recording.l_mtc, stimulation=stim, t_span=span), label)
    return Experiment(recording, Isometric(**length, stimulation=stim, t_span=span), label)


# ----------------------------------------------------------------------------------------------
# least squares

_HARD_LIMITS: Mapping[str, tuple[float, float]] = MappingProxyType(
    {
        "f_e": (1.0 + 1e-6, np.inf),
        "r_se": (0.0, 1.0),
        "beta": (1e-6, 1.0),
        "q0": (1e-6, 0.5),
        # the pole ℓ_ρ·l_CE,opt of ρ(l_rel) must stay beyond the CE lengths of the experiments
        # (l_CE reaches ≈ 1.3 l_CE,opt at 1.10 l_ref)
        "l_rho": (1.5, np.inf),
        "d_se": (0.0, np.inf),
    }
)


def default_bounds(muscle: Muscle, names: Sequence[str]) -> dict[str, tuple[float, float]]:
    """[λ0/5, 5λ0] per parameter, cut to the parameter's valid range (e.g. F_e > 1, β <= 1,
    ℓ_ρ >= 1.5 so that Hatze's pole stays beyond the CE lengths)."""
    out = {}
    for n in names:
        v = muscle.get(n)
        lo, hi = v / 5.0, v * 5.0
        hard = _HARD_LIMITS.get(n, (0.0, np.inf))
        out[n] = (max(lo, hard[0]), min(hi, hard[1]))
    return out


def _check_bounds(muscle: Muscle, names, bounds) -> tuple[np.ndarray, np.ndarray]:
    given = dict(bounds or {})
    unknown = sorted(set(given) - set(names))
    if unknown:
        raise ValueError(f"bounds given for {unknown}, which are not fitted (fitted: {', '.join(names)})")
    full = default_bounds(muscle, names)
    full.update(given)
    lo = np.empty(len(names))
    hi = np.empty(len(names))
    for i, n in enumerate(names):
        a, b = (float(x) for x in full[n])
        v = muscle.get(n)
        if not a < b:
            raise ValueError(f"bounds of {n!r} are invalid: expected lower < upper, got [{a!r}, {b!r}]")
        if not a <= v <= b:
            raise ValueError(f"bounds [{a!r}, {b!r}] of {n!r} exclude its start value {v!r}")
        lo[i], hi[i] = a, b
    return lo, hi


@dataclass(frozen=True, eq=False)
class FitResult:
    """Outcome of a least-squares fit (Eq 4.8).

    Attributes:
        names: fitted parameters.
        start, estimate: their values before and after [parameter units].
        lower, upper: bounds.
        standard_errors: from Cov = s²(JᵀJ)⁻¹ at the optimum (NaN where JᵀJ is singular).
        correlation: correlation matrix of the estimates.
        residual_norms: recording label -> ‖F - F̄‖₂ at the optimum [N] (Table 4.1 entries).
        start_residual_norms: the same at the start values.
        rms: root-mean-square residual over all samples [N].
        condition: condition number of the scaled Jacobian.
        muscle: the fitted muscle.
        success, message, n_evaluations: optimiser report.
    """

    names: tuple[str, ...]
    start: np.ndarray
    estimate: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    standard_errors: np.ndarray
    correlation: np.ndarray
    residual_norms: Mapping[str, float]
    start_residual_norms: Mapping[str, float]
    rms: float
    condition: float
    muscle: Muscle
    success: bool
    message: str
    n_evaluations: int
    active_bounds: tuple[str, ...] = field(default=())

    @property
    def total_residual(self) -> float:
        """Σ over recordings of ‖F - F̄‖₂ (the Σ row of Table 4.1) [N]."""
        return float(sum(self.residual_norms.values()))

    @property
    def relative_standard_errors(self) -> np.ndarray:
        return self.standard_errors / np.abs(self.estimate)

    def as_columns(self) -> dict:
        return {
            "parameter": list(self.names),
            "start": self.start,
            "estimate": self.estimate,
            "standard_error": self.standard_errors,
            "relative_standard_error": self.relative_standard_errors,
            "lower": self.lower,
            "upper": self.upper,
        }


def _model_on(muscle: Muscle, rec: Experiment, names, rtol) -> tuple[np.ndarray, np.ndarray]:
    res = forward_sensitivities(muscle, rec.protocol, names, t_eval=rec.t, rtol=rtol)
    return res.values["F_MTC"], res.sensitivity("F_MTC")


def residual_norms(muscle: Muscle, recordings: Sequence[Experiment], *, rtol: float = 1e-8) -> dict[str, float]:
    """‖F(t_k) - F̄_k‖₂ per recording for a muscle as it is (Models 1-3 of Table 4.1) [N]."""
    _check_recordings(recordings)
    out = {}
    for rec in recordings:
        f = simulate(muscle, rec.protocol, t_eval=rec.t, rtol=rtol).F_MTC
        out[rec.label] = float(np.linalg.norm(f - rec.force))
    return out


def _check_recordings(recordings) -> None:
    if not recordings:
        raise ValueError("no recordings given: a fit needs at least one")
    labels = [r.label for r in recordings]
    if len(set(labels)) != len(labels):
        raise ValueError(f"recording labels must be unique, got {labels}")


def fit_parameters(
    muscle: Muscle,
    recordings: Sequence[Experiment],
    parameters: str | Sequence[str],
    *,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    rtol: float = 1e-8,
    max_nfev: int = 100,
    ftol: float = 1e-10,
    xtol: float = 1e-10,
    progress: Callable[[int, float], None] | None = None,
) -> FitResult:
    """Least-squares estimate of ``parameters`` from force recordings (Eq 4.8).

    Args:
        muscle: the model with the start values Λ_start.
        recordings: the experiments and their forces (:class:`Experiment`).
        parameters: the subset to fit (names or groups; e.g. :data:`LAMBDA_DH`).
        bounds: name -> (lower, upper); default :func:`default_bounds`. A bound that excludes
            the start value is an error.
        rtol: integrator tolerance of the model runs.
        max_nfev, ftol, xtol: ``least_squares`` settings.
        progress: called as ``progress(evaluation, cost)`` after each model evaluation.

    Raises:
        ValueError: for unknown or repeated names, an empty subset, bad bounds, duplicate
            recording labels or no recordings.
    """
    from scipy.optimize import least_squares

    _check_recordings(recordings)
    names = resolve_parameters(muscle, parameters)
    if any(n in ("q_init", "l_ce_init") for n in names):
        raise ValueError("initial conditions cannot be fitted: the recordings start from equilibrium")
    lo, hi = _check_bounds(muscle, names, bounds)
    x0 = np.array([muscle.get(n) for n in names])
    scale = np.abs(x0)
    cache: dict = {}
    count = [0]

    def evaluate(z):
        key = z.tobytes()
        if key not in cache:
            rs, js = [], []
            try:
                m = muscle.from_array(z * scale, names)
                for rec in recordings:
                    f, s = _model_on(m, rec, names, rtol)
                    rs.append(f - rec.force)
                    js.append(s * scale[None, :])
            except (SimulationError, ValueError, FloatingPointError):
                # a trial point where the model fails (e.g. l_CE beyond Hatze's pole): a residual
                # so large that the trust region shrinks back
                rs = [np.full(rec.t.size, 1e6) for rec in recordings]
                js = [np.zeros((rec.t.size, len(names))) for rec in recordings]
            cache.clear()
            cache[key] = (np.concatenate(rs), np.vstack(js), [float(np.linalg.norm(r)) for r in rs])
            count[0] += 1
            if progress is not None:
                progress(count[0], 0.5 * float(cache[key][0] @ cache[key][0]))
        return cache[key]

    start_norms = dict(zip((r.label for r in recordings), evaluate(np.ones(len(names)))[2]))
    sol = least_squares(
        lambda z: evaluate(z)[0],
        np.ones(len(names)),
        jac=lambda z: evaluate(z)[1],
        bounds=(lo / scale, hi / scale),
        method="trf",
        x_scale=1.0,
        max_nfev=max_nfev,
        ftol=ftol,
        xtol=xtol,
    )
    r, j, norms = evaluate(sol.x)
    m_dof = r.size - len(names)
    s2 = float(r @ r) / max(m_dof, 1)
    _, sv, vt = np.linalg.svd(j, full_matrices=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else np.inf
    keep = sv > sv[0] * 1e-12
    cov = (vt[keep].T / sv[keep] ** 2) @ vt[keep] * s2 * np.outer(scale, scale)
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    # a parameter with a share in an unresolvable direction has no finite standard error
    se[np.any(np.abs(vt[~keep]) > 1e-6, axis=0)] = np.inf
    with np.errstate(divide="ignore", invalid="ignore"):
        corr = cov / np.outer(se, se)
    estimate = sol.x * scale
    active = tuple(n for n, a in zip(names, sol.active_mask) if a != 0)
    return FitResult(
        names=names,
        start=x0,
        estimate=estimate,
        lower=lo,
        upper=hi,
        standard_errors=se,
        correlation=corr,
        residual_norms=MappingProxyType(dict(zip((rec.label for rec in recordings), norms))),
        start_residual_norms=MappingProxyType(start_norms),
        rms=float(np.sqrt(np.mean(r**2))),
        condition=cond,
        muscle=muscle.from_array(estimate, names),
        success=bool(sol.success),
        message=str(sol.message),
        n_evaluations=count[0],
        active_bounds=active,
    )


# ----------------------------------------------------------------------------------------------
# twin experiment (MODEL.md §5: a synthetic substitute for the unpublished piglet data)

TWIN_T_END = MappingProxyType(
    {0.85: 1.054, 0.88: 1.08, 0.91: 1.08, 0.94: 1.08, 0.97: 1.1, 1.00: 1.1, 1.03: 1.108, 1.06: 1.108, 1.08: 1.108,
     1.10: 1.1}
)  # fmt: skip
"""Switch-off times of the synthetic recordings: the thesis' t*_end from the curvature method
(§4.3.1: 1.054 s at 0.85, -20 ms at 0.88-0.94, up to +8 ms at 1.03-1.08)."""


TWIN_OFFSETS = MappingProxyType({1.03: -2.0, 1.06: 2.0})
"""Passive offsets of the artefact recordings [N] (as the bundled set, MODEL.md §5)."""


def twin_recordings(
    truth: Muscle | None = None,
    lengths: Sequence[float] = ISOMETRIC_LENGTHS,
    *,
    noise: float = 0.05,
    rate: float = 500.0,
    seed: int | None = 0,
    t_end: Mapping[float, float] = TWIN_T_END,
    t_span: tuple[float, float] = (0.0, 1.6),
    artefacts: bool = False,
) -> list[Experiment]:
    """Synthetic isometric recordings of ``truth`` (default Model 5b) by :func:`hillmj.targets.synthesize`.

    The stimulation runs from 0.1 s to ``t_end[length]`` (default :data:`TWIN_T_END`); the
    experiments carry those true switching times. With ``artefacts`` the data get what the
    model cannot produce (MODEL.md §5): a fatigue-like decline of the active force by 3 %/s
    from 0.5 s to switch-off, and the passive offsets :data:`TWIN_OFFSETS`.
    """
    m = load_muscle("piglet_soleus", activation="model5b") if truth is None else truth
    if not (np.isfinite(noise) and noise >= 0):
        raise ValueError(f"noise = {noise!r} is invalid: expected a standard deviation >= 0 in N")
    rng = np.random.default_rng(seed)
    out = []
    for rel in lengths:
        key = round(float(rel), 2)
        protocol = Isometric(
            l_mtc_rel=float(rel), stimulation=Stimulation.pulse(0.1, t_end.get(key, 1.1)), t_span=t_span
        )
        art = Artefacts(decline_per_s=0.03, passive_offset=TWIN_OFFSETS.get(key, 0.0)) if artefacts else Artefacts()
        rec = synthesize(m, protocol, rng, sample_rate=rate, force_noise=noise, artefacts=art)
        out.append(Experiment(rec, protocol, f"{rel:.2f}"))
    return out


def bundled_experiments(family: str = "clean") -> list[Experiment]:
    """The shipped Model 5b recordings (``hillmj/data/recordings``, 500 Hz, 0.05 N noise) of the
    ten isometric lengths, ``"clean"`` or with ``"artefact"``s, with their true stimulation."""
    from ..recordings import bundled_recordings, read_recording

    if family not in ("clean", "artefact"):
        raise ValueError(f"no bundled recordings of family {family!r}: expected 'clean' or 'artefact'")
    return [experiment_from_recording(read_recording(p), stimulation="truth") for p in bundled_recordings(family)]


@dataclass(frozen=True, eq=False)
class TwinExperiment:
    """Refits of the thesis' Models 1-5b to synthetic recordings of a known muscle.

    Attributes:
        truth: the muscle that generated the data.
        recordings: the synthetic experiments.
        residuals: model name -> recording label -> ‖F - F̄‖₂ [N] (the Table 4.1 analogue).
        fits: model name -> :class:`FitResult` for the fitted models (4, 5a, 5b, and
            ``"recovery"``: Λ_D,H plus R_SE and ν_des from perturbed starts).
    """

    truth: Muscle
    recordings: tuple[Experiment, ...]
    residuals: Mapping[str, Mapping[str, float]]
    fits: Mapping[str, FitResult]

    def table_4_1(self) -> dict:
        """CSV columns of the Table 4.1 analogue (rows: recordings, then the sum)."""
        labels = [r.label for r in self.recordings]
        cols: dict = {"l_mtc_rel": labels + ["sum"]}
        for model, res in self.residuals.items():
            vals = [res[lab] for lab in labels]
            cols[model] = np.array(vals + [sum(vals)])
        return cols

    def recovery(self, fit: str = "recovery") -> dict:
        """CSV columns: truth, estimate, relative error and relative standard error per parameter."""
        r = self.fits[fit]
        true = np.array([self.truth.get(n) for n in r.names])
        return {
            "parameter": list(r.names),
            "truth": true,
            "start": r.start,
            "estimate": r.estimate,
            "relative_error": (r.estimate - true) / true,
            "relative_standard_error": r.relative_standard_errors,
        }


RECOVERY_NAMES = LAMBDA_DH + ("r_se", "nu_des")
"""Parameters of the recovery fit: Λ_D,H plus the two static parameters the sensitivity
analysis predicts to be poorly identified from isometric contractions (with S_e)."""


def twin_experiment(
    recordings: Sequence[Experiment] | None = None,
    *,
    truth: Muscle | None = None,
    models: Sequence[str] = ("model1", "model2", "model3", "model4", "model5a", "model5b"),
    recovery: bool = True,
    rtol: float = 1e-8,
    max_nfev: int = 60,
    progress: Callable[[str], None] | None = None,
) -> TwinExperiment:
    """Evaluate Models 1-3 and refit Models 4, 5a, 5b (Eq 4.6 subsets) to the recordings
    (default: the bundled clean Model 5b set, :func:`bundled_experiments`).

    Models 4 and 5b start from Λ_start (Hatze), 5a from Model 3 (Zajac, β = 0.5), as in the
    thesis; the recovery fit frees Λ_D,H plus R_SE and ν_des, started 30 % off the truth.
    """
    m_true = load_muscle("piglet_soleus", activation="model5b") if truth is None else truth
    recs = tuple(bundled_experiments("clean") if recordings is None else recordings)
    plan = {
        "model4": ("start", LAMBDA_H),
        "model5a": ("model3", LAMBDA_DZ),
        "model5b": ("start", LAMBDA_DH),
    }
    residuals: dict = {}
    fits: dict = {}
    for name in models:
        if progress is not None:
            progress(name)
        if name in plan:
            start, subset = plan[name]
            fit = fit_parameters(
                load_muscle("piglet_soleus", activation=start), recs, subset, rtol=rtol, max_nfev=max_nfev
            )
            fits[name] = fit
            residuals[name] = dict(fit.residual_norms)
        else:
            residuals[name] = residual_norms(load_muscle("piglet_soleus", activation=name), recs, rtol=rtol)
    if recovery:
        if progress is not None:
            progress("recovery")
        start = m_true.with_parameters(**{n: m_true.get(n) * (1.3 if n in ("r_se", "nu_des", "s_e") else 1.15)
                                          for n in RECOVERY_NAMES})  # fmt: skip
        fits["recovery"] = fit_parameters(start, recs, RECOVERY_NAMES, rtol=rtol, max_nfev=max_nfev)
    return TwinExperiment(
        m_true,
        recs,
        MappingProxyType({k: MappingProxyType(v) for k, v in residuals.items()}),
        MappingProxyType(fits),
    )
