"""The main job: reconstruct the neural stimulation behind recorded forces or lengths with
several methods and score them alike.

Methods (:data:`hillmj.control.RECONSTRUCTORS`):

=========  ==================================================================================
``ocp``    indirect optimal control (discrete adjoint, Gauss-Newton; thesis Ch 7)
``asm``    aggressive space mapping with a coarse surrogate (thesis Ch 9)
``direct`` direct collocation with CasADi + IPOPT (the thesis' PROPT comparator; isometric)
``rl``     the shipped PPO policy tracking the recording (the Gymnasium baseline)
=========  ==================================================================================

Whatever a method optimises internally, its σ(t) is replayed on one forward model (the
reference model by default, or the MuJoCo rig) on the recording's grid and scored with the
objective of thesis Eq 7.18, J = ½∫((y - ȳ)/y_scale)² dt + α/2 ∫σ² dt (y_scale 1 N for forces,
0.1 mm for lengths), the output RMSE and, when the recording's truth is known, the σ RMSE
(:class:`hillmj.control.ReconstructionResult`).

This module resolves the experiment behind a recording (muscle, isometric length or lifted
mass: from arguments, else from the recording's sidecar) and runs the methods;
``hillmj reconstruct`` is its command line.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from .control.errors import MissingDependencyError
from .control.reconstruct import (
    METHOD_NAMES,
    RECONSTRUCTORS,
    AlphaChoice,
    ForwardModel,
    ObjectiveTerms,
    Prepared,
    ReconstructionResult,
    discrepancy_alpha,
    evaluate_truth,
    prepare,
)
from .params import Muscle
from .presets import load_muscle
from .protocols import Concentric, Isometric
from .recordings import Recording, RecordingError
from .simulate import SimulationError

__all__ = [
    "ReconstructionSetup",
    "setup_for",
    "muscle_for",
    "method_available",
    "check_inputs",
    "reconstruct",
    "ReconstructionRun",
    "METHOD_DEFAULTS",
    "DEFAULT_ALPHA",
    "StimulationFeatures",
    "stimulation_features",
    "saturation_sigma",
    "stimulation_gain",
]

DEFAULT_ALPHA = "auto"
"""α of ``hillmj reconstruct``: ``"auto"`` chooses it per recording by the discrepancy principle
(:func:`hillmj.control.reconstruct.discrepancy_alpha`). No fixed α serves all the bundled
recordings: the thesis' α = 0.1 (Ch 7) biases a full stimulation low (σ RMSE 0.12, force RMSE
1.6× the noise at l_ref), α = 1e-3 fits the noise with oscillating σ at sub-maximal plateaus
(σ RMSE 0.19); the discrepancy principle gives 0.07 and 0.02 there. It cannot help where σ is
not identifiable: at 1.06-1.10 l_ref Model 5b's force saturates from σ ≈ 0.6, and σ RMSE stays
0.10-0.13 whatever the α (:func:`saturation_sigma`)."""

_EXTRAS = {"direct": (("casadi",), "direct"), "rl": (("stable_baselines3", "torch"), "rl")}


@dataclass(frozen=True)
class ReconstructionSetup:
    """The experiment a recording comes from.

    Attributes:
        muscle: the model muscle used to reconstruct.
        mode: ``"isometric"`` (force recording) or ``"concentric"`` (MTC length recording).
        protocol: :class:`hillmj.Isometric` (MTC length) or :class:`hillmj.Concentric` (mass,
            initial length); its stimulation is what is reconstructed and is not used.
    """

    muscle: Muscle
    mode: str
    protocol: Isometric | Concentric


def setup_for(
    recording: Recording,
    muscle: Muscle | None = None,
    *,
    mode: str | None = None,
    l_mtc: float | None = None,
    mass: float | None = None,
) -> ReconstructionSetup:
    """Resolve muscle and experiment from the arguments, falling back to the recording's sidecar.

    Args:
        recording: the recording (its ``meta`` holds the sidecar).
        muscle: the model muscle (default: the sidecar's ``preset``/``activation``, else
            piglet_soleus with its default activation).
        mode: ``"isometric"`` or ``"concentric"`` (default: sidecar, else by the columns).
        l_mtc: MTC length [m] (isometric) or initial length (concentric; default: sidecar
            ``l_mtc``/``l_mtc_rel``, else the first recorded length).
        mass: lifted mass [kg] (concentric; default: sidecar ``mass``).

    Raises:
        RecordingError: the mode, MTC length or mass cannot be determined, or the tracked
            column is missing.
        ValueError: unknown preset or activation in the sidecar.
    """
    where = recording.source or "recording"
    mode = mode or recording.mode
    if mode not in ("isometric", "concentric"):
        raise RecordingError(f"{where}: mode {mode!r} is invalid: expected 'isometric' or 'concentric'")
    if muscle is None:
        muscle = muscle_for(recording)
    recording.output(mode)  # the tracked column must exist
    t_span = (float(recording.t[0]), float(recording.t[-1]))
    length = l_mtc if l_mtc is not None else _meta_number(recording, "l_mtc", "m")
    rel = None if length is not None else _meta_number(recording, "l_mtc_rel", "× l_mtc_ref")
    if mode == "isometric":
        if length is None and rel is None:
            raise RecordingError(f"{where}: the MTC length is unknown; pass --l-mtc or add l_mtc to the sidecar")
        where_len = {"l_mtc": float(length)} if length is not None else {"l_mtc_rel": rel}
        return ReconstructionSetup(muscle, mode, Isometric(t_span=t_span, **where_len))
    m = mass if mass is not None else _meta_number(recording, "mass", "kg")
    if m is None:
        raise RecordingError(f"{where}: the lifted mass is unknown; pass --mass-kg or add mass to the sidecar")
    if length is None and rel is None:
        length = float(recording.l_mtc[0])  # the mass rests on the table at the start
    where_len = {"l_mtc": float(length)} if length is not None else {"l_mtc_rel": rel}
    return ReconstructionSetup(muscle, mode, Concentric(mass=float(m), t_span=t_span, **where_len))


def muscle_for(recording: Recording, preset: str | None = None, activation: str | None = None, **overrides) -> Muscle:
    """The model muscle for a recording: ``preset`` (else the sidecar's, else piglet_soleus)
    with ``activation`` (else the sidecar's when the preset is the sidecar's too) and parameter
    ``overrides``.

    Raises:
        ValueError: an unknown preset, activation or parameter, naming the sidecar when the bad
            value came from there.
    """
    meta = recording.meta
    if preset is None:
        preset = meta.get("preset", "piglet_soleus")
        sidecar_activation = meta.get("activation") if activation is None else None
        # the sidecar's own choice on its own first, so that an error is blamed on whoever made it
        try:
            load_muscle(preset, activation=sidecar_activation)
        except ValueError as exc:
            raise ValueError(f"{recording.source or 'recording'} (sidecar): {exc}") from None
        activation = activation or sidecar_activation
    return load_muscle(preset, activation=activation, **overrides)


def _meta_number(recording: Recording, key: str, unit: str) -> float | None:
    value = recording.meta.get(key)
    if value is None:
        return None
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = float("nan")
    if not np.isfinite(number) or number <= 0:
        raise RecordingError(
            f"{recording.source or 'recording'} (sidecar): {key} = {value!r} is invalid: expected a positive number [{unit}]"
        )
    return number


def method_available(name: str) -> None:
    """Raise if ``name`` is not a method, or its optional dependency is not installed.

    Raises:
        ValueError: unknown method.
        MissingDependencyError: the extra to install is named in the message.
    """
    if name not in METHOD_NAMES:
        raise ValueError(f"unknown method {name!r}: expected one of {', '.join(METHOD_NAMES)} or 'all'")
    modules, extra = _EXTRAS.get(name, ((), ""))
    missing = [m for m in modules if importlib.util.find_spec(m) is None]
    if missing:
        raise MissingDependencyError(
            f"method {name!r} needs the {extra!r} extra ({', '.join(missing)} not installed): "
            f"pip install 'hillmj[{extra}]'" + ("  (install torch==2.13.0 first)" if extra == "rl" else "")
        )


def check_inputs(
    setup: ReconstructionSetup,
    recording: Recording,
    *,
    alpha: float | str = DEFAULT_ALPHA,
    engine: ForwardModel | None = None,
) -> Prepared:
    """Validate a reconstruction's inputs before anything runs or is written: the regularisation
    weight, the recording against the model (settling time, a passive equilibrium at the MTC
    length) and how much of it any σ ∈ [0, 1] can reach (warns if not all).

    Raises:
        RecordingTooShortError, InvalidRegularisationError, hillmj.NoEquilibriumError: see
            :func:`hillmj.control.reconstruct.prepare`.
    """
    return prepare(setup.muscle, setup.protocol, recording, alpha=_alpha_value(alpha, 1.0), engine=engine)


def _alpha_value(alpha: float | str, placeholder: float) -> float:
    if isinstance(alpha, str):
        if alpha != "auto":
            raise ValueError(f"alpha = {alpha!r} is invalid: expected a positive number or 'auto'")
        return placeholder
    return alpha


@dataclass(frozen=True, eq=False)
class ReconstructionRun:
    """All methods on one recording.

    Attributes:
        results: one :class:`~hillmj.control.ReconstructionResult` per method, in order.
        alpha: the α every method was scored with.
        alpha_choice: how α was chosen (``alpha="auto"``), else None.
        truth_objective: J of the recording's true σ replayed on the same engine (Table 7.1's
            "direct model output" column), when the recording has it.
        truth_output: that replay's output on the grid, or None.
    """

    results: list[ReconstructionResult]
    alpha: float
    alpha_choice: AlphaChoice | None = None
    truth_objective: ObjectiveTerms | None = None
    truth_output: np.ndarray | None = None


METHOD_DEFAULTS: dict[str, dict[str, Any]] = {"ocp": {"sigma0": "coarse"}, "direct": {"sigma0": "coarse"}}
"""Options of the main job that differ from the methods' thesis defaults: the optimisers start
from the coarse-model σ̂ (:func:`hillmj.control.asm.coarse_sigma` says why)."""


def reconstruct(
    recording: Recording,
    setup: ReconstructionSetup,
    methods: list[str] | tuple[str, ...] = METHOD_NAMES,
    *,
    alpha: float | str = DEFAULT_ALPHA,
    engine: ForwardModel | None = None,
    options: dict[str, dict[str, Any]] | None = None,
) -> ReconstructionRun:
    """Run each method on one recording and score it on the same forward model.

    A method that fails numerically (an integration failure or a solver exception) yields a
    result with ``status = "failed"`` and the reason, so that one failure does not lose the
    other methods' results; bad input raises before any method runs.

    Args:
        recording, setup: the recording and its experiment (:func:`setup_for`).
        methods: names from :data:`hillmj.control.RECONSTRUCTORS`.
        alpha: α of the objective, or ``"auto"``: chosen by the discrepancy principle with the
            adjoint method, whose result at that α is then the ``ocp`` result.
        engine: forward model for the replay (default: the reference model).
        options: per-method keyword arguments, e.g. ``{"ocp": {"max_iterations": 50}}``, on top
            of :data:`METHOD_DEFAULTS`.
    """
    for m in methods:
        method_available(m)
    opts = {m: {**METHOD_DEFAULTS.get(m, {}), **(options or {}).get(m, {})} for m in methods}
    prep = check_inputs(setup, recording, alpha=alpha, engine=engine)
    choice = None
    if isinstance(alpha, str):
        ocp_opts = opts.get("ocp", METHOD_DEFAULTS["ocp"])
        choice = discrepancy_alpha(setup.muscle, setup.protocol, recording, engine=prep.engine, **ocp_opts)
        alpha = choice.alpha
    results = []
    for m in methods:
        if m == "ocp" and choice is not None:
            # its cost is the whole search: the α and the σ came out of it together
            results.append(dataclasses.replace(
                choice.result, wall_time_s=choice.wall_time_s,
                message=f"{choice.result.message}; α by the discrepancy principle: {len(choice.trials)} solves "
                        f"in {choice.wall_time_s:.2f} s (the last {choice.result.wall_time_s:.2f} s)"))  # fmt: skip
            continue
        wall0 = time.perf_counter()
        try:
            results.append(
                RECONSTRUCTORS[m](setup.muscle, setup.protocol, recording, alpha=alpha, engine=prep.engine, **opts[m])
            )  # fmt: skip
        except NotImplementedError as exc:
            results.append(_failed(prep, recording, m, "unsupported", str(exc), alpha, time.perf_counter() - wall0))
        except (SimulationError, FloatingPointError, RuntimeError, np.linalg.LinAlgError) as exc:
            msg = f"{type(exc).__name__}: {exc}"
            results.append(_failed(prep, recording, m, "failed", msg, alpha, time.perf_counter() - wall0))
    y_truth, truth = evaluate_truth(prep.engine, recording, prep.target, alpha, prep.output_scale)
    return ReconstructionRun(results, float(alpha), choice, truth, y_truth)


def _failed(
    prep: Prepared, recording: Recording, method: str, status: str, message: str, alpha: float, wall: float
) -> ReconstructionResult:
    nan = np.full(prep.t.shape, np.nan)
    return ReconstructionResult(
        method=method,
        mode="isometric" if prep.output_name == "force_N" else "concentric",
        t=prep.t,
        sigma=nan,
        output_name=prep.output_name,
        output=nan,
        target=prep.target,
        objective=ObjectiveTerms(np.nan, np.nan, np.nan, alpha, prep.output_scale),
        output_rmse=float("nan"),
        sigma_rmse=None,
        iterations=0,
        n_model_evaluations=0,
        wall_time_s=wall,
        status=status,
        message=message,
        log=(),
        internal_objective=float("nan"),
        engine=getattr(prep.engine, "name", type(prep.engine).__name__),
        achievable=prep.achievable,
        noise_std=prep.noise_std,
    )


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
    from .equilibrium import find_equilibrium

    return float(find_equilibrium(muscle, l_mtc, high).f_mtc - find_equilibrium(muscle, l_mtc, low).f_mtc)


def saturation_sigma(muscle: Muscle, l_mtc: float, fraction: float = 0.99) -> float:
    """The smallest constant σ whose isometric equilibrium force at ``l_mtc`` reaches
    ``fraction`` of the active range F(σ = 1) - F(σ = 0).

    Above it σ hardly changes the force, so a reconstruction cannot tell σ from 1 and the
    regularisation settles near it. With Hatze activation it falls with length (the activity
    saturates earlier at long CE lengths): 0.97 at 0.85 l_ref but 0.59 at 1.10 l_ref for
    Model 5b (99 %); with Zajac (ch7_zajac) it is 0.98-1.0 everywhere.
    """
    from .equilibrium import find_equilibrium

    if not 0.0 < fraction < 1.0:
        raise ValueError(f"fraction = {fraction!r} is invalid: expected a number in (0, 1)")
    sig = np.linspace(0.0, 1.0, 101)
    force = np.array([find_equilibrium(muscle, l_mtc, float(x)).f_mtc for x in sig])
    reached = force >= force[0] + fraction * (force[-1] - force[0])
    return float(sig[int(np.argmax(reached))])
