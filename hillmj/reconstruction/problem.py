"""The reconstruction problem every method shares: inputs checked once, one objective, one result.

A :class:`hillmj.recordings.Recording` holds the measured output on its time grid: the MTC
force F_MTC of an isometric contraction (thesis Ch 7, 9.2.1) or the MTC length l_MTC of a
concentric lift (Ch 9.2.2), optionally with the true σ for scoring. The experiment (MTC
length, mass) is a core protocol object, :class:`~hillmj.protocols.Isometric` or
:class:`~hillmj.protocols.Concentric`; its stimulation is what is reconstructed and is ignored.

Every method returns a :class:`ReconstructionResult` evaluated the same way: σ is replayed on
a forward model (the *engine*: by default the reference model,
:class:`~hillmj.reconstruction.engines.ReferenceForwardModel`, with σ interpolated linearly
between samples) and the objective of Eq 7.18,

    J = ½∫((y - ȳ)/y_scale)² dt + α/2∫σ² dt

(the tracking term by the trapezoidal rule over the recording's samples, the regularisation over
the internal grid), is computed from that replay, so that the methods' numbers are comparable whatever each one
optimises internally. y_scale is 1 N for forces and 0.1 mm for lengths (a length transducer's
resolution; with 1 mm, α = 0.1 leaves length errors of 0.1 mm).

The grid σ is optimised on is not the sampling grid: :func:`internal_grid` splits every
sampling interval into equal steps of at most :data:`MAX_INTERNAL_STEP`, so a 100 Hz recording is
optimised at 500 Hz and tracked at its samples (``Prepared.tracking_weights``: the samples'
trapezoidal weights at the nodes that hold them, 0 between), and a 1-10 kHz recording is
optimised on its own grid (its cost is linear in the samples). ``Prepared.t`` / ``target`` are on
that grid (the target interpolated linearly where there is no sample, with weight 0); a result is
reported at the samples.

A method validates its inputs with :func:`prepare` and assembles its result with
:func:`finish`; the methods are in :mod:`hillmj.reconstruction.methods`.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from ..control.ocp import OptimizerStatus, trapezoid_weights
from ..equilibrium import NoEquilibriumError
from ..params import Muscle
from ..protocols import Isometric
from ..recordings import (
    NoiseEstimate,
    Recording,
    RecordingError,
    estimate_noise,
    stimulation_from_truth,
    white_noise_sd,
)
from ..simulate import simulate
from ..stimulation import Stimulation
from .engines import ForwardModel, ReferenceForwardModel
from .errors import InvalidRegularisationError, RecordingTooShortError, TargetOutOfReachError, TargetOutOfReachWarning
from .muscle_ocp import CONCENTRIC, MODE_NAMES, OUTPUT_NAMES, MuscleSystem, default_output_scale, experiment_mode
from .uncertainty import SigmaBand

__all__ = [
    "ObjectiveTerms",
    "AchievableRange",
    "ReconstructionResult",
    "Prepared",
    "prepare",
    "finish",
    "settling_time",
    "achievable_range",
    "estimate_noise_std",
    "evaluate_stimulation",
    "evaluate_truth",
    "objective_terms",
    "internal_grid",
    "noise_of",
    "MAX_INTERNAL_STEP",
    "STATUS_MEANINGS",
]

MAX_INTERNAL_STEP = 2e-3
"""Largest step [s] of the grid σ is optimised on: the rate (500 Hz) every reconstruction was
validated at on the bundled recordings; the activation (τ = 25 ms, 1/m ≈ 70-100 ms) and the
electro-mechanical delay (10-50 ms) need at least 200 Hz."""

OUT_OF_REACH_LIMIT = 0.9
"""Share of a recording beyond the achievable band from which it is rejected rather than
followed: a recording that far out does not come from this experiment (wrong length, mass or
muscle)."""

OUTPUT_COLUMNS = {"force_N": "F_MTC [N]", "l_mtc_m": "l_MTC [m]"}

STATUS_MEANINGS = {
    "converged": "the method's stopping test was met",
    "completed": "the policy ran to the end of the recording (RL has no stopping test)",
    "max_iterations": "stopped at the iteration limit before its stopping test was met",
    "line_search_failed": "no step along the search direction lowered J",
    "stalled": "ASM's space-mapping iteration stopped improving the fine model's fit",
    "failed": "the method raised an error (the message says which); no σ",
    "unsupported": "the method does not handle this experiment (e.g. direct collocation on a lift, rl on a prescribed length); no σ",
}
"""The status words of report.md and summary.json, with what each means: the one place they are
spelled (docs/control.md and the README quote them from here)."""


def evaluate_stimulation(
    forward: ForwardModel,
    t: np.ndarray,
    sigma: np.ndarray,
    target: np.ndarray,
    alpha: float,
    output_scale: float,
    tracking_weights: np.ndarray | None = None,
) -> tuple[np.ndarray, ObjectiveTerms]:
    """Replay σ on ``forward`` and compute the objective terms on the grid."""
    y = np.asarray(forward(sigma), dtype=float)
    return y, objective_terms(t, y, sigma, target, alpha, output_scale, tracking_weights)


def evaluate_truth(
    forward: ForwardModel,
    recording: Recording,
    target: np.ndarray,
    alpha: float,
    output_scale: float,
    prep: Prepared | None = None,
) -> tuple[np.ndarray | None, ObjectiveTerms | None]:
    """The recording's true σ replayed on ``forward`` and scored: the "model driven by σ̄"
    column of Table 7.1. (None, None) for a recording without a true σ.

    The truth's exact stimulation is replayed when the recording carries one (synthetic and
    bundled recordings do) and the forward model can take it (``replay``): the 500 Hz samples
    of a rectangular pulse, interpolated linearly as every reconstructed σ is, ramp each
    switch over one interval and put the replay 7× (isometric) to 47× (lift) the noise off the
    noise-free output. A recording with only a ``sigma`` column is replayed from its samples.

    With ``prep`` the forward model runs on its internal grid (``prep.t``; ``target`` is then
    ``prep.target``) and the output is returned at the recording's samples.
    """
    if recording.sigma is None:
        return None, None
    t, tw, pick = recording.t, None, slice(None)
    if prep is not None:
        t, tw, pick = prep.t, prep.tracking_weights, prep.samples
    truth = recording.truth or {}
    if "stimulation" not in truth or not hasattr(forward, "replay"):
        sigma = recording.sigma if prep is None else np.interp(t, recording.t, recording.sigma)
        y, terms = evaluate_stimulation(forward, t, sigma, target, alpha, output_scale, tw)
        return y[pick], terms
    stim = stimulation_from_truth(truth)
    y = np.asarray(forward.replay(stim), dtype=float)
    return y[pick], objective_terms(t, y, stim(t), target, alpha, output_scale, tw)


def objective_terms(
    t: np.ndarray,
    y: np.ndarray,
    sigma: np.ndarray,
    target: np.ndarray,
    alpha: float,
    output_scale: float,
    tracking_weights: np.ndarray | None = None,
) -> ObjectiveTerms:
    """J's terms (Eq 7.18) for an output ``y`` and σ samples on the grid ``t``, trapezoidal;
    the tracking term with ``tracking_weights`` where given (the recording's samples)."""
    w = trapezoid_weights(t)
    r = (y - target) / output_scale
    track = 0.5 * float(np.sum((w if tracking_weights is None else tracking_weights) * r * r))
    reg = 0.5 * alpha * float(np.sum(w * sigma * sigma))
    return ObjectiveTerms(tracking=track, regularisation=reg, total=track + reg, alpha=alpha, output_scale=output_scale)


# ------------------------------------------------------------------------------------------
# results


@dataclass(frozen=True)
class ObjectiveTerms:
    """J = tracking + regularisation (Eq 7.18), trapezoidal on the recording grid.

    Attributes:
        tracking: ½∫((y - ȳ)/y_scale)² dt.
        regularisation: α/2 ∫σ² dt.
        total: their sum.
        alpha: α.
        output_scale: y_scale (1 N for forces, 1e-4 m for lengths).
    """

    tracking: float
    regularisation: float
    total: float
    alpha: float
    output_scale: float


@dataclass(frozen=True, eq=False)
class AchievableRange:
    """The band of outputs σ ∈ [0, 1] can produce on the grid.

    Isometric: lower = F_MTC for σ ≡ 0 (passive), upper = F_MTC for σ ≡ 1. Concentric: lower =
    l_MTC for σ ≡ 1 (fastest lift), upper = l_MTC,0 (the mass stays on the table).

    Attributes:
        lower, upper: bounds on the grid.
        tolerance: how far outside counts as out of reach (noise allowance).
        fraction_outside: share of samples beyond the tolerance.
        max_excess: largest distance beyond the band.
    """

    lower: np.ndarray
    upper: np.ndarray
    tolerance: float
    fraction_outside: float
    max_excess: float

    @property
    def reachable(self) -> bool:
        return self.fraction_outside == 0.0


@dataclass(frozen=True, eq=False)
class ReconstructionResult:
    """A reconstructed stimulation, evaluated uniformly (see the module docstring).

    Attributes:
        method: "ocp", "direct", "asm", ... ; mode: "isometric" or "concentric".
        t: grid [s]; sigma: reconstructed σ.
        output_name: "force_N" or "l_mtc_m"; output: σ replayed on the engine; target: the
            recorded output.
        objective: :class:`ObjectiveTerms` of the replay.
        output_rmse: RMS of output - target (N or m).
        sigma_rmse: RMS of σ - true σ, when the recording has it.
        iterations: outer iterations of the method; n_model_evaluations: forward sweeps.
        wall_time_s: seconds spent in the method (without the uniform replay).
        status: "converged", "max_iterations", "failed", ...; converged: status == converged.
        message: why it stopped.
        log: per-iteration records (method-specific dataclasses with ``objective``).
        internal_objective: the objective the method itself minimised, on its own
            discretisation.
        engine: the replay engine's name.
        achievable: the reachable output band and how much of the target lies outside.
        noise_std: the noise SD of the target used (estimated or given; ``noise`` says which).
        details: method-specific read-only extras (co-state, coarse σ̂*, grid, ...).
        raw: the method's own result object.
        band: the 90 % band of σ (:class:`~hillmj.reconstruction.uncertainty.SigmaBand`) where
            the method computes one (ocp, ocp_tv, direct), else None.
        noise: the :class:`~hillmj.recordings.NoiseEstimate` behind ``noise_std``.
        grid_t, grid_sigma: the internal grid σ was optimised on and σ there (``t`` and
            ``sigma`` are at the recording's samples, which the grid contains).
    """

    method: str
    mode: str
    t: np.ndarray
    sigma: np.ndarray
    output_name: str
    output: np.ndarray
    target: np.ndarray
    objective: ObjectiveTerms
    output_rmse: float
    sigma_rmse: float | None
    iterations: int
    n_model_evaluations: int
    wall_time_s: float
    status: str
    message: str
    log: tuple
    internal_objective: float
    engine: str
    achievable: AchievableRange | None
    noise_std: float
    details: Mapping = field(default_factory=lambda: MappingProxyType({}))
    raw: object = None
    band: SigmaBand | None = None
    noise: NoiseEstimate | None = None
    grid_t: np.ndarray | None = None
    grid_sigma: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.grid_t is None:
            object.__setattr__(self, "grid_t", self.t)
            object.__setattr__(self, "grid_sigma", self.sigma)
        if not isinstance(self.details, MappingProxyType):
            object.__setattr__(self, "details", MappingProxyType(dict(self.details)))

    @property
    def converged(self) -> bool:
        return self.status == OptimizerStatus.CONVERGED.value

    def columns(self) -> dict[str, np.ndarray]:
        """CSV columns: ``time_s, sigma, <output>, <output>_recorded``, and with a band
        ``sigma_lo, sigma_hi`` (the band of σ's running mean) and ``sigma_identified`` (1 where
        the band is within ± its tolerance)."""
        cols = {
            "time_s": self.t,
            "sigma": self.sigma,
            self.output_name: self.output,
            f"{self.output_name}_recorded": self.target,
        }
        if self.band is not None:
            cols["sigma_lo"] = self.band.lower
            cols["sigma_hi"] = self.band.upper
            cols["sigma_identified"] = self.band.identified.astype(float)
        return cols

    def summary(self) -> dict:
        """A JSON-ready summary (objective terms, errors, work, status)."""
        return {
            "method": self.method,
            "mode": self.mode,
            "engine": self.engine,
            "objective": dataclasses.asdict(self.objective),
            "internal_objective": self.internal_objective,
            "output": self.output_name,
            "output_rmse": self.output_rmse,
            "sigma_rmse": self.sigma_rmse,
            "noise_std_estimate": self.noise_std,
            "noise_std_source": None if self.noise is None else self.noise.source,
            "noise_std_detail": None if self.noise is None else self.noise.detail,
            "noise_lag1": None if self.noise is None else _finite_or_none(self.noise.lag1),
            "noise_long_run_sd": None if self.noise is None else self.noise.long_run_sd,
            "internal_grid_nodes": int(self.grid_t.shape[0]),
            "iterations": self.iterations,
            "n_model_evaluations": self.n_model_evaluations,
            "wall_time_s": self.wall_time_s,
            "status": self.status,
            "status_meaning": STATUS_MEANINGS.get(self.status, self.status),
            "message": self.message,
            "band_note": self.details.get("band"),
            "target_within_reach": None if self.achievable is None else self.achievable.reachable,
            "target_fraction_out_of_reach": None if self.achievable is None else self.achievable.fraction_outside,
            "band": None if self.band is None else self.band.summary(),
        }


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


# ------------------------------------------------------------------------------------------
# input checks shared by the methods


def estimate_noise_std(y: np.ndarray, t: np.ndarray | None = None) -> float:
    """The noise SD of ``y`` sampled at ``t`` (default: unit steps):
    :func:`hillmj.recordings.estimate_noise`."""
    y = np.asarray(y, dtype=float)
    return estimate_noise(np.arange(y.shape[0], dtype=float) if t is None else t, y).sd


def noise_of(recording: Recording, target: np.ndarray, moving: bool = False) -> NoiseEstimate:
    """The noise level a reconstruction uses: ``noise_sd`` of the recording's metadata (the
    sidecar key, or ``--noise-sd``, which sets it with ``noise_sd_from``), else estimated from
    the recording (:func:`hillmj.recordings.estimate_noise`). A given SD keeps the estimated
    colour (lag-1 correlation, long-run SD scaled to the given SD): the band needs both.

    ``moving``: the target never rests (a lift's length moves from release to the end), so no
    window of it is quiet and the movement left after detrending looks like strongly correlated
    noise (the bundled 100 g lift: lag-1 0.91, 4.3x the true SD); its noise is taken as white,
    which a length transducer's digitisation is (1.08x on that lift)."""
    est = estimate_noise(recording.t, target)
    if moving:
        white = white_noise_sd(target)
        est = NoiseEstimate(white, "estimated", "estimated as white noise from the median absolute second difference: "
                            "a lift's length never rests, so windows cannot tell correlated noise from the movement "
                            "(give a correlated one with --noise-sd)", 0.0, white)  # fmt: skip
    given = recording.meta.get("noise_sd")
    if given is None:
        return est
    where = recording.source or "recording"
    frm = str(recording.meta.get("noise_sd_from", "the sidecar's noise_sd"))
    if isinstance(given, bool) or not isinstance(given, (int, float)) or not (math.isfinite(given) and given > 0):
        raise RecordingError(
            f"{where}: noise_sd = {given!r} (from {frm}) is invalid: expected a noise SD > 0 in output units"
        )
    ratio = est.long_run_sd / est.sd if est.sd > 0 else 1.0
    source = "option" if "noise_sd_from" in recording.meta else "sidecar"
    detail = f"given by {frm}: {float(given):.4g}; estimated would be {est.sd:.4g} ({est.detail})"
    return NoiseEstimate(float(given), source, detail, est.lag1, float(given) * ratio)


def internal_grid(t: np.ndarray, max_step: float = MAX_INTERNAL_STEP) -> tuple[np.ndarray, np.ndarray]:
    """(grid, samples): the recording times ``t`` with every interval longer than ``max_step``
    split into equal steps of at most it, and the indices of ``t`` in the grid (grid[samples]
    == t exactly). A grid already as fine is returned as it is."""
    t = np.asarray(t, dtype=float)
    d = np.diff(t)
    k = np.maximum(1, np.ceil(d / max_step - 1e-9)).astype(np.int64)
    samples = np.concatenate([[0], np.cumsum(k)])
    if samples[-1] == t.shape[0] - 1:
        return t, samples
    grid = np.empty(samples[-1] + 1)
    within = np.arange(samples[-1]) - np.repeat(samples[:-1], k)
    grid[:-1] = np.repeat(t[:-1], k) + np.repeat(d / k, k) * within
    grid[samples] = t
    return grid, samples


def settling_time(muscle: Muscle, protocol, *, fraction: float = 0.95, horizon: float = 3.0) -> float:
    """Time [s] the model needs after a full stimulation step from rest until its isometric
    force at the experiment's initial MTC length has risen by ``fraction`` of the full rise
    (0.25-0.46 s for the piglet soleus at 0.85-1.10 l_ref).

    A recording shorter than this cannot show the response to σ, so σ is not identifiable.
    """
    t_on = 0.05  # after t0, so that the start is the passive equilibrium
    l_mtc = protocol.initial_length(muscle)
    r = simulate(muscle, Isometric(l_mtc=l_mtc, stimulation=Stimulation.step(t_on), t_span=(0.0, horizon)), dt=1e-3)
    rise = r.F_MTC - r.F_MTC[0]
    final = rise[-1]
    if final <= 0.0:
        return 0.0
    return float(r.t[int(np.argmax(rise >= fraction * final))] - t_on)


def achievable_range(
    muscle: Muscle, protocol, t: np.ndarray, target: np.ndarray, noise_std: float, samples: np.ndarray | None = None
) -> AchievableRange:
    """The output band σ ∈ [0, 1] can produce, and how far the target leaves it: simulated on
    the grid ``t``, compared at its nodes ``samples`` (default all), where ``target`` is."""
    system = MuscleSystem(muscle, protocol, t)
    pick = slice(None) if samples is None else samples
    y0 = system.simulate(np.zeros(t.shape[0]))[1][pick, 0]
    y1 = system.simulate(np.ones(t.shape[0]))[1][pick, 0]
    lower, upper = np.minimum(y0, y1), np.maximum(y0, y1)
    span = float(np.max(upper) - np.min(lower))
    tol = max(4.0 * noise_std, 0.02 * span)
    excess = np.maximum(target - upper, lower - target)
    outside = excess > tol
    return AchievableRange(
        lower=lower,
        upper=upper,
        tolerance=tol,
        fraction_outside=float(np.mean(outside)),
        max_excess=float(max(np.max(excess), 0.0)),
    )


@dataclass(frozen=True, eq=False)
class Prepared:
    """Validated inputs of a reconstruction.

    ``t`` is the internal grid (:func:`internal_grid`) and ``target`` the recording on it,
    ``samples`` the grid indices of the recording's samples, ``tracking_weights`` the tracking
    term's weights on the grid (the samples' trapezoidal weights there, 0 between)."""

    muscle: Muscle
    protocol: object
    mode: int
    t: np.ndarray
    target: np.ndarray
    output_name: str
    output_scale: float
    alpha: float
    noise_std: float
    achievable: AchievableRange
    engine: ForwardModel
    samples: np.ndarray
    sample_t: np.ndarray
    sample_target: np.ndarray
    tracking_weights: np.ndarray
    noise: NoiseEstimate


def prepare(
    muscle: Muscle,
    protocol,
    recording: Recording,
    *,
    alpha: float,
    output_scale: float | None = None,
    engine: ForwardModel | None = None,
    check_reach: bool = True,
) -> Prepared:
    """Validate a reconstruction's inputs; raise the named errors, warn if out of reach."""
    if not isinstance(recording, Recording):
        raise RecordingError(f"recording must be a hillmj.recordings.Recording, got {type(recording).__name__}")
    mode = experiment_mode(protocol)
    if not (isinstance(alpha, (int, float, np.floating)) and math.isfinite(alpha) and alpha > 0):
        raise InvalidRegularisationError(
            f"alpha = {alpha!r} is invalid: expected a regularisation weight α > 0 (Eq 7.18); "
            "without it the reconstruction is unbounded"
        )
    output_name = OUTPUT_NAMES[mode]
    target = recording.output(MODE_NAMES[mode])
    t = recording.t
    where = recording.source or "recording"
    try:
        t_settle = settling_time(muscle, protocol)
    except NoEquilibriumError as exc:
        raise NoEquilibriumError(f"{where}: {exc}") from None
    if recording.duration < t_settle:
        raise RecordingTooShortError(
            f"{where}: the recording lasts {recording.duration:.4g} s, shorter than the model's settling time "
            f"{t_settle:.4g} s (95 % of the isometric force rise after a full stimulation step at this length)"
        )
    scale = default_output_scale(mode) if output_scale is None else float(output_scale)
    if not (math.isfinite(scale) and scale > 0):
        raise ValueError(f"output_scale = {output_scale!r} is invalid: expected a positive scale")
    noise_est = noise_of(recording, target, moving=mode == CONCENTRIC)
    noise = noise_est.sd
    grid, samples = internal_grid(t)
    tracking_weights = np.zeros(grid.shape[0])
    tracking_weights[samples] = trapezoid_weights(t)
    sample_t, sample_target = t, target
    reach = achievable_range(muscle, protocol, grid, target, noise, samples)
    t, target = grid, (target if grid is sample_t else np.interp(grid, sample_t, target))
    unit = "m" if mode == CONCENTRIC else "N"
    band = (
        f"achievable band {float(np.min(reach.lower)):.4g}..{float(np.max(reach.upper)):.4g} {unit}, "
        f"recorded {float(np.min(sample_target)):.4g}..{float(np.max(sample_target)):.4g} {unit}"
    )
    if reach.fraction_outside >= OUT_OF_REACH_LIMIT:
        raise TargetOutOfReachError(
            f"{where}: {100 * reach.fraction_outside:.0f} % of the recorded {OUTPUT_COLUMNS[output_name]} lies "
            f"outside what any σ in [0, 1] can produce ({band}): check the MTC length, mass and muscle preset"
        )
    if check_reach and reach.fraction_outside > 0.0:
        warnings.warn(
            f"{100 * reach.fraction_outside:.1f} % of the recorded {OUTPUT_COLUMNS[output_name]} lies outside what "
            f"any σ in [0, 1] can produce (by up to {reach.max_excess:.4g} {unit}; {band}); the reconstruction "
            "follows the achievable bound there",
            TargetOutOfReachWarning,
            stacklevel=3,
        )
    fwd = engine if engine is not None else ReferenceForwardModel(muscle, protocol, t)
    n_engine = getattr(fwd, "t", t).shape[0]
    if n_engine != t.shape[0]:
        raise ValueError(
            f"the engine runs on {n_engine} times, the reconstruction on {t.shape[0]} (the internal grid of "
            f"{where}): build it on hillmj.reconstruction.problem.internal_grid(recording.t)[0]"
        )
    return Prepared(muscle, protocol, mode, t, target, output_name, scale, float(alpha), noise, reach, fwd,
                    samples, sample_t, sample_target, tracking_weights, noise_est)  # fmt: skip


def finish(
    prep: Prepared,
    recording: Recording,
    *,
    method: str,
    sigma: np.ndarray,
    iterations: int,
    n_model_evaluations: int,
    wall_time_s: float,
    status: str,
    message: str,
    log: tuple,
    internal_objective: float,
    details: Mapping | None = None,
    raw: object = None,
    band: SigmaBand | None = None,
) -> ReconstructionResult:
    """Replay σ on the engine and assemble the uniform result."""
    grid_sigma = np.clip(np.asarray(sigma, dtype=float).ravel(), 0.0, 1.0)
    y, terms = evaluate_stimulation(prep.engine, prep.t, grid_sigma, prep.target, prep.alpha, prep.output_scale,
                                    prep.tracking_weights)  # fmt: skip
    y, sigma = y[prep.samples], grid_sigma[prep.samples]
    sig_rmse = None if recording.sigma is None else float(np.sqrt(np.mean((sigma - recording.sigma) ** 2)))
    return ReconstructionResult(
        method=method,
        mode=MODE_NAMES[prep.mode],
        t=prep.sample_t,
        sigma=sigma,
        output_name=prep.output_name,
        output=y,
        target=prep.sample_target,
        objective=terms,
        output_rmse=float(np.sqrt(np.mean((y - prep.sample_target) ** 2))),
        sigma_rmse=sig_rmse,
        iterations=int(iterations),
        n_model_evaluations=int(n_model_evaluations),
        wall_time_s=float(wall_time_s),
        status=status,
        message=message,
        log=tuple(log),
        internal_objective=float(internal_objective),
        engine=getattr(prep.engine, "name", type(prep.engine).__name__),
        achievable=prep.achievable,
        noise_std=prep.noise_std,
        details=MappingProxyType(dict(details or {})),
        raw=raw,
        band=band,
        noise=prep.noise,
        grid_t=prep.t,
        grid_sigma=grid_sigma,
    )
