"""A stable-baselines3 agent as a controller baseline on the tracking environments.

Algorithm: **PPO** (clipped policy gradient, Schulman et al. 2017) with a small MLP. Why PPO
rather than SAC: an environment step costs tens of microseconds here, so on-policy sample
inefficiency is cheap while PPO's clipped updates are robust to the reward scale and it
parallelises naturally over vectorised environments (one per core); the deterministic
policy mean gives a smooth σ(t) for evaluation and reconstruction.

This module is the one home of the RL baseline: training, evaluation, the bundled policies and
the σ(t) a policy applies; :mod:`hillmj.reconstruction.methods.rl` runs it as a reconstruction
method, scored like the others. Everything here is seeded. Training writes checkpoints through :class:`hillmj.io.OutputDir`,
so an existing file is never overwritten without ``force``.

Requires the ``rl`` extra (``pip install torch==2.13.0`` first, then ``hillmj[rl]``).
"""

from __future__ import annotations

import contextlib
import functools
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .io import OutputDir
from .recordings import Recording

__all__ = [
    "PPO_HYPERPARAMETERS",
    "TrainConfig",
    "TrainResult",
    "EpisodeScore",
    "Evaluation",
    "make_vec_env",
    "VEC_ENVS",
    "ENV_IDS",
    "BUNDLED_POLICIES",
    "bundled_policy_names",
    "policy_environment",
    "train",
    "evaluate",
    "MyoSuiteEvaluation",
    "evaluate_myosuite",
    "is_myosuite_id",
    "MYOSUITE_ELBOW_ID",
    "MYOSUITE_ELBOW_POLICIES",
    "myosuite_table",
    "load_policy",
    "bundled_policy",
    "policy_stimulation",
    "OBSERVATION_KWARGS",
    "fine_tune",
    "ARSConfig",
    "ARSResult",
    "fine_tune_ars",
]

PPO_HYPERPARAMETERS: dict[str, Any] = {
    "n_steps": 1024,  # per environment: 6.4 isometric episodes of 160 steps
    "batch_size": 256,
    "n_epochs": 10,
    "learning_rate": 3e-4,
    "gamma": 0.99,
    "gae_lambda": 0.95,
    "clip_range": 0.2,
    "ent_coef": 0.0,
    "vf_coef": 0.5,
    "max_grad_norm": 0.5,
    "policy_kwargs": {"net_arch": {"pi": [64, 64], "vf": [64, 64]}},
}
"""PPO settings (SB3 defaults except the rollout and batch sizes, sized for 160-step episodes)."""


def _require_sb3():
    try:
        import stable_baselines3  # noqa: F401
        import torch  # noqa: F401
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise ImportError(
            f"the RL baseline needs the 'rl' extra ({exc.name} is missing): "
            "pip install torch==2.13.0 && pip install 'hillmj[rl]'"
        ) from None


VEC_ENVS = ("subproc", "dummy")
"""Ways to run parallel environments: one worker process each, or in turn in the trainer's process."""

ENV_IDS = {"isometric": "HillIsometric-v0", "concentric": "HillConcentric-v0"}
"""The tracking environment of each experiment a policy can reconstruct."""

BUNDLED_POLICIES = {"isometric": "ppo_isometric_la300", "concentric": "ppo_concentric_la150"}
"""The shipped policy per experiment that ``reconstruct_rl`` uses (``hillmj/data/policies``, trained
by scripts/train_rl.py): the issue-15 reconstruction policies. ``ppo_isometric`` and
``ppo_concentric`` (50 ms look-ahead, the environments' default reward) stay shipped for the
environments' documentation and evaluation."""


