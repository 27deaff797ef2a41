"""The main job: reconstruct the neural stimulation behind a recorded force or length with
several methods and score them alike.

Methods (:data:`hillmj.reconstruction.registry.RECONSTRUCTORS`):

=========  ==================================================================================
``ocp``    indirect optimal control (discrete adjoint, Gauss-Newton; thesis Ch 7)
``asm``    aggressive space mapping with a coarse surrogate (thesis Ch 9)
``direct`` direct collocation with CasADi + IPOPT (the thesis' PROPT comparator; isometric)
``rl``     the shipped PPO policy tracking the recording (the Gymnasium baseline)
``ocp_tv`` the adjoint method with a total-variation penalty instead of α∫σ² (on request)
=========  ==================================================================================

Whatever a method optimises internally, its σ(t) is replayed on one forward model (the
reference model by default, or the MuJoCo rig) on the recording's grid and scored with the
objective of thesis Eq 7.18, J = ½∫((y - ȳ)/y_scale)² dt + α/2 ∫σ² dt (y_scale 1 N for forces,
0.1 mm for lengths), the output RMSE and, when the recording's truth is known, the σ RMSE
(:class:`hillmj.reconstruction.ReconstructionResult`).

:func:`reconstruct` runs the methods on one recording. ``hillmj reconstruct`` runs them on
several: :func:`prepare_jobs` reads and checks every recording before any work starts,
:func:`run_job` runs one, and :mod:`hillmj.reconstruction.report` writes the results.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..recordings import Recording, bundled_recordings, read_recording
from ..simulate import SimulationError
from .engines import ForwardModel, forward_model
from .errors import reach_warnings
from .experiment import ReconstructionSetup, muscle_for, setup_for
from .methods.ocp import AlphaChoice, discrepancy_alpha
from .muscle_ocp import MODE_NAMES
from .problem import ObjectiveTerms, Prepared, ReconstructionResult, evaluate_truth, internal_grid, prepare
from .registry import DEFAULT_METHODS, RECONSTRUCTORS, method_available

__all__ = [
    "check_inputs",
    "reconstruct",
    "ReconstructionRun",
    "RecordingJob",
    "recording_files",
    "prepare_jobs",
    "run_job",
    "video_job",
    "METHOD_DEFAULTS",
    "ASM_DEFAULTS",
    "DEFAULT_ALPHA",
]

DEFAULT_ALPHA = "auto"
"""α of ``hillmj reconstruct``: ``"auto"`` chooses it per recording by the discrepancy principle
(:func:`hillmj.reconstruction.methods.ocp.discrepancy_alpha`). No fixed α serves all the bundled
recordings: the thesis' α = 0.1 (Ch 7) biases a full stimulation low (σ RMSE 0.12, force RMSE
1.6× the noise at l_ref), α = 1e-3 fits the noise with oscillating σ at sub-maximal plateaus
(σ RMSE 0.19); the discrepancy principle gives 0.07 and 0.02 there. It cannot help where σ is
not identifiable: at 1.06-1.10 l_ref Model 5b's force saturates from σ ≈ 0.6, and σ RMSE stays
0.10-0.13 whatever the α (:func:`hillmj.reconstruction.scoring.saturation_sigma`)."""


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
            :func:`hillmj.reconstruction.problem.prepare`.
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
        results: one :class:`~hillmj.reconstruction.problem.ReconstructionResult` per method, in order.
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


ASM_DEFAULTS: dict[str, dict[str, Any]] = {
    "model": {"coarse": "model", "fine_tol": "noise", "max_iterations": 8},
    "linear": {"coarse": "linear", "fine_tol": "noise", "max_iterations": 30},
    "static": {"coarse": "static", "fine_tol": "noise", "max_iterations": 30},
}
"""The main job's ASM by coarse model (``hillmj reconstruct --asm-coarse``). ``"model"`` (the
default): the reference model on a coarser grid (:class:`~hillmj.reconstruction.coarse.GridCoarseModel`),
8 Broyden steps at most (each one a coarse Gauss-Newton solve). ``"linear"``: the thesis' coarse
models (Ch 9.2), which on Hatze's saturating activation stall at up to 64 × the noise (issue 15).
Every variant stops on the fine output's misfit, 1.4 × the estimated noise (FINE_TOL_NOISE), not on the coarse residual,
which the thesis' lift model meets at 12 × the noise."""

