"""Chapter 4: switching times and delays from force recordings, and least-squares parameter estimation.

Switching times (§4.2.2, the curvature method). A step of the stimulation makes a step of
d²F_MTC/dt². The switch-on is the last sample before the force has risen by F_max/100 at which
the curvature was not positive, the switch-off the last sample before the force has fallen by
F_max/100 at which it was not negative; the electro-mechanical delay (EMD, §4.3.1) is the time
from there until the force has changed by F_max/100. Derivatives are central differences on
the sample grid (MATLAB's ``gradient``). Two practical choices the thesis leaves open: a
curvature counts as "not positive/negative" below ``curvature_tol`` times the largest |d²F/dt²|
of the transition (the model's force plateau is not exactly flat), and noisy recordings are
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
from dataclasses import dataclass, field, replace
from types import MappingProxyType

import numpy as np

from ..params import PARAMETER_GROUPS, Muscle
from ..presets import load_muscle
from ..protocols import ISOMETRIC_LENGTHS, Isometric, Protocol
from ..simulate import simulate
from ..stimulation import Stimulation
from .local import forward_sensitivities, resolve_parameters

__all__ = [
    "MIN_SAMPLES",
    "Recording",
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
class Recording:
    """A force-time recording of one experiment.

    Attributes:
        t: sample times [s], strictly increasing.
        force: measured F_MTC [N].
        protocol: the experiment (length, stimulation with the switching times to use).
        label: a name (e.g. the relative length).
    """

    t: np.ndarray
    force: np.ndarray
    protocol: Protocol
    label: str = ""

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        f = np.asarray(self.force, dtype=float)
        if t.ndim != 1 or f.shape != t.shape:
            raise ValueError(
                f"recording {self.label!r}: t and force must be 1-D of equal length, got {t.shape}, {f.shape}"
            )
        if t.size < MIN_SAMPLES:
            raise ValueError(f"recording {self.label!r} has {t.size} samples: too few, expected at least {MIN_SAMPLES}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(f))):
            raise ValueError(f"recording {self.label!r} contains NaN or infinite values")
        if np.any(np.diff(t) <= 0):
            i = int(np.flatnonzero(np.diff(t) <= 0)[0])
            raise ValueError(
                f"recording {self.label!r}: times must increase, t[{i}] = {t[i]!r} >= t[{i + 1}] = {t[i + 1]!r}"
            )
        t0, t1 = self.protocol.t_span
        if t[0] < t0 or t[-1] > t1:
            raise ValueError(
                f"recording {self.label!r} spans [{t[0]:g}, {t[-1]:g}] s, outside its protocol's window [{t0:g}, {t1:g}] s"
            )
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "force", f)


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


def switching_times(
    t, force, *, f_max: float, smooth: float | None = None, curvature_tol: float = 0.01
) -> SwitchingTimes:
    """Switch-on/off times and EMDs of an isometric force recording by the curvature method.

    Args:
        t, force: the recording (s, N); one stimulation pulse.
        f_max: F_max [N]; the EMD threshold is F_max/100.
        smooth: Savitzky-Golay window [s] applied before differentiating (None: raw data).
        curvature_tol: a curvature counts as zero below this fraction of the transition's
            largest |d²F/dt²|.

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
    flat = np.flatnonzero(c[:i1] <= curvature_tol * scale_on)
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
    level = np.flatnonzero(c[:i2] >= -curvature_tol * scale_off)
    j_off = int(level[-1]) if level.size else i_peak
    after = np.flatnonzero(f[j_off:] <= f[j_off] - thr)
    emd_off = float(t[j_off + after[0]] - t[j_off])
    return SwitchingTimes(float(t[j_on]), float(t[j_off]), emd_on, emd_off, thr)


def isometric_recording(
    t, force, l_mtc_rel: float, *, f_max: float, label: str = "", t_span=None, **switching
) -> Recording:
    """A :class:`Recording` of an isometric pulse whose stimulation comes from its switching times."""
    st = switching_times(t, force, f_max=f_max, **switching)
    t = np.asarray(t, dtype=float)
    span = (float(t[0]), float(t[-1])) if t_span is None else t_span
    protocol = Isometric(l_mtc_rel=l_mtc_rel, stimulation=Stimulation.pulse(st.t_on, st.t_off), t_span=span)
    return Recording(t, force, protocol, label or f"{l_mtc_rel:g}")


# ----------------------------------------------------------------------------------------------
# least squares

_HARD_LIMITS: Mapping[str, tuple[float, float]] = MappingProxyType(
    {
        "f_e": (1.0 + 1e-6, np.inf),
        "r_se": (0.0, 1.0),
        "beta": (1e-6, 1.0),
        "q0": (1e-6, 0.5),
        "l_rho": (1.0 + 1e-6, np.inf),
        "d_se": (0.0, np.inf),
    }
)