@dataclass(frozen=True)
class TrainConfig:
    """What to train.

    Attributes:
        env_id: a hillmj environment id.
        env_kwargs: keyword arguments of the environment.
        total_timesteps: environment steps over all parallel environments.
        n_envs: parallel environments.
        vec_env: how they run: ``"dummy"`` (in turn in this process, SB3's DummyVecEnv; the
            default) or ``"subproc"`` (a worker process each, SubprocVecEnv). For these
            environments (30-80 µs a step) the inter-process round trip costs more than the
            step: 40 960 PPO steps with two environments took 11.6 s (reference backend) and
            16.7 s (MuJoCo) in-process against 37.0 s and 36.1 s in worker processes on 2
            cores. Worker processes pay off for environments slower than about a millisecond
            per step.
        seed: seed of the environments and the agent.
        checkpoint_every: save a checkpoint every this many steps (0: only the final model).
        hyperparameters: PPO settings (default :data:`PPO_HYPERPARAMETERS`).
    """

    env_id: str = "HillIsometric-v0"
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    total_timesteps: int = 300_000
    n_envs: int = 2
    vec_env: str = "dummy"
    seed: int = 0
    checkpoint_every: int = 0
    hyperparameters: dict[str, Any] = field(default_factory=lambda: dict(PPO_HYPERPARAMETERS))

    def __post_init__(self) -> None:
        if self.total_timesteps < 1:
            raise ValueError(
                f"total_timesteps = {self.total_timesteps!r} is invalid: expected a positive number of steps"
            )
        if self.n_envs < 1:
            raise ValueError(f"n_envs = {self.n_envs!r} is invalid: expected at least one environment")
        if self.vec_env not in VEC_ENVS:
            raise ValueError(f"vec_env = {self.vec_env!r} is invalid: expected one of {', '.join(VEC_ENVS)}")
        if self.checkpoint_every < 0:
            raise ValueError(f"checkpoint_every = {self.checkpoint_every!r} is invalid: expected >= 0")


@dataclass(frozen=True)
class TrainResult:
    """Outcome of :func:`train`."""

    config: TrainConfig
    timesteps: int
    wall_time_s: float
    policy_path: Path | None
    checkpoints: tuple[Path, ...]


def _make_env(env_id: str, **kwargs):
    import gymnasium as gym

    # SubprocVecEnv starts its workers by forkserver, which re-imports only __main__: without
    # this import a worker spawned from a notebook or `python -c` has no hillmj ids registered.
    import hillmj  # noqa: F401

    if is_myosuite_id(env_id):
        # MyoSuite's episodes end by the registered TimeLimit alone: it stays
        return gym.make(env_id, **kwargs)
    # hillmj's environments end their episodes themselves, whatever their length (a recording's,
    # or another duration); the registered TimeLimit would cut longer ones short
    return gym.make(env_id, max_episode_steps=-1, **kwargs)


def is_myosuite_id(env_id: str) -> bool:
    """Whether ``env_id`` is one of MyoSuite's environments, native or ``HillMyo/`` (registering
    the latter: ``hillmj.myosuite`` needs the ``myosuite`` extra, so ``import hillmj`` does not)."""
    if env_id.startswith("HillMyo/"):
        import hillmj.myosuite  # noqa: F401

        return True
    import gymnasium as gym

    if env_id not in gym.registry:
        # MyoSuite registers its ids when imported; without it, gym.spec says the id is unknown
        with contextlib.suppress(ImportError):
            import myosuite  # noqa: F401
    return str(gym.spec(env_id).entry_point).startswith("myosuite.")


def make_vec_env(
    env_id: str, n_envs: int = 2, seed: int = 0, env_kwargs: dict[str, Any] | None = None, vec_env: str = "dummy"
):
    """A stable-baselines3 vectorised ``env_id``: DummyVecEnv, or SubprocVecEnv (one process per
    environment) when ``n_envs > 1`` and ``vec_env="subproc"`` (see :class:`TrainConfig`); each environment wrapped in a Monitor and seeded
    ``seed + rank``. Unlike SB3's ``make_vec_env`` with an id string it does not force
    ``render_mode="rgb_array"`` (which the reference backend cannot render), and its workers
    find hillmj's ids however the parent process was started."""
    from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    if n_envs < 1:
        raise ValueError(f"n_envs = {n_envs!r} is invalid: expected at least one environment")
    if vec_env not in VEC_ENVS:
        raise ValueError(f"vec_env = {vec_env!r} is invalid: expected one of {', '.join(VEC_ENVS)}")
    cls = SubprocVecEnv if n_envs > 1 and vec_env == "subproc" else DummyVecEnv
    # a module-level factory pickles by reference, so the worker imports hillmj.rl (and hillmj)
    factory = functools.partial(_make_env, env_id)
    return sb3_make_vec_env(factory, n_envs=n_envs, seed=seed, env_kwargs=env_kwargs, vec_env_cls=cls)