METHOD_DEFAULTS: dict[str, dict[str, Any]] = {"ocp": {"sigma0": "coarse"}, "direct": {"sigma0": "coarse"},
                                              "asm": ASM_DEFAULTS["model"]}  # fmt: skip
"""Options of the main job that differ from the methods' thesis defaults: the optimisers start
from the coarse-model σ̂ (:func:`hillmj.reconstruction.coarse.coarse_sigma` says why); ASM uses
the reference model on a coarser grid as its coarse model and stops on its fine output's misfit
(:data:`ASM_DEFAULTS`)."""


def reconstruct(
    recording: Recording,
    setup: ReconstructionSetup,
    methods: list[str] | tuple[str, ...] = DEFAULT_METHODS,
    *,
    alpha: float | str = DEFAULT_ALPHA,
    engine: ForwardModel | None = None,
    options: dict[str, dict[str, Any]] | None = None,
    on_method: Callable[[int, str], None] | None = None,
) -> ReconstructionRun:
    """Run each method on one recording and score it on the same forward model.

    A method that fails numerically (an integration failure or a solver exception) yields a
    result with ``status = "failed"`` and the reason, so that one failure does not lose the
    other methods' results; bad input raises before any method runs.

    Args:
        recording, setup: the recording and its experiment (:func:`setup_for`).
        methods: names from :data:`hillmj.reconstruction.registry.RECONSTRUCTORS`.
        alpha: α of the objective, or ``"auto"``: chosen by the discrepancy principle with the
            adjoint method, whose result at that α is then the ``ocp`` result.
        engine: forward model for the replay (default: the reference model).
        options: per-method keyword arguments, e.g. ``{"ocp": {"max_iterations": 50}}``, on top
            of :data:`METHOD_DEFAULTS`.
        on_method: called as ``on_method(k, name)`` when the k-th method starts (a progress bar).
    """
    for m in methods:
        method_available(m)
    opts = {m: {**METHOD_DEFAULTS.get(m, {}), **(options or {}).get(m, {})} for m in methods}
    prep = check_inputs(setup, recording, alpha=alpha, engine=engine)
    choice = None
    if isinstance(alpha, str):
        if on_method is not None:
            on_method(methods.index("ocp") if "ocp" in methods else 0, "α search")
        ocp_opts = opts.get("ocp", METHOD_DEFAULTS["ocp"])
        choice = discrepancy_alpha(setup.muscle, setup.protocol, recording, engine=prep.engine, **ocp_opts)
        alpha = choice.alpha
    results = []
    for k, m in enumerate(methods):
        if on_method is not None:
            on_method(k, m)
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
    y_truth, truth = evaluate_truth(prep.engine, recording, prep.target, alpha, prep.output_scale, prep)
    return ReconstructionRun(results, float(alpha), choice, truth, y_truth)


def _failed(
    prep: Prepared, recording: Recording, method: str, status: str, message: str, alpha: float, wall: float
) -> ReconstructionResult:
    nan = np.full(prep.sample_t.shape, np.nan)
    return ReconstructionResult(
        method=method,
        mode=MODE_NAMES[prep.mode],
        t=prep.sample_t,
        sigma=nan,
        output_name=prep.output_name,
        output=nan,
        target=prep.sample_target,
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
        noise=prep.noise,
    )


# ------------------------------------------------------------------------------------------
# several recordings


@dataclass(frozen=True, eq=False)
class RecordingJob:
    """One recording of a job, checked and ready to run.

    Attributes:
        stem: the recording's name (its file stem).
        recording, setup: the recording and its experiment (:func:`setup_for`).
        warnings: the texts of the warnings its input check raised (target partly out of reach).
        run: its :class:`ReconstructionRun` once :func:`run_job` ran it, else None.
    """

    stem: str
    recording: Recording
    setup: ReconstructionSetup
    warnings: tuple[str, ...] = ()
    run: ReconstructionRun | None = None


