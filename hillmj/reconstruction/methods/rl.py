"""The reinforcement-learning baseline as a reconstruction method: a trained policy tracks the
recording in its Gymnasium environment, and the σ(t) it applies is the reconstruction.

Unlike the optimisers, the policy never sees the whole recording: it acts every control
interval (the policy's own, 10 ms by default) on the current output, its recent tracking
errors (if it was trained with them) and the next ``lookahead`` of the target, so its σ is
piecewise constant. On request (``fine_tune_steps``) the policy is first fine-tuned on the
recording's own episode within that budget of environment steps. It is scored like every other
method (:func:`hillmj.reconstruction.problem.finish`).

Requires the ``rl`` extra (stable-baselines3 and torch).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ...params import Muscle
from ...recordings import Recording
from ...rl import (
    BUNDLED_POLICIES,
    ENV_IDS,
    ARSConfig,
    bundled_policy,
    fine_tune,
    fine_tune_ars,
    load_policy,
    policy_stimulation,
)
from ..engines import ForwardModel
from ..muscle_ocp import ISOMETRIC, PRESCRIBED
from ..problem import ReconstructionResult, finish, prepare

__all__ = [
    "reconstruct_rl",
    "held_on_grid",
    "BUNDLED_POLICIES",
    "FINE_TUNE_METHODS",
    "FINE_TUNE_BUDGET",
]  # BUNDLED_POLICIES: hillmj.rl's, re-exported

FINE_TUNE_METHODS = ("ars", "ppo")
"""How :func:`reconstruct_rl` fine-tunes a policy on the recording when given a budget."""

FINE_TUNE_BUDGET = 82_000
"""The fine-tuning budget [environment steps] of issue 15's bar and of ``make demo``: 30 ARS
iterations on an isometric recording (10 ms control), 48 on the lift (5 ms); 27-37 s per
recording on one core."""


def held_on_grid(t_ctrl: np.ndarray, sigma_ctrl: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The policy's σ, held over each control interval, as samples on the recording grid ``t``.

    σ[k] is held on [t_ctrl[k], t_ctrl[k+1]), the last value to the end of the recording. The
    engines interpolate σ linearly between samples, so a held value copied onto the samples
    would move every switch on a sample half a sample interval early (1 ms at 500 Hz); each
    sample is instead the held σ averaged over the sample's cell (the midpoints to its neighbours), so a
    switch on a sample becomes a ramp centred on it and the area under σ is kept.
    """
    t_ctrl = np.asarray(t_ctrl, dtype=float)
    values = np.asarray(sigma_ctrl, dtype=float)
    t = np.asarray(t, dtype=float)
    edges = np.append(t_ctrl, max(float(t[-1]), float(t_ctrl[-1])) + 1.0)
    area = np.concatenate([[0.0], np.cumsum(values * np.diff(edges))])

    def integral(x):
        x = np.clip(x, edges[0], edges[-1])
        k = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, len(values) - 1)
        return area[k] + values[k] * (x - edges[k])

    mid = 0.5 * (t[1:] + t[:-1])
    lo, hi = np.concatenate([[t[0]], mid]), np.concatenate([mid, [t[-1]]])
    return (integral(hi) - integral(lo)) / (hi - lo)