def train(
    config: TrainConfig, out: OutputDir | None = None, name: str = "policy", progress: bool = False
) -> tuple[Any, TrainResult]:
    """Train a PPO agent; returns ``(model, result)``.

    Args:
        config: what to train.
        out: where checkpoints and ``<name>.zip`` go (refused if they exist and ``out`` has no
            force); None keeps the model in memory only.
        name: base name of the saved policy.
        progress: show a progress bar (tqdm) on stderr.
    """
    _require_sb3()
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    torch.set_num_threads(1)  # the cores go to the environment processes
    if out is not None:
        names = [f"{name}.zip"]
        if config.checkpoint_every:
            steps = range(config.checkpoint_every, config.total_timesteps + 1, config.checkpoint_every)
            names += [f"{name}_checkpoint_{s}.zip" for s in steps]
        out.check(names)
    checkpoints: list[Path] = []

    class _Callback(BaseCallback):
        def __init__(self):
            super().__init__()
            self.bar = None
            self.next_ckpt = config.checkpoint_every or np.inf

        def _on_training_start(self):
            if progress:
                from .progress import progress_bar

                self.bar = progress_bar(total=config.total_timesteps, unit="step", desc=f"PPO {config.env_id}")

        def _on_step(self):
            if self.bar is not None:
                self.bar.update(self.training_env.num_envs)
            if out is not None and self.num_timesteps >= self.next_ckpt:
                step = int(self.next_ckpt)
                checkpoints.append(out.write_bytes_from(f"{name}_checkpoint_{step}.zip", self.model.save, durable=True))
                self.next_ckpt += config.checkpoint_every
            return True

        def _on_training_end(self):
            if self.bar is not None:
                self.bar.close()

    venv = make_vec_env(config.env_id, config.n_envs, config.seed, config.env_kwargs, config.vec_env)
    try:
        model = PPO("MlpPolicy", venv, seed=config.seed, verbose=0, device="cpu", **config.hyperparameters)
        # saved inside every checkpoint and the final zip: evaluation needs the training environment
        model.hillmj_env = {"env_id": config.env_id, "env_kwargs": dict(config.env_kwargs)}
        t0 = time.perf_counter()
        model.learn(total_timesteps=config.total_timesteps, callback=_Callback())
        wall = time.perf_counter() - t0
    finally:
        venv.close()
    path = out.write_bytes_from(f"{name}.zip", lambda p: model.save(p)) if out is not None else None
    return model, TrainResult(config, int(model.num_timesteps), wall, path, tuple(checkpoints))


def load_policy(path: str | Path):
    """Load a saved PPO policy. Its training environment (:func:`policy_environment`) comes
    from the zip (policies trained by :func:`train`) or from the ``<stem>.json`` beside it."""
    _require_sb3()
    from stable_baselines3 import PPO

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"policy file {path} does not exist")
    try:
        model = PPO.load(str(path), device="cpu")
    except Exception as exc:  # a truncated or foreign zip fails deep inside stable-baselines3
        raise ValueError(f"{path}: not a stable-baselines3 PPO policy ({type(exc).__name__}: {exc})") from None
    if getattr(model, "hillmj_env", None) is None:
        model.hillmj_env = _sidecar_environment(path.with_suffix(".json"))
    return model


def _sidecar_environment(path: Path) -> dict[str, Any] | None:
    try:
        config = json.loads(path.read_text(encoding="utf-8"))["config"]
        env = {"env_id": str(config["env_id"]), "env_kwargs": dict(config.get("env_kwargs") or {})}
    except FileNotFoundError:
        return None
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"{path}: the policy's training record is unreadable ({exc!r})") from None
    return env


def policy_environment(model) -> tuple[str, dict[str, Any]] | None:
    """``(env_id, env_kwargs)`` the policy was trained on, or None where that was not recorded."""
    env = getattr(model, "hillmj_env", None)
    return None if env is None else (env["env_id"], dict(env["env_kwargs"]))


