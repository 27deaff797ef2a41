"""Reconstruct the neural stimulation behind a recorded force or length, and score it.

Methods (each maps a :class:`~hillmj.recordings.Recording` to σ(t)):

=========  ==================================================================================
``ocp``    indirect optimal control (adjoint gradient, thesis Ch 7)
``asm``    aggressive space mapping with a coarse surrogate (thesis Ch 9)
``direct`` direct collocation with CasADi + IPOPT (the thesis' PROPT comparator)
``rl``     the shipped PPO policy tracking the recording (the Gymnasium baseline)
=========  ==================================================================================

Whatever a method optimises internally, every σ(t) is scored the same way: the reference
model is simulated with it on the recording's time grid and compared with the recording,
giving the objective J = ½∫(y - ȳ)² dt + α/2 ∫σ² dt (thesis Eq 7.18; y is F_MTC [N] or l_MTC [m]),
the output RMSE, and — when the recording's truth is known — the σ RMSE.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .params import Muscle
from .presets import load_muscle
from .protocols import Concentric, Isometric
from .recordings import Recording, RecordingError
from .simulate import simulate
from .stimulation import Stimulation

__all__ = [
    "METHODS",
    "Reconstruction",
    "MethodOutput",
    "ReconstructionSetup",
    "setup_for",
    "evaluate_sigma",
    "reconstruct",
    "method_available",
]


@dataclass(frozen=True)
class ReconstructionSetup:
    """The experiment a recording comes from, resolved from its metadata and options."""

    muscle: Muscle
    mode: str  # "isometric" or "concentric"
    protocol: Isometric | Concentric
    alpha: float


@dataclass(frozen=True)
class MethodOutput:
    """What a method returns before scoring: σ on its own grid (held piecewise linear)."""

    t: np.ndarray
    sigma: np.ndarray
    iterations: int | None = None
    status: str = "success"
    message: str = ""
    extra: dict[str, Any] = field(default_factory=dict)
    hold: str = "linear"  # how σ between its samples is meant: "linear" or "zero_order"


@dataclass(frozen=True)
class Reconstruction:
    """A scored reconstruction.

    Attributes:
        method: method name.
        t: the recording's times [s].
        sigma: reconstructed σ on ``t``.
        output: reference-model output under ``sigma`` on ``t`` (F_MTC [N] or l_MTC [m]).
        objective: ``tracking`` = ½∫(y-ȳ)², ``regularisation`` = α/2∫σ², ``total``.
        output_rmse: RMS of y - ȳ (same unit as the output).
        sigma_rmse: RMS of σ - σ_true, or None without truth.
        iterations, wall_time_s, status, message: how the method ran.
        extra: method-specific details (iteration log, ...).
    """

    method: str
    t: np.ndarray
    sigma: np.ndarray
    output: np.ndarray
    objective: dict[str, float]
    output_rmse: float
    sigma_rmse: float | None
    iterations: int | None
    wall_time_s: float
    status: str
    message: str
    extra: dict[str, Any] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        """JSON-ready numbers (no arrays)."""
        return {
            "objective": self.objective,
            "output_rmse": self.output_rmse,
            "sigma_rmse": self.sigma_rmse,
            "iterations": self.iterations,
            "wall_time_s": self.wall_time_s,
            "status": self.status,
            "message": self.message,
        }


def setup_for(
    recording: Recording,
    *,
    mode: str | None = None,
    preset: str | None = None,
    activation: str | None = None,
    l_mtc: float | None = None,
    mass: float | None = None,
    alpha: float = 1e-3,
) -> ReconstructionSetup:
    """Resolve muscle and protocol from options, falling back to the recording's sidecar.

    Raises:
        RecordingError: if the mode, MTC length or mass cannot be determined.
        ValueError: for an unknown preset or activation, or α <= 0.
    """
    meta = recording.meta
    mode = mode or meta.get("mode") or ("isometric" if recording.force is not None else "concentric")
    if mode not in ("isometric", "concentric"):
        raise RecordingError(f"{recording.source}: mode {mode!r} is invalid: expected 'isometric' or 'concentric'")
    if not (np.isfinite(alpha) and alpha > 0):
        raise ValueError(f"alpha = {alpha!r} is invalid: expected a positive regularisation weight")
    muscle = load_muscle(preset or meta.get("preset", "piglet_soleus"), activation=activation or meta.get("activation"))
    _output_for(recording, mode)  # the tracked column must exist
    t_span = (float(recording.t[0]), float(recording.t[-1]))
    length = l_mtc if l_mtc is not None else meta.get("l_mtc")
    rel = meta.get("l_mtc_rel")
    if mode == "isometric":
        if length is None and rel is None:
            raise RecordingError(
                f"{recording.source}: the MTC length is unknown; pass --l-mtc or add l_mtc to the sidecar"
            )
        proto: Isometric | Concentric = (
            Isometric(l_mtc=float(length), t_span=t_span)
            if length is not None
            else Isometric(l_mtc_rel=float(rel), t_span=t_span)
        )
    else:
        m = mass if mass is not None else meta.get("mass")
        if m is None:
            raise RecordingError(
                f"{recording.source}: the lifted mass is unknown; pass --mass-kg or add mass to the sidecar"
            )
        if length is None and rel is None:
            length = float(recording.l_mtc[0])  # the mass rests on the table at the start
        proto = (
            Concentric(mass=float(m), l_mtc=float(length), t_span=t_span)
            if length is not None
            else Concentric(mass=float(m), l_mtc_rel=float(rel), t_span=t_span)
        )
    return ReconstructionSetup(muscle, mode, proto, float(alpha))


def _output_for(recording: Recording, mode: str) -> np.ndarray:
    col = recording.force if mode == "isometric" else recording.l_mtc
    if col is None:
        need = "force_N" if mode == "isometric" else "l_mtc_m"
        raise RecordingError(f"{recording.source}: a {mode} reconstruction needs a {need} column")
    return col


def evaluate_sigma(
    setup: ReconstructionSetup, recording: Recording, out: MethodOutput, method: str, wall: float
) -> Reconstruction:
    """Score a method's σ(t) by simulating the reference model with it (see module docstring)."""
    t = recording.t
    ybar = _output_for(recording, setup.mode)
    sig_t = np.asarray(out.t, float)
    sig = np.clip(np.asarray(out.sigma, float), 0.0, 1.0)
    stim = Stimulation.samples(sig_t, sig, hold="zero_order" if out.hold == "zero_order" else "linear")
    proto = dataclasses.replace(setup.protocol, stimulation=stim)
    res = simulate(setup.muscle, proto, t_eval=t, throw=False)
    sigma_t = np.asarray(stim(t), float)
    if not res.success:
        nan = float("nan")
        return Reconstruction(method, t, sigma_t, np.full_like(t, np.nan), {"tracking": nan, "regularisation": nan, "total": nan},
                              nan, None, out.iterations, wall, "failed", f"{out.message}; replay failed: {res.message}", dict(out.extra))  # fmt: skip
    y = res.F_MTC if setup.mode == "isometric" else res.l_MTC
    tracking = 0.5 * float(np.trapezoid((y - ybar) ** 2, t))
    reg = 0.5 * setup.alpha * float(np.trapezoid(sigma_t**2, t))
    s_rmse = float(np.sqrt(np.mean((sigma_t - recording.sigma) ** 2))) if recording.sigma is not None else None
    return Reconstruction(
        method=method,
        t=t,
        sigma=sigma_t,
        output=y,
        objective={"tracking": tracking, "regularisation": reg, "total": tracking + reg},
        output_rmse=float(np.sqrt(np.mean((y - ybar) ** 2))),
        sigma_rmse=s_rmse,
        iterations=out.iterations,
        wall_time_s=wall,
        status=out.status,
        message=out.message,
        extra=dict(out.extra),
    )