def recording_files(source: str | Path | None = None, bundled: str | None = None) -> list[Path]:
    """The recording CSVs of a job: a bundled set (:func:`hillmj.recordings.bundled_recordings`),
    every ``*.csv`` in a directory, or one file.

    Raises:
        ValueError: an empty directory; FileNotFoundError: a file that does not exist.
    """
    if bundled:
        return bundled_recordings(bundled)
    src = Path(source)
    if src.is_dir():
        files = sorted(src.glob("*.csv"))
        if not files:
            raise ValueError(f"no recordings (*.csv) in {src}")
        return files
    if not src.is_file():
        raise FileNotFoundError(f"recording {src} does not exist")
    return [src]


def prepare_jobs(
    files: Sequence[str | Path],
    *,
    preset: str | None = None,
    activation: str | None = None,
    overrides: dict[str, Any] | None = None,
    parameters: dict[str, float] | None = None,
    parameters_origin: str = "parameters",
    mode: str | None = None,
    l_mtc: float | None = None,
    mass: float | None = None,
    alpha: float | str = DEFAULT_ALPHA,
    noise_sd: float | None = None,
) -> list[RecordingJob]:
    """Read every recording, resolve its experiment (the arguments, else its sidecar:
    :func:`muscle_for`, :func:`setup_for`) and check it against the model (:func:`check_inputs`),
    so that a bad input anywhere raises before any reconstruction runs. ``parameters`` are a
    parameter file's values (named ``parameters_origin`` in errors), applied before ``overrides``.
    ``noise_sd`` (the option ``--noise-sd``, output units) replaces every recording's estimated
    noise level."""
    if noise_sd is not None and not (math.isfinite(noise_sd) and noise_sd > 0):
        raise ValueError(f"--noise-sd {noise_sd!r} is invalid: expected the recording's noise SD > 0 (N or m)")
    jobs = []
    for f in files:
        rec = read_recording(f)
        if noise_sd is not None:
            rec = rec.with_meta(noise_sd=float(noise_sd), noise_sd_from="--noise-sd")
        muscle = muscle_for(rec, preset, activation, parameters, parameters_origin, **(overrides or {}))
        setup = setup_for(rec, muscle, mode=mode, l_mtc=l_mtc, mass=mass)
        _, texts = reach_warnings(check_inputs, setup, rec, alpha=alpha)
        jobs.append(RecordingJob(Path(f).stem, rec, setup, rec.warnings + tuple(texts)))
    return jobs


def run_job(
    job: RecordingJob,
    methods: Sequence[str],
    *,
    alpha: float | str = DEFAULT_ALPHA,
    engine: str = "reference",
    engine_options: dict[str, Any] | None = None,
    on_method: Callable[[int, str], None] | None = None,
    options: dict[str, dict[str, Any]] | None = None,
) -> RecordingJob:
    """``job`` with its :class:`ReconstructionRun`: every method on the recording, replayed and
    scored on the forward model ``engine`` (:func:`hillmj.reconstruction.engines.forward_model`);
    the warnings are those of :attr:`RecordingJob.warnings` (reported by the caller); ``options``
    as :func:`reconstruct`'s."""
    setup = job.setup
    grid = internal_grid(job.recording.t)[0]
    model = forward_model(engine, setup.muscle, setup.protocol, grid, **(engine_options or {}))
    run, _ = reach_warnings(reconstruct, job.recording, setup, list(methods), alpha=alpha, engine=model,
                            on_method=on_method, options=options)  # fmt: skip
    return dataclasses.replace(job, run=run)


def video_job(jobs: Sequence[RecordingJob], stem: str | None = None) -> RecordingJob:
    """The recording whose best reconstruction is filmed: ``stem``, by default the first."""
    if stem is None:
        return jobs[0]
    for j in jobs:
        if j.stem == stem:
            return j
    raise ValueError(f"--video-of {stem!r} is not among the recordings ({', '.join(j.stem for j in jobs)})")