def bundled_policy_names() -> list[str]:
    """The names :func:`bundled_policy` accepts."""
    from importlib import resources

    folder = resources.files("hillmj") / "data" / "policies"
    return sorted(p.name[: -len(".zip")] for p in folder.iterdir() if p.name.endswith(".zip"))


def bundled_policy(name: str = "ppo_isometric"):
    """A policy trained by ``scripts/train_rl.py`` and shipped in ``hillmj/data/policies``."""
    from importlib import resources

    names = bundled_policy_names()
    if name not in names:
        raise ValueError(f"no bundled policy {name!r}: expected one of {', '.join(names)}")
    return load_policy(Path(str(resources.files("hillmj") / "data" / "policies" / f"{name}.zip")))


@dataclass(frozen=True)
class EpisodeScore:
    """Tracking quality of one deterministic episode."""

    output_rmse: float  # normalised by the task scale (the environment's scale: F_max, 0.1 l_ref or 1 rad)
    sigma_rmse: float | None  # against the target's true stimulation, if known
    reward: float
    description: str


@dataclass(frozen=True)
class Evaluation:
    """Scores over held-out episodes."""

    episodes: tuple[EpisodeScore, ...]

    @property
    def mean_output_rmse(self) -> float:
        return float(np.mean([e.output_rmse for e in self.episodes]))

    @property
    def mean_sigma_rmse(self) -> float | None:
        vals = [e.sigma_rmse for e in self.episodes if e.sigma_rmse is not None]
        return float(np.mean(vals)) if vals else None


def _run_episode(model, env, seed: int):
    """One deterministic episode: (reset info, σ (steps × muscles), measured output, target, return).

    The action is what ``model.predict(obs, deterministic=True)`` returns, clipped to [0, 1],
    computed by the policy's ``_predict`` directly: predict's per-call conversions and checks
    cost a fifth of an episode's time, and ARS fine-tuning runs thousands of episodes.
    """
    import torch

    policy = model.policy
    policy.set_training_mode(False)
    obs, info = env.reset(seed=seed)
    sig, meas, targ, rew = [], [], [], 0.0
    done = False
    while not done:
        with torch.no_grad():
            action = policy._predict(torch.as_tensor(obs[None]), deterministic=True).numpy()[0]
        action = np.clip(action, 0.0, 1.0)
        obs, r, term, trunc, step_info = env.step(action)
        sig.append(step_info["sigma"])
        meas.append(step_info["measured"])
        targ.append(step_info["target"])
        rew += r
        done = term or trunc
    return info, np.array(sig), np.array(meas), np.array(targ), rew


def evaluate(
    model, env_id: str, env_kwargs: dict[str, Any] | None = None, n_episodes: int = 20, seed: int = 10_000
) -> Evaluation:
    """Deterministic episodes on held-out generated targets (seeds ``seed``, ``seed+1``, ...).

    Any hillmj environment can be scored: each reports its tracked output as ``measured`` and
    ``target`` in a step's info (scaled by its ``scale``), the σ applied as ``sigma``, and at
    reset the ``target_description`` and, where the target was made by a known stimulation,
    ``target_sigma``. σ RMSE, over every muscle, compares the agent's σ on each control interval
    with the true stimulation at the interval's start (the value held over it); it is None for
    targets without one (HillMyoElbow-v0's waypoints).
    """
    import gymnasium as gym

    env = gym.make(env_id, **(env_kwargs or {})).unwrapped
    scores = []
    for i in range(n_episodes):
        info, sig, meas, targ, rew = _run_episode(model, env, seed + i)
        true_sigma = info.get("target_sigma")
        s_rmse = None
        if true_sigma is not None:
            s_rmse = float(np.sqrt(np.mean((sig - np.reshape(true_sigma[:-1], sig.shape)) ** 2)))
        scores.append(
            EpisodeScore(
                float(np.sqrt(np.mean((meas - targ) ** 2)) / env.scale), s_rmse, float(rew), info["target_description"]
            )
        )
    env.close()
    return Evaluation(tuple(scores))