# ------------------------------------------------------------------------------------------
# methods


def _rl(setup: ReconstructionSetup, recording: Recording, options: dict[str, Any]) -> MethodOutput:
    from .rl import bundled_policy, load_policy, policy_stimulation

    name = "ppo_isometric" if setup.mode == "isometric" else "ppo_concentric"
    path = options.get("policy")
    model = load_policy(path) if path else bundled_policy(name)
    env_id = "HillIsometric-v0" if setup.mode == "isometric" else "HillConcentric-v0"
    muscle = setup.muscle
    kwargs = {"preset": muscle.name, "activation": muscle.variant}
    if setup.mode == "concentric":
        kwargs["protocol_options"] = {"mass": setup.protocol.mass, "l_mtc": setup.protocol.initial_length(muscle)}
    else:
        kwargs["protocol_options"] = {"l_mtc": setup.protocol.initial_length(muscle)}
    t, sigma, _ = policy_stimulation(model, recording, env_id, kwargs)
    # σ[k] is held over [t[k], t[k+1]): append the end of the last interval
    dt = t[1] - t[0]
    return MethodOutput(np.append(t, t[-1] + dt), np.append(sigma, sigma[-1]), None, "success",
                        f"policy {path or name}, control interval {dt * 1e3:.0f} ms", hold="zero_order")  # fmt: skip


METHODS: dict[str, Callable[[ReconstructionSetup, Recording, dict[str, Any]], MethodOutput]] = {"rl": _rl}
"""Method name -> function(setup, recording, options) -> MethodOutput (see the module docstring)."""

_REQUIRES = {"rl": ("stable_baselines3", "rl"), "direct": ("casadi", "direct")}


def method_available(name: str) -> None:
    """Raise ImportError naming the extra to install if a method's optional dependency is missing."""
    if name not in METHODS:
        raise ValueError(f"unknown method {name!r}: expected one of {', '.join(sorted(METHODS))} or 'all'")
    if name in _REQUIRES:
        module, extra = _REQUIRES[name]
        import importlib.util

        if importlib.util.find_spec(module) is None:
            raise ImportError(
                f"method {name!r} needs the {extra!r} extra ({module} is not installed): pip install 'hillmj[{extra}]'"
            )


def reconstruct(
    recording: Recording,
    methods: list[str],
    setup: ReconstructionSetup,
    options: dict[str, dict[str, Any]] | None = None,
) -> list[Reconstruction]:
    """Run and score each method on one recording."""
    options = options or {}
    for m in methods:
        method_available(m)
    results = []
    for m in methods:
        t0 = time.perf_counter()
        try:
            out = METHODS[m](setup, recording, options.get(m, {}))
        except (RuntimeError, FloatingPointError) as exc:
            out = MethodOutput(recording.t, np.zeros_like(recording.t), None, "failed", f"{type(exc).__name__}: {exc}")
        results.append(evaluate_sigma(setup, recording, out, m, time.perf_counter() - t0))
    return results
