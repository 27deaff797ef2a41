"""``hillmj rl train`` / ``hillmj rl evaluate``: the stable-baselines3 (PPO) controller baseline."""

from __future__ import annotations

import argparse
import dataclasses
import json

from ..io import OutputDir
from ..rl import VEC_ENVS


def _kv(items: list[str]) -> dict:
    """--env-kw key=value pairs; values are parsed as JSON when possible (numbers, lists, dicts)."""
    out: dict = {}
    for item in items:
        if "=" not in item:
            raise ValueError(f"--env-kw {item!r} is invalid: expected KEY=VALUE")
        key, value = item.split("=", 1)
        try:
            out[key.strip()] = json.loads(value)
        except json.JSONDecodeError:
            out[key.strip()] = value
    return out


def register(sub) -> None:
    p = sub.add_parser("rl", help="train or evaluate the PPO baseline on a tracking environment")
    rsub = p.add_subparsers(dest="rl_command", metavar="ACTION", required=True)
    t = rsub.add_parser("train", help="train a PPO agent (seeded; checkpoints never overwrite without --force)")
    t.add_argument("--env", default="HillIsometric-v0", help="environment id (default %(default)s)")
    t.add_argument("--env-kw", action="append", default=[], metavar="KEY=VALUE",
                   help='environment keyword, e.g. --env-kw activation=model5b --env-kw \'protocol_options={"l_mtc_rel_range": [0.85, 1.1]}\'')  # fmt: skip
    t.add_argument("--timesteps", type=int, default=300_000)
    t.add_argument("--n-envs", type=int, default=2, help="parallel environments (default %(default)s)")
    t.add_argument("--vec-env", choices=VEC_ENVS, default="dummy",
                   help="run them in this process (dummy, default: faster for these cheap environments) "
                        "or one worker process each (subproc)")  # fmt: skip
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--checkpoint-every", type=int, default=0, help="steps between checkpoints (0: final model only)")
    t.add_argument("--name", default="policy")
    t.add_argument("--out", required=True)
    t.add_argument("--force", action="store_true")
    t.add_argument("--no-progress", action="store_true")
    t.set_defaults(func=run_train)
    e = rsub.add_parser("evaluate", help="score a policy on held-out generated targets")
    e.add_argument("--policy", required=True, help="policy .zip (or 'bundled:<name>')")
    e.add_argument("--env", default=None,
                   help="environment id (default: the one the policy was trained on, else HillIsometric-v0)")  # fmt: skip
    e.add_argument("--env-kw", action="append", default=[], metavar="KEY=VALUE",
                   help="environment keyword over the policy's training options (same --env) or alone")  # fmt: skip
    e.add_argument("--episodes", type=int, default=20)
    e.add_argument("--seed", type=int, default=10_000, help="first held-out seed (training uses small seeds)")
    e.add_argument("--out", required=True)
    e.add_argument("--force", action="store_true")
    e.set_defaults(func=run_evaluate)


def run_train(args: argparse.Namespace) -> int:
    from ..rl import TrainConfig, train

    cfg = TrainConfig(env_id=args.env, env_kwargs=_kv(args.env_kw), total_timesteps=args.timesteps, n_envs=args.n_envs, vec_env=args.vec_env,
                      seed=args.seed, checkpoint_every=args.checkpoint_every)  # fmt: skip
    with OutputDir(args.out, force=args.force) as out:
        out.check([f"{args.name}.json"])
        _, res = train(cfg, out, name=args.name, progress=not args.no_progress)
        out.write_json(
            f"{args.name}.json",
            {"config": dataclasses.asdict(cfg), "timesteps": res.timesteps, "wall_time_s": res.wall_time_s},
        )
    print(f"trained {res.timesteps} steps in {res.wall_time_s:.1f} s; wrote {res.policy_path}")
    return 0


def run_evaluate(args: argparse.Namespace) -> int:
    from ..rl import bundled_policy, evaluate, is_myosuite_id, load_policy, policy_environment

    with OutputDir(args.out, force=args.force) as out:
        out.check(["evaluation.csv", "evaluation.json"])
        is_bundled = args.policy.startswith("bundled:")
        model = bundled_policy(args.policy.split(":", 1)[1]) if is_bundled else load_policy(args.policy)
        env_id, env_kwargs = _evaluation_environment(args, policy_environment(model))
        if is_myosuite_id(env_id):
            return _evaluate_myosuite(args, out, model, env_id, env_kwargs)
        ev = evaluate(model, env_id, env_kwargs, n_episodes=args.episodes, seed=args.seed)
        out.write_csv("evaluation.csv", {
            "episode": list(range(len(ev.episodes))),
            "output_rmse": [e.output_rmse for e in ev.episodes],
            "sigma_rmse": [float("nan") if e.sigma_rmse is None else e.sigma_rmse for e in ev.episodes],
            "reward": [e.reward for e in ev.episodes],
            "target": [e.description for e in ev.episodes],
        })  # fmt: skip
        out.write_json("evaluation.json", {"env": env_id, "env_kwargs": env_kwargs, "policy": args.policy,
                                           "mean_output_rmse": ev.mean_output_rmse,
                                           "mean_sigma_rmse": ev.mean_sigma_rmse, "episodes": len(ev.episodes)})  # fmt: skip
    # a task whose target carries no stimulation (a pose to reach) has no sigma to compare with
    sigma = "n/a (the target has no stimulation)" if ev.mean_sigma_rmse is None else f"{ev.mean_sigma_rmse:.4f}"
    print(f"{env_id} {json.dumps(env_kwargs)}: mean output RMSE {ev.mean_output_rmse:.4f} (normalised), "
          f"mean sigma RMSE {sigma}; wrote {out.root}")  # fmt: skip
    return 0


def _evaluate_myosuite(args: argparse.Namespace, out: OutputDir, model, env_id: str, env_kwargs: dict) -> int:
    """A MyoSuite task has no tracked output: its score is MyoSuite's own ``solved`` flag."""
    from ..rl import evaluate_myosuite

    if env_kwargs:
        raise ValueError(
            f"--env-kw {env_kwargs!r} is invalid for {env_id}: a MyoSuite policy is scored on the registered task"
        )
    ev = evaluate_myosuite(model, env_id, n_episodes=args.episodes, seed=args.seed)
    out.write_csv("evaluation.csv", {
        "episode": list(range(len(ev.solved))),
        "steps_solved": [int(s.sum()) for s in ev.solved],
        "steps": [len(s) for s in ev.solved],
        "solved_at_end": [int(s[-1]) for s in ev.solved],
        "return": list(ev.returns),
    })  # fmt: skip
    out.write_json("evaluation.json", {"env": env_id, "policy": args.policy, "first_seed": args.seed, **ev.scores()})
    print(f"{env_id}: success {ev.success_percent:.0f} % (MyoSuite's: solved on more than 5 steps), "
          f"{100 * ev.solved_fraction:.1f} % of the steps solved, {100 * ev.solved_at_end:.0f} % solved at the end, "
          f"over {len(ev.solved)} episodes; wrote {out.root}")  # fmt: skip
    return 0


def _evaluation_environment(args: argparse.Namespace, trained: tuple[str, dict] | None) -> tuple[str, dict]:
    """The training environment of the policy, with the user's --env/--env-kw over it: a
    policy scored on other options than it learnt on scores the options, not the policy."""
    given = _kv(args.env_kw)
    if trained is None:
        return args.env or "HillIsometric-v0", given
    env_id, kwargs = trained
    if args.env is not None and args.env != env_id:
        return args.env, given
    return env_id, {**kwargs, **given}