@dataclass(frozen=True)
class MyoSuiteEvaluation:
    """A policy's held-out episodes on a MyoSuite task, scored by MyoSuite's ``solved`` flag
    (its ``rwd_dict["solved"]``, in every step's ``info``).

    Attributes:
        solved: per episode, per step, whether the task was solved after that step.
        returns: per episode, the sum of the rewards.
        success_percent: MyoSuite's own score (``env.evaluate_success``, as its baselines and
            ``examine_env`` report): the share of episodes solved on more than 5 steps [%].
    """

    solved: tuple[np.ndarray, ...]
    returns: tuple[float, ...]
    success_percent: float

    @property
    def solved_fraction(self) -> float:
        """The share of all steps that end solved [-]."""
        return float(np.mean(np.concatenate(self.solved)))

    @property
    def solved_at_end(self) -> float:
        """The share of episodes solved at their last step [-]."""
        return float(np.mean([s[-1] for s in self.solved]))

    @property
    def mean_return(self) -> float:
        return float(np.mean(self.returns))

    def scores(self) -> dict[str, float]:
        """The scores a shipped policy's JSON records (``held_out``)."""
        return {
            "episodes": len(self.solved),
            "success_percent": self.success_percent,
            "solved_fraction": self.solved_fraction,
            "solved_at_end": self.solved_at_end,
            "mean_return": self.mean_return,
        }


MYOSUITE_ELBOW_ID = "myoElbowPose1D6MRandom-v0"
MYOSUITE_ELBOW_POLICIES = {
    f"{muscles}_s{seed}": (("HillMyo/" if muscles == "hill" else "") + MYOSUITE_ELBOW_ID, seed)
    for seed in (0, 1)
    for muscles in ("hill", "native")
}
"""The shipped PPO policies of MyoSuite's elbow pose task (``ppo_myosuite_elbow_<name>``, trained
by scripts/train_myosuite.py): name -> (environment id, seed); the same budget for all."""