def default_bounds(muscle: Muscle, names: Sequence[str]) -> dict[str, tuple[float, float]]:
    """[λ0/5, 5λ0] per parameter, cut to the parameter's valid range (e.g. F_e > 1, β <= 1)."""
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


def _model_on(muscle: Muscle, rec: Recording, names, rtol) -> tuple[np.ndarray, np.ndarray]:
    res = forward_sensitivities(muscle, rec.protocol, names, t_eval=rec.t, rtol=rtol)
    return res.values["F_MTC"], res.sensitivity("F_MTC")


def residual_norms(muscle: Muscle, recordings: Sequence[Recording], *, rtol: float = 1e-8) -> dict[str, float]:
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
    recordings: Sequence[Recording],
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
        recordings: the experiments and their forces.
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
            m = muscle.from_array(z * scale, names)
            rs, js = [], []
            for rec in recordings:
                f, s = _model_on(m, rec, names, rtol)
                rs.append(f - rec.force)
                js.append(s * scale[None, :])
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
) -> list[Recording]:
    """Synthetic isometric recordings of ``truth`` (default Model 5b) with Gaussian noise [N].

    The stimulation runs from 0.1 s to ``t_end[length]`` (default :data:`TWIN_T_END`); the
    returned recordings carry those true switching times in their protocols. With
    ``artefacts`` the data get what the model cannot produce (MODEL.md §5): a fatigue-like
    decline of the active force by 3 %/s from 0.5 s to switch-off, and passive offsets of
    +2 N at 1.03 l_ref and -2 N at 1.06 l_ref.
    """
    m = load_muscle("piglet_soleus", activation="model5b") if truth is None else truth
    if not (np.isfinite(noise) and noise >= 0):
        raise ValueError(f"noise = {noise!r} is invalid: expected a standard deviation >= 0 in N")
    rng = np.random.default_rng(seed)
    t = np.arange(t_span[0], t_span[1] + 0.5 / rate, 1.0 / rate)
    t = t[t <= t_span[1] + 1e-12]
    out = []
    for rel in lengths:
        stop = t_end.get(round(float(rel), 2), 1.1)
        protocol = Isometric(l_mtc_rel=float(rel), stimulation=Stimulation.pulse(0.1, stop), t_span=t_span)
        f = simulate(m, protocol, t_eval=t, rtol=1e-10).F_MTC
        if artefacts:
            fatigue = 1.0 - 0.03 * np.clip(t - 0.5, 0.0, stop - 0.5)
            f = f[0] + (f - f[0]) * fatigue + {1.03: 2.0, 1.06: -2.0}.get(round(float(rel), 2), 0.0)
        out.append(Recording(t, f + noise * rng.standard_normal(t.size), protocol, f"{rel:.2f}"))
    return out


@dataclass(frozen=True, eq=False)
class TwinExperiment:
    """Refits of the thesis' Models 1-5b to synthetic recordings of a known muscle.

    Attributes:
        truth: the muscle that generated the data.
        recordings: the synthetic recordings.
        residuals: model name -> recording label -> ‖F - F̄‖₂ [N] (the Table 4.1 analogue).
        fits: model name -> :class:`FitResult` for the fitted models (4, 5a, 5b, and
            ``"recovery"``: Λ_D,H plus R_SE and ν_des from perturbed starts).
    """

    truth: Muscle
    recordings: tuple[Recording, ...]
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
    recordings: Sequence[Recording] | None = None,
    *,
    truth: Muscle | None = None,
    models: Sequence[str] = ("model1", "model2", "model3", "model4", "model5a", "model5b"),
    recovery: bool = True,
    rtol: float = 1e-8,
    max_nfev: int = 60,
    progress: Callable[[str], None] | None = None,
) -> TwinExperiment:
    """Evaluate Models 1-3 and refit Models 4, 5a, 5b (Eq 4.6 subsets) to the recordings.

    Models 4 and 5b start from Λ_start (Hatze), 5a from Model 3 (Zajac, β = 0.5), as in the
    thesis; the recovery fit frees Λ_D,H plus R_SE and ν_des, started 30 % off the truth.
    """
    m_true = load_muscle("piglet_soleus", activation="model5b") if truth is None else truth
    recs = tuple(twin_recordings(m_true) if recordings is None else recordings)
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


def with_stimulation(recording: Recording, stimulation: Stimulation) -> Recording:
    """The recording with another stimulation in its protocol (e.g. the nominal σ̄)."""
    return replace(recording, protocol=replace(recording.protocol, stimulation=stimulation))
