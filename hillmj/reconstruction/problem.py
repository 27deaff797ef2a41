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

    J = ½∫((y - ȳ)/y_scale)² dt + α/2∫σ² dt   (trapezoidal rule on the recording grid),

is computed from that replay, so that the methods' numbers are comparable whatever each one
optimises internally. y_scale is 1 N for forces and 0.1 mm for lengths (a length transducer's
resolution; with 1 mm, α = 0.1 leaves length errors of 0.1 mm).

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
from ..recordings import Recording, RecordingError, stimulation_from_truth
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
]

OUT_OF_REACH_LIMIT = 0.9
"""Share of a recording beyond the achievable band from which it is rejected rather than
followed: a recording that far out does not come from this experiment (wrong length, mass or
muscle)."""

OUTPUT_COLUMNS = {"force_N": "F_MTC [N]", "l_mtc_m": "l_MTC [m]"}


def evaluate_stimulation(
    forward: ForwardModel, t: np.ndarray, sigma: np.ndarray, target: np.ndarray, alpha: float, output_scale: float
) -> tuple[np.ndarray, ObjectiveTerms]:
    """Replay σ on ``forward`` and compute the objective terms on the grid."""
    y = np.asarray(forward(sigma), dtype=float)
    return y, objective_terms(t, y, sigma, target, alpha, output_scale)


def evaluate_truth(
    forward: ForwardModel, recording: Recording, target: np.ndarray, alpha: float, output_scale: float
) -> tuple[np.ndarray | None, ObjectiveTerms | None]:
    """The recording's true σ replayed on ``forward`` and scored: the "model driven by σ̄"
    column of Table 7.1. (None, None) for a recording without a true σ.

    The truth's exact stimulation is replayed when the recording carries one (synthetic and
    bundled recordings do) and the forward model can take it (``replay``): the 500 Hz samples
    of a rectangular pulse, interpolated linearly as every reconstructed σ is, ramp each
    switch over one interval and put the replay 7× (isometric) to 47× (lift) the noise off the
    noise-free output. A recording with only a ``sigma`` column is replayed from its samples.
    """
    if recording.sigma is None:
        return None, None
    truth = recording.truth or {}
    if "stimulation" not in truth or not hasattr(forward, "replay"):
        return evaluate_stimulation(forward, recording.t, recording.sigma, target, alpha, output_scale)
    stim = stimulation_from_truth(truth)
    y = np.asarray(forward.replay(stim), dtype=float)
    return y, objective_terms(recording.t, y, stim(recording.t), target, alpha, output_scale)


def objective_terms(
    t: np.ndarray, y: np.ndarray, sigma: np.ndarray, target: np.ndarray, alpha: float, output_scale: float
) -> ObjectiveTerms:
    """J's terms (Eq 7.18) for an output ``y`` and σ samples on the grid ``t``, trapezoidal."""
    w = trapezoid_weights(t)
    r = (y - target) / output_scale
    track = 0.5 * float(np.sum(w * r * r))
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
        noise_std: estimated noise of the target (MAD of second differences).
        details: method-specific read-only extras (co-state, coarse σ̂*, grid, ...).
        raw: the method's own result object.
        band: the 90 % band of σ (:class:`~hillmj.reconstruction.uncertainty.SigmaBand`) where
            the method computes one (ocp, ocp_tv, direct), else None.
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

    def __post_init__(self) -> None:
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
            "iterations": self.iterations,
            "n_model_evaluations": self.n_model_evaluations,
            "wall_time_s": self.wall_time_s,
            "status": self.status,
            "message": self.message,
            "target_within_reach": None if self.achievable is None else self.achievable.reachable,
            "target_fraction_out_of_reach": None if self.achievable is None else self.achievable.fraction_outside,
            "band": None if self.band is None else self.band.summary(),
        }


# ------------------------------------------------------------------------------------------
# input checks shared by the methods


def estimate_noise_std(y: np.ndarray) -> float:
    """Noise standard deviation from the median absolute second difference.

    For white noise of std s, Δ²y has std s√6; the median absolute value of a normal
    variable is 0.6745 of its std. Smooth signal content contributes O(h²) and is ignored.
    """
    y = np.asarray(y, dtype=float)
    if y.shape[0] < 3:
        return 0.0
    d2 = y[2:] - 2.0 * y[1:-1] + y[:-2]
    return float(np.median(np.abs(d2)) / (0.6745 * math.sqrt(6.0)))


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


def achievable_range(muscle: Muscle, protocol, t: np.ndarray, target: np.ndarray, noise_std: float) -> AchievableRange:
    """The output band σ ∈ [0, 1] can produce, and how far the target leaves it."""
    system = MuscleSystem(muscle, protocol, t)
    y0 = system.simulate(np.zeros(t.shape[0]))[1][:, 0]
    y1 = system.simulate(np.ones(t.shape[0]))[1][:, 0]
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
    """Validated inputs of a reconstruction."""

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
    noise = estimate_noise_std(target)
    reach = achievable_range(muscle, protocol, t, target, noise)
    unit = "m" if mode == CONCENTRIC else "N"
    band = (
        f"achievable band {float(np.min(reach.lower)):.4g}..{float(np.max(reach.upper)):.4g} {unit}, "
        f"recorded {float(np.min(target)):.4g}..{float(np.max(target)):.4g} {unit}"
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
    return Prepared(muscle, protocol, mode, t, target, output_name, scale, float(alpha), noise, reach, fwd)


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
    sigma = np.clip(np.asarray(sigma, dtype=float).ravel(), 0.0, 1.0)
    y, terms = evaluate_stimulation(prep.engine, prep.t, sigma, prep.target, prep.alpha, prep.output_scale)
    sig_rmse = None if recording.sigma is None else float(np.sqrt(np.mean((sigma - recording.sigma) ** 2)))
    return ReconstructionResult(
        method=method,
        mode=MODE_NAMES[prep.mode],
        t=prep.t,
        sigma=sigma,
        output_name=prep.output_name,
        output=y,
        target=prep.target,
        objective=terms,
        output_rmse=float(np.sqrt(np.mean((y - prep.target) ** 2))),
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
    )