def myosuite_table(records: dict[str, dict[str, Any]]) -> str:
    """The Markdown table of the MyoSuite policies' JSON records (name -> record with
    ``config``, ``timesteps``, ``wall_time_s`` and ``held_out`` scores)."""
    lines = [
        "| muscles | seed | PPO steps | wall time | success (MyoSuite) | steps solved | solved at the end | return |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in records.values():
        h = r["held_out"]
        muscles = "Hill (hatze)" if r["config"]["env_id"].startswith("HillMyo/") else "MuJoCo"
        lines.append(
            f"| {muscles} | {r['config']['seed']} | {r['timesteps']:,} | {r['wall_time_s']:.0f} s | "
            f"{h['success_percent']:.0f} % | {100 * h['solved_fraction']:.1f} % | {100 * h['solved_at_end']:.0f} % | "
            f"{h['mean_return']:.1f} |"
        )
    return "\n".join(lines) + "\n"


def evaluate_myosuite(model, env_id: str, n_episodes: int = 20, seed: int = 10_000) -> MyoSuiteEvaluation:
    """Deterministic episodes of a MyoSuite environment (native or ``HillMyo/``) with seeds
    ``seed``, ``seed+1``, ..., as long as the registered TimeLimit lets them run; the action is
    the policy's mean clipped to the action space (as stable-baselines3 clips it in training).
    ``model`` is a stable-baselines3 policy or any ``obs -> action`` callable."""
    import gymnasium as gym
    import torch

    if n_episodes < 1:
        raise ValueError(f"n_episodes = {n_episodes!r} is invalid: expected at least one episode")
    is_myosuite_id(env_id)  # registers the HillMyo/ ids
    env = gym.make(env_id)
    low, high = env.action_space.low, env.action_space.high
    if callable(model):
        act = model
    else:
        model.policy.set_training_mode(False)

        def act(obs):
            with torch.no_grad():
                return model.policy._predict(torch.as_tensor(obs[None]), deterministic=True).numpy()[0]

    solved, returns = [], []
    try:
        for i in range(n_episodes):
            obs, _ = env.reset(seed=seed + i)
            flags, total, done = [], 0.0, False
            while not done:
                obs, reward, terminated, truncated, info = env.step(np.clip(act(obs), low, high).astype(np.float32))
                flags.append(bool(info["solved"]))
                total += float(reward)
                done = terminated or truncated
            solved.append(np.array(flags))
            returns.append(total)
        paths = [{"env_infos": {"solved": s}} for s in solved]
        success = float(env.unwrapped.evaluate_success(paths))
    finally:
        env.close()
    return MyoSuiteEvaluation(tuple(solved), tuple(returns), success)


OBSERVATION_KWARGS = ("lookahead", "error_history", "control_dt", "w_tracking", "w_effort", "w_smoothness")
"""Environment arguments of a policy's training that a recording's episode keeps: the
observation (look-ahead, control interval) and the reward a fine-tuning optimises. The rest
(generated-target options, duration, protocol) the recording replaces."""


def recording_env_kwargs(model, env_kwargs: dict[str, Any] | None = None) -> dict[str, Any]:
    """``env_kwargs`` with the policy's :data:`OBSERVATION_KWARGS` (where it recorded them)
    underneath, so that a policy trained with another look-ahead sees the observation it knows."""
    env = policy_environment(model)
    trained = {} if env is None else {k: v for k, v in env[1].items() if k in OBSERVATION_KWARGS}
    return {**trained, **(env_kwargs or {})}


def _recording_env(model, recording: Recording, env_id, env_kwargs):
    """The environment id and arguments of the policy's episode on ``recording``."""
    env_id = env_id or ENV_IDS["isometric" if recording.mode == "isometric" else "concentric"]
    return env_id, {**recording_env_kwargs(model, env_kwargs), "target": recording}


def _recording_episode(model, recording: Recording, timesteps, env_id, env_kwargs):
    """:func:`_recording_env` for a fine-tuning (one torch thread; the budget checked): what
    :func:`fine_tune` and :func:`fine_tune_ars` share."""
    _require_sb3()
    import torch

    if timesteps < 1:
        raise ValueError(f"timesteps = {timesteps!r} is invalid: expected a positive number of steps")
    torch.set_num_threads(1)
    return _recording_env(model, recording, env_id, env_kwargs)


def fine_tune(
    model,
    recording: Recording,
    timesteps: int,
    env_id: str | None = None,
    env_kwargs: dict[str, Any] | None = None,
    seed: int = 0,
):
    """Continue training ``model`` (in place) on episodes that track ``recording``; returns the
    model and the wall time [s].

    The budget is ``timesteps`` environment steps (rounded up to whole PPO rollouts of
    ``n_steps`` × n_envs); the environment is deterministic, so every episode is the same
    recording and only the policy's exploration differs. Off unless asked: a reconstruction
    with fine-tuning is a (slow, stochastic-gradient) optimisation of σ on the recording, no
    longer a pure feedback controller.
    """
    env_id, kwargs = _recording_episode(model, recording, timesteps, env_id, env_kwargs)
    venv = make_vec_env(env_id, n_envs=model.n_envs, seed=seed, env_kwargs=kwargs)
    try:
        model.set_env(venv)
        t0 = time.perf_counter()
        model.learn(total_timesteps=int(timesteps), reset_num_timesteps=True)
        wall = time.perf_counter() - t0
    finally:
        venv.close()
    return model, wall


@dataclass(frozen=True)
class ARSConfig:
    """Settings of :func:`fine_tune_ars` (augmented random search, Mania et al. 2018, "V1-t").

    Attributes:
        directions: random directions per iteration (each costs two episodes).
        top: the best directions (by max of their two returns) that form the step.
        step_size: α, the step along the top directions' return differences, divided by the
            standard deviation of their returns [parameter units].
        exploration: ν, the size of a perturbation along a direction [parameter units].
    """

    directions: int = 8
    top: int = 4
    step_size: float = 0.02
    exploration: float = 0.02

    def __post_init__(self) -> None:
        if self.directions < 1:
            raise ValueError(f"directions = {self.directions!r} is invalid: expected at least one direction")
        if not (1 <= self.top <= self.directions):
            raise ValueError(f"top = {self.top!r} is invalid: expected 1 <= top <= directions = {self.directions}")
        for name in ("step_size", "exploration"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} = {value!r} is invalid: expected a positive number")


@dataclass(frozen=True)
class ARSResult:
    """Outcome of :func:`fine_tune_ars`.

    Attributes:
        iterations: ARS iterations run.
        episodes: deterministic episodes of the recording run (perturbed and scored ones).
        timesteps: environment steps of those episodes (the budget spent).
        returns: the episode return of the policy after each iteration (index 0: before).
        best_iteration: the iteration whose policy was kept (0: the policy as given).
        wall_time_s: wall time [s].
    """

    iterations: int
    episodes: int
    timesteps: int
    returns: tuple[float, ...]
    best_iteration: int
    wall_time_s: float


def fine_tune_ars(
    model,
    recording: Recording,
    timesteps: int,
    env_id: str | None = None,
    env_kwargs: dict[str, Any] | None = None,
    config: ARSConfig = ARSConfig(),
    seed: int = 0,
):
    """Fine-tune the policy's action layer (in place) on the recording by augmented random search.

    The recording's episode is deterministic, so an episode's return is an exact score of a
    deterministic policy; ARS perturbs the parameters of the policy's last linear layer (the
    action mean; the 64 features of the trained network stay as they are) along random
    directions, runs the deterministic episode at +ν and -ν along each, and steps along the
    return differences of the best ``top`` directions. The reward is the policy's training
    reward (:data:`OBSERVATION_KWARGS`). Unlike PPO fine-tuning, no exploration noise enters the
    actions and nothing depends on a value function trained for another exploration level.

    The budget is ``timesteps`` environment steps: as many whole iterations as fit (each one
    ``2 directions + 1`` episodes, the last one scoring the step). The policy with the best
    return seen is kept. Returns ``(model, ARSResult)``.
    """
    import gymnasium as gym
    import torch

    env_id, kwargs = _recording_episode(model, recording, timesteps, env_id, env_kwargs)
    env = gym.make(env_id, **kwargs).unwrapped
    policy = model.policy
    params = list(policy.action_net.parameters())
    theta = torch.nn.utils.parameters_to_vector(params).detach().clone()
    per_iteration = (2 * config.directions + 1) * env.n_steps
    n_iter = int(timesteps) // per_iteration
    if n_iter < 1:
        env.close()
        raise ValueError(
            f"timesteps = {timesteps!r} is invalid: one ARS iteration on this recording takes {per_iteration} steps "
            f"(2 x {config.directions} directions + 1 episodes of {env.n_steps} steps)"
        )

    def episode_return(vector) -> float:
        torch.nn.utils.vector_to_parameters(vector, params)
        return _run_episode(model, env, 0)[4]

    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    returns = [episode_return(theta)]
    best, best_theta, best_iter = returns[0], theta.clone(), 0
    try:
        for it in range(1, n_iter + 1):
            d = torch.as_tensor(rng.standard_normal((config.directions, theta.numel())), dtype=theta.dtype)
            r_plus = np.array([episode_return(theta + config.exploration * di) for di in d])
            r_minus = np.array([episode_return(theta - config.exploration * di) for di in d])
            chosen = np.argsort(-np.maximum(r_plus, r_minus), kind="stable")[: config.top]
            spread = float(np.std(np.concatenate([r_plus[chosen], r_minus[chosen]])))
            if spread > 0.0:
                weights = torch.as_tensor(r_plus[chosen] - r_minus[chosen], dtype=theta.dtype)
                theta = theta + (config.step_size / (config.top * spread)) * (weights @ d[chosen])
            returns.append(episode_return(theta))
            if returns[-1] > best:
                best, best_theta, best_iter = returns[-1], theta.clone(), it
    finally:
        env.close()
    torch.nn.utils.vector_to_parameters(best_theta, params)
    wall = time.perf_counter() - t0
    episodes = 1 + n_iter * (2 * config.directions + 1)
    return model, ARSResult(n_iter, episodes, episodes * env.n_steps, tuple(returns), best_iter, wall)


def policy_stimulation(
    model, recording: Recording, env_id: str | None = None, env_kwargs: dict[str, Any] | None = None
):
    """σ(t) the policy produces while tracking a recording.

    Returns ``(t, sigma, output)``: control times (σ[k] held on [t[k], t[k+1])) and the
    environment's output under that σ.
    """
    import gymnasium as gym

    env_id, kwargs = _recording_env(model, recording, env_id, env_kwargs)
    env = gym.make(env_id, **kwargs).unwrapped
    _, sig, meas, _, _ = _run_episode(model, env, 0)
    t = env.times
    env.close()
    return t[:-1], sig[:, 0], meas  # a recording is of one muscle