def reconstruct_rl(
    muscle: Muscle,
    protocol,
    recording: Recording,
    *,
    alpha: float = 0.1,
    policy: str | Path | None = None,
    output_scale: float | None = None,
    engine: ForwardModel | None = None,
    fine_tune_steps: int = 0,
    fine_tune_method: str = "ars",
    ars: ARSConfig | None = None,
    seed: int = 0,
) -> ReconstructionResult:
    """σ(t) applied by a trained PPO policy tracking the recording.

    Args:
        muscle, protocol, recording: as for :func:`~hillmj.reconstruction.methods.ocp.reconstruct_ocp`.
        alpha: α of the reported objective (the policy does not use it).
        policy: a saved policy file (default: the bundled policy for the experiment).
        output_scale, engine: as for :func:`~hillmj.reconstruction.methods.ocp.reconstruct_ocp`.
        fine_tune_steps: budget in environment steps of fine-tuning the policy on this
            recording before the episode (0, the default: none, the policy as shipped).
        fine_tune_method: ``"ars"`` (the default: augmented random search on the policy's action
            layer, :func:`hillmj.rl.fine_tune_ars`) or ``"ppo"`` (continued PPO training,
            :func:`hillmj.rl.fine_tune`).
        ars: the settings of ARS fine-tuning (default :class:`hillmj.rl.ARSConfig`).
        seed: seed of the fine-tuning.

    Returns:
        A :class:`ReconstructionResult` with ``iterations`` = the ARS iterations (0 without
        fine-tuning or with PPO: one deterministic episode) and ``n_model_evaluations`` = the
        environment steps, fine-tuning included.
    """
    prep = prepare(muscle, protocol, recording, alpha=alpha, output_scale=output_scale, engine=engine)
    if prep.mode == PRESCRIBED:
        raise NotImplementedError(
            "the RL policies were trained on an isometric and a lifting environment; no environment moves the MTC "
            "along a recorded length, so a prescribed recording has no policy (use ocp, direct or asm)"
        )
    mode = "isometric" if prep.mode == ISOMETRIC else "concentric"
    wall0 = time.perf_counter()
    model = load_policy(policy) if policy is not None else bundled_policy(BUNDLED_POLICIES[mode])
    options: dict = {"l_mtc": protocol.initial_length(muscle)}
    if mode == "concentric":
        options["mass"] = protocol.mass
    env_kwargs = {
        "preset": muscle.name,
        "activation": muscle.variant,
        "muscle_parameters": dict(zip(muscle.parameter_names, muscle.to_array().tolist())),
        # the bundled policies were trained on the reference backend
        "backend": "reference",
        "protocol_options": options,
    }
    if fine_tune_steps < 0:
        raise ValueError(f"fine_tune_steps = {fine_tune_steps!r} is invalid: expected >= 0 environment steps")
    if fine_tune_method not in FINE_TUNE_METHODS:
        raise ValueError(
            f"fine_tune_method = {fine_tune_method!r} is invalid: expected one of {', '.join(FINE_TUNE_METHODS)}"
        )
    tuned, iterations, spent = "", 0, 0
    if fine_tune_steps and fine_tune_method == "ppo":
        model, _ = fine_tune(model, recording, fine_tune_steps, ENV_IDS[mode], env_kwargs, seed=seed)
        spent = int(model.num_timesteps)
        tuned = f", fine-tuned by PPO {spent} steps on the recording"
    elif fine_tune_steps:
        model, tuning = fine_tune_ars(
            model, recording, fine_tune_steps, ENV_IDS[mode], env_kwargs, ars or ARSConfig(), seed=seed
        )
        iterations, spent = tuning.iterations, tuning.timesteps
        tuned = (f", fine-tuned by ARS on the recording: {tuning.iterations} iterations, {tuning.timesteps} steps, "
                 f"return {tuning.returns[0]:.3g} -> {max(tuning.returns):.3g}")  # fmt: skip
    t_ctrl, sigma_ctrl, _ = policy_stimulation(model, recording, ENV_IDS[mode], env_kwargs)
    sigma = held_on_grid(t_ctrl, sigma_ctrl, prep.t)
    wall = time.perf_counter() - wall0
    dt = float(t_ctrl[1] - t_ctrl[0])
    return finish(
        prep,
        recording,
        method="rl",
        sigma=sigma,
        iterations=iterations,
        n_model_evaluations=len(sigma_ctrl) + spent,
        wall_time_s=wall,
        status="completed",
        message=f"one deterministic episode of policy {policy or BUNDLED_POLICIES[mode]}, control interval {dt * 1e3:.0f} ms{tuned}",
        log=(),
        internal_objective=float("nan"),
        details={"control_times": t_ctrl, "control_sigma": sigma_ctrl},
    )
