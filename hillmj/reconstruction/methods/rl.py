"""The reinforcement-learning baseline as a reconstruction method: a trained policy tracks the
recording in its Gymnasium environment, and the σ(t) it applies is the reconstruction.

Unlike the optimisers, the policy never sees the whole recording: it acts every control
interval (10 ms) on the current output and the next ``lookahead`` of the target, so its σ is
piecewise constant and lags where the target changes quickly. It is scored like every other
method (:func:`hillmj.reconstruction.problem.finish`).

Requires the ``rl`` extra (stable-baselines3 and torch).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ...params import Muscle
from ...recordings import Recording
from ...rl import BUNDLED_POLICIES, ENV_IDS, bundled_policy, fine_tune, load_policy, policy_stimulation
from ..engines import ForwardModel
from ..muscle_ocp import ISOMETRIC
from ..problem import ReconstructionResult, finish, prepare

__all__ = ["reconstruct_rl", "BUNDLED_POLICIES"]  # BUNDLED_POLICIES: hillmj.rl's, re-exported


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
    seed: int = 0,
) -> ReconstructionResult:
    """σ(t) applied by a trained PPO policy tracking the recording.

    Args:
        muscle, protocol, recording: as for :func:`~hillmj.reconstruction.methods.ocp.reconstruct_ocp`.
        alpha: α of the reported objective (the policy does not use it).
        policy: a saved policy file (default: the bundled policy for the experiment).
        output_scale, engine: as for :func:`~hillmj.reconstruction.methods.ocp.reconstruct_ocp`.
        fine_tune_steps: environment steps of PPO training on this recording before the
            episode (:func:`hillmj.rl.fine_tune`; 0, the default: none, the policy as shipped).
        seed: seed of the fine-tuning.

    Returns:
        A :class:`ReconstructionResult` with ``iterations = 0`` (one deterministic episode)
        and ``n_model_evaluations`` = the environment steps.
    """
    prep = prepare(muscle, protocol, recording, alpha=alpha, output_scale=output_scale, engine=engine)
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
    tuned = ""
    if fine_tune_steps:
        model, _ = fine_tune(model, recording, fine_tune_steps, ENV_IDS[mode], env_kwargs, seed=seed)
        tuned = f", fine-tuned {model.num_timesteps} steps on the recording"
    t_ctrl, sigma_ctrl, _ = policy_stimulation(model, recording, ENV_IDS[mode], env_kwargs)
    # σ[k] is held over [t_ctrl[k], t_ctrl[k+1]); the last value to the end of the recording
    index = np.clip(np.searchsorted(t_ctrl, prep.t + 1e-12, side="right") - 1, 0, len(sigma_ctrl) - 1)
    sigma = np.asarray(sigma_ctrl, float)[index]
    wall = time.perf_counter() - wall0
    dt = float(t_ctrl[1] - t_ctrl[0])
    return finish(
        prep,
        recording,
        method="rl",
        sigma=sigma,
        iterations=0,
        n_model_evaluations=len(sigma_ctrl) + (int(model.num_timesteps) if fine_tune_steps else 0),
        wall_time_s=wall,
        status="completed",
        message=f"one deterministic episode of policy {policy or BUNDLED_POLICIES[mode]}, control interval {dt * 1e3:.0f} ms{tuned}",
        log=(),
        internal_objective=float("nan"),
        details={"control_times": t_ctrl, "control_sigma": sigma_ctrl},
    )
