"""Recover the neural stimulation σ(t) from a recording: the interface all methods share.

A :class:`hillmj.recordings.Recording` holds the measured output on its time grid: the MTC
force F_MTC of an isometric contraction (thesis Ch 7, 9.2.1) or the MTC length l_MTC of a
concentric lift (Ch 9.2.2), optionally with the true σ for scoring. The experiment (MTC
length, mass) is a core protocol object, :class:`~hillmj.protocols.Isometric` or
:class:`~hillmj.protocols.Concentric`; its stimulation is what is reconstructed and is ignored.

Every method returns a :class:`ReconstructionResult` evaluated the same way: σ is replayed on
a forward model (the *engine*: by default the reference model, :class:`ReferenceForwardModel`,
with σ interpolated linearly between samples) and the objective of Eq 7.18,

    J = ½∫((y - ȳ)/y_scale)² dt + α/2∫σ² dt   (trapezoidal rule on the recording grid),

is computed from that replay, so that the methods' numbers are comparable whatever each one
optimises internally. y_scale is 1 N for forces and 0.1 mm for lengths (a length transducer's
resolution; with 1 mm, α = 0.1 leaves length errors of 0.1 mm).

The entry points with one signature are :func:`reconstruct_ocp` (here),
:func:`hillmj.control.direct.reconstruct_direct`, :func:`hillmj.control.asm.reconstruct_asm`
and :func:`hillmj.control.policy.reconstruct_rl`; :data:`RECONSTRUCTORS` maps the method
names to them.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from ..equilibrium import NoEquilibriumError, find_equilibrium
from ..params import Muscle
from ..protocols import Concentric, Isometric
from ..recordings import Recording, RecordingError, stimulation_from_truth
from ..simulate import SimulationResult, simulate
from ..stimulation import Stimulation
from .errors import (
    EngineError,
    InvalidRegularisationError,
    RecordingTooShortError,
    TargetOutOfReachError,
    TargetOutOfReachWarning,
)
from .muscle_ocp import CONCENTRIC, ISOMETRIC, MuscleSystem, default_output_scale
from .ocp import OptimizerStatus, TrackingProblem, solve_tracking, trapezoid_weights

__all__ = [
    "ObjectiveTerms",
    "AchievableRange",
    "ReconstructionResult",
    "ForwardModel",
    "ReferenceForwardModel",
    "reconstruct_ocp",
    "settling_time",
    "achievable_range",
    "estimate_noise_std",
    "evaluate_stimulation",
    "evaluate_truth",
    "objective_terms",
    "RECONSTRUCTORS",
    "METHOD_NAMES",
    "ENGINES",
    "forward_model",
    "AlphaChoice",
    "discrepancy_alpha",
]

OUT_OF_REACH_LIMIT = 0.9
"""Share of a recording beyond the achievable band from which it is rejected rather than
followed: a recording that far out does not come from this experiment (wrong length, mass or
muscle)."""

OUTPUT_COLUMNS = {"force_N": "F_MTC [N]", "l_mtc_m": "l_MTC [m]"}


# ------------------------------------------------------------------------------------------
# forward models (engines)

ForwardModel = Callable[[np.ndarray], np.ndarray]
"""σ samples on the recording grid -> model output samples (F_MTC [N] or l_MTC [m]). The
reference model is :class:`ReferenceForwardModel`; the MuJoCo rig plugs in with the same call."""


def _experiment(protocol, t: np.ndarray, sigma: np.ndarray):
    stim = Stimulation.samples(t, np.clip(sigma, 0.0, 1.0), hold="linear")
    return dataclasses.replace(protocol, stimulation=stim, t_span=(float(t[0]), float(t[-1])))


def experiment_mode(protocol) -> int:
    """ISOMETRIC or CONCENTRIC for a reconstruction's experiment; other protocols raise
    :class:`EngineError` (no forward model runs them)."""
    if isinstance(protocol, Isometric):
        return ISOMETRIC
    if isinstance(protocol, Concentric):
        return CONCENTRIC
    raise EngineError(
        f"experiment {type(protocol).__name__} is not supported: expected hillmj.Isometric (force recording) "
        "or hillmj.Concentric (MTC length recording)"
    )


class ReferenceForwardModel:
    """The reference model as a forward map σ -> output, for replay and as ASM's fine model.

    σ is interpolated linearly between the samples (as in the adjoint discretisation) and the
    experiment integrated by :func:`hillmj.simulate` (adaptive DOPRI5, located events) from
    the passive equilibrium at the experiment's MTC length.

    Args:
        muscle: the muscle.
        protocol: Isometric or Concentric experiment.
        t: the recording grid [s].
        rtol: integrator tolerance.
    """

    name = "reference"

    def __init__(self, muscle: Muscle, protocol, t, *, rtol: float = 1e-8):
        self.muscle = muscle
        self.protocol = protocol
        self.t = np.asarray(t, dtype=float)
        self.rtol = rtol
        self.mode = experiment_mode(protocol)
        self.n_calls = 0
        # every method starts the experiment at rest, whatever σ(t_0) is (Algorithm 2: q(0) = q0,
        # l_CE(0) from Eq 7.3 at σ = 0); simulate() alone would start from the equilibrium at σ(t_0)
        eq = find_equilibrium(muscle, protocol.initial_length(muscle), 0.0)
        self.initial_state = np.array([eq.q, eq.l_ce, eq.l_mtc, 0.0])

    def simulate(self, sigma: np.ndarray) -> SimulationResult:
        """The full trajectory for σ samples on the grid, from the passive equilibrium."""
        self.n_calls += 1
        return simulate(self.muscle, _experiment(self.protocol, self.t, np.asarray(sigma, float)), t_eval=self.t,
                        rtol=self.rtol, initial_state=self.initial_state)  # fmt: skip

    def __call__(self, sigma: np.ndarray) -> np.ndarray:
        r = self.simulate(sigma)
        return r.F_MTC if self.mode == ISOMETRIC else r.l_MTC

    def replay(self, stimulation: Stimulation) -> np.ndarray:
        """The output on the grid for an exact stimulation (e.g. a recording's known truth)
        instead of grid samples, which would turn a switch into a ramp over one interval."""
        span = (float(self.t[0]), float(self.t[-1]))
        protocol = dataclasses.replace(self.protocol, stimulation=stimulation, t_span=span)
        r = simulate(self.muscle, protocol, t_eval=self.t, rtol=self.rtol, initial_state=self.initial_state)
        return r.F_MTC if self.mode == ISOMETRIC else r.l_MTC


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

    @property
    def converged(self) -> bool:
        return self.status == OptimizerStatus.CONVERGED.value

    def columns(self) -> dict[str, np.ndarray]:
        """CSV columns: ``time_s, sigma, <output>, <output>_recorded``."""
        return {
            "time_s": self.t,
            "sigma": self.sigma,
            self.output_name: self.output,
            f"{self.output_name}_recorded": self.target,
        }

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
    output_name = "force_N" if mode == ISOMETRIC else "l_mtc_m"
    target = recording.output("isometric" if mode == ISOMETRIC else "concentric")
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
    unit = "N" if mode == ISOMETRIC else "m"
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
) -> ReconstructionResult:
    """Replay σ on the engine and assemble the uniform result."""
    sigma = np.clip(np.asarray(sigma, dtype=float).ravel(), 0.0, 1.0)
    y, terms = evaluate_stimulation(prep.engine, prep.t, sigma, prep.target, prep.alpha, prep.output_scale)
    sig_rmse = None if recording.sigma is None else float(np.sqrt(np.mean((sigma - recording.sigma) ** 2)))
    return ReconstructionResult(
        method=method,
        mode="isometric" if prep.mode == ISOMETRIC else "concentric",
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
    )


def initial_sigma(sigma0, muscle: Muscle, protocol, prep: Prepared) -> np.ndarray:
    """The optimisers' start on the grid: a number, samples, or ``"coarse"``."""
    if isinstance(sigma0, str):
        if sigma0 != "coarse":
            raise ValueError(f"sigma0 = {sigma0!r} is invalid: expected a number in [0, 1], samples or 'coarse'")
        from .asm import coarse_sigma

        return coarse_sigma(muscle, protocol, prep.t, prep.target)
    s0 = np.broadcast_to(np.asarray(sigma0, dtype=float).ravel(), prep.t.shape).astype(float)
    if not np.all(np.isfinite(s0)):
        raise ValueError("sigma0 has non-finite values: expected numbers in [0, 1]")
    return np.clip(s0, 0.0, 1.0)


# ------------------------------------------------------------------------------------------
# the indirect method


def reconstruct_ocp(
    muscle: Muscle,
    protocol,
    recording: Recording,
    *,
    alpha: float = 0.1,
    sigma0: float | np.ndarray | str = 0.5,
    method: str = "gauss_newton",
    max_iterations: int = 200,
    gtol: float = 1e-4,
    ftol: float = 1e-6,
    output_scale: float | None = None,
    engine: ForwardModel | None = None,
    system=None,
) -> ReconstructionResult:
    """σ*(t) by the indirect (adjoint) method: Eqs 7.18-7.23 discretised consistently.

    The state and co-state systems are the RK4 discretisation on the recording grid and its
    exact discrete adjoint (:mod:`hillmj.control.muscle_ocp`); σ is optimised by projected
    Gauss-Newton (default), L-BFGS-B or the thesis' projected gradient update
    (:func:`hillmj.control.ocp.solve_tracking`).

    Args:
        muscle: the muscle (activation Zajac or Hatze).
        protocol: ``Isometric(l_mtc=...)`` for a force recording, ``Concentric(mass=...,
            l_mtc=...)`` for an MTC length recording.
        recording: the :class:`Recording`.
        alpha: α of Eq 7.18 (thesis Ch 7: 0.1).
        sigma0: initial guess: a number (thesis: 0.5), samples on the grid, or ``"coarse"``
            (:func:`~hillmj.control.asm.coarse_sigma`, read off the recording by a coarse
            model; robust where 0.5 is not, see there).
        method: ``"gauss_newton"``, ``"lbfgsb"`` or ``"projected_gradient"``.
        max_iterations, gtol, ftol: stopping criteria (see :func:`solve_tracking`).
        output_scale: y_scale of the tracking term (default 1 N, or 0.1 mm for lengths).
        engine: forward model for the uniform replay (default: the reference model).
        system: the discretised model to optimise through (default:
            :class:`~hillmj.control.muscle_ocp.MuscleSystem` on the recording grid). Anything
            with ``t``, ``n_controls = 1``, ``n_outputs = 1``, ``simulate(U)``, ``linearise(U)``
            (returning the sweep buffers ``(X, Y, Φ, Γ_a, Γ_b, C, D)`` of
            :mod:`hillmj.control.ocp`), ``adjoint`` and ``tangent`` works, e.g. a MuJoCo rig
            linearised along its own trajectory.

    Returns:
        A :class:`ReconstructionResult`; ``details`` holds the co-state λ (thesis sign) and
        ``raw`` the :class:`~hillmj.control.ocp.TrackingSolution`.

    Raises:
        RecordingError, RecordingTooShortError, InvalidRegularisationError: bad input.
    """
    prep = prepare(muscle, protocol, recording, alpha=alpha, output_scale=output_scale, engine=engine)
    wall0 = time.perf_counter()
    if system is None:
        system = MuscleSystem(muscle, protocol, prep.t)
    problem = TrackingProblem(
        system, prep.target, alpha=prep.alpha, lower=0.0, upper=1.0, output_weights=[1.0 / prep.output_scale**2]
    )
    sol = solve_tracking(
        problem,
        initial_sigma(sigma0, muscle, protocol, prep)[:, None],
        method=method,
        max_iterations=max_iterations,
        gtol=gtol,
        ftol=ftol,
    )
    wall = time.perf_counter() - wall0
    return finish(
        prep,
        recording,
        method="ocp",
        sigma=sol.controls[:, 0],
        iterations=sol.iterations,
        n_model_evaluations=sol.n_evaluations,
        wall_time_s=wall,
        status=sol.status.value,
        message=sol.message,
        log=sol.log,
        internal_objective=sol.objective,
        details={
            "optimizer": method,
            "discretisation": f"RK4 on the recording grid ({prep.t.shape[0] - 1} steps), σ linear between samples",
            "costate": sol.costate,
            "state_names": getattr(system, "state_names", ()),
            "states": sol.states,
            "projected_gradient_norm": sol.projected_gradient_norm,
        },
        raw=sol,
    )


# ------------------------------------------------------------------------------------------
# choosing α


@dataclass(frozen=True, eq=False)
class AlphaChoice:
    """α chosen by the discrepancy principle, and the adjoint reconstruction at that α.

    Attributes:
        alpha: the largest α tried whose reconstruction fits the recording to ``target_rmse``.
        target_rmse: the output RMSE aimed at: τ × the noise estimate, or just above the best
            fit when the model cannot reach the noise level (artefacts it cannot represent).
        noise_std: noise estimate of the recording (MAD of second differences).
        trials: (α, output RMSE) of every reconstruction tried, in order.
        result: the reconstruction at ``alpha``.
        wall_time_s: time of the whole search.
        at_bound: ``alpha`` is an end of the searched range, so the principle was not met
            inside it (the upper end: even the strongest smoothing fits; the lower end: the
            model cannot fit the recording to its noise level).
    """

    alpha: float
    target_rmse: float
    noise_std: float
    trials: tuple[tuple[float, float], ...]
    result: ReconstructionResult
    wall_time_s: float
    at_bound: bool = False


def discrepancy_alpha(
    muscle: Muscle,
    protocol,
    recording: Recording,
    *,
    tau: float = 1.0,
    bounds: tuple[float, float] = (1e-4, 1.0),
    bisections: int = 6,
    engine: ForwardModel | None = None,
    **ocp_options,
) -> AlphaChoice:
    """Choose α by Morozov's discrepancy principle: the largest α whose adjoint reconstruction
    still fits the recording as well as its noise allows (output RMSE <= τ × noise).

    Why: α trades bias for noise. A fixed α cannot serve every recording: on the bundled data
    α = 1e-3 fits the noise with oscillating σ at sub-maximal plateaus (σ RMSE 0.19), while
    α = 0.1 biases a full stimulation low (σ RMSE 0.12); the discrepancy principle picks
    0.01-0.1 per recording from the data alone. The output RMSE grows monotonically with α,
    so the search is a bisection in log α between ``bounds``, each solve warm-started.

    Args:
        muscle, protocol, recording, engine: as :func:`reconstruct_ocp`.
        tau: τ >= 1 (1 for an unbiased noise estimate).
        bounds: the α range searched.
        bisections: halvings of the log α bracket (6: within a factor 1.16 for 1e-4..1).
        **ocp_options: passed to :func:`reconstruct_ocp` (``sigma0`` defaults to "coarse").
    """
    from .asm import COARSE_FLOOR

    lo_a, hi_a = map(float, bounds)
    if not (0 < lo_a < hi_a and math.isfinite(hi_a)):
        raise ValueError(f"bounds = {bounds!r} are invalid: expected 0 < α_min < α_max")
    if not (math.isfinite(tau) and tau >= 1.0):
        raise ValueError(f"tau = {tau!r} is invalid: expected τ >= 1")
    wall0 = time.perf_counter()
    trials: list[tuple[float, float]] = []
    start = ocp_options.pop("sigma0", "coarse")

    def solve(alpha, sigma0):
        r = reconstruct_ocp(muscle, protocol, recording, alpha=alpha, sigma0=sigma0, engine=engine, **ocp_options)
        trials.append((alpha, r.output_rmse))
        return r

    def warm(r):
        return np.maximum(r.sigma, COARSE_FLOOR)

    low = solve(lo_a, start)
    target = max(tau * low.noise_std, 1.02 * low.output_rmse)
    high = solve(hi_a, warm(low))
    if high.output_rmse <= target:
        best, best_a = high, hi_a
    else:
        best, best_a = low, lo_a
        a, b = math.log(lo_a), math.log(hi_a)
        for _ in range(bisections):
            mid = math.exp(0.5 * (a + b))
            r = solve(mid, warm(best))
            if r.output_rmse <= target:
                best, best_a, a = r, mid, math.log(mid)
            else:
                b = math.log(mid)
    at_bound = best_a in (lo_a, hi_a)
    return AlphaChoice(best_a, target, low.noise_std, tuple(trials), best, time.perf_counter() - wall0, at_bound)


def _reconstructors() -> dict[str, Callable[..., ReconstructionResult]]:
    from .asm import reconstruct_asm
    from .direct import reconstruct_direct
    from .policy import reconstruct_rl

    return {"ocp": reconstruct_ocp, "asm": reconstruct_asm, "direct": reconstruct_direct, "rl": reconstruct_rl}


METHOD_NAMES = ("ocp", "asm", "direct", "rl")


class _Registry(Mapping):
    """Lazy mapping so that importing this module imports neither CasADi nor torch."""

    def __getitem__(self, key):
        return _reconstructors()[key]

    def __iter__(self):
        return iter(METHOD_NAMES)

    def __len__(self):
        return len(METHOD_NAMES)


RECONSTRUCTORS: Mapping[str, Callable[..., ReconstructionResult]] = _Registry()
"""Method name -> ``f(muscle, protocol, recording, *, alpha=..., engine=..., ...) -> ReconstructionResult``:
``ocp`` (adjoint, :func:`reconstruct_ocp`), ``asm`` (space mapping,
:func:`~hillmj.control.asm.reconstruct_asm`), ``direct`` (CasADi collocation,
:func:`~hillmj.control.direct.reconstruct_direct`), ``rl`` (a trained policy,
:func:`~hillmj.control.policy.reconstruct_rl`)."""


ENGINES = ("reference", "mujoco")
"""Forward models the methods' σ can be replayed on (:func:`forward_model`)."""


def forward_model(name: str, muscle: Muscle, protocol, t, **options) -> ForwardModel:
    """The forward model ``name`` on the grid ``t``: ``"reference"``
    (:class:`ReferenceForwardModel`) or ``"mujoco"`` (the ideal MuJoCo rig,
    :class:`hillmj.control.mujoco_engine.MujocoForwardModel`; needs mujoco)."""
    if name == "reference":
        return ReferenceForwardModel(muscle, protocol, t, **options)
    if name == "mujoco":
        from .mujoco_engine import MujocoForwardModel

        return MujocoForwardModel(muscle, protocol, t, **options)
    raise ValueError(f"engine {name!r} is invalid: expected one of {', '.join(ENGINES)}")
