"""Train the PPO baselines of HillMyoElbow-v0 with Hill and with MuJoCo's native muscles, and compare them.

Trains ``ppo_myoelbow`` (``muscles="hill"``: MyoSuite's elbow converted to hillmj.muscle, Hatze
activation) and ``ppo_myoelbow_native`` (the same model and task with MuJoCo's own muscles), seed
0, two in-process environments, then scores each policy and two baselines (zero stimulation;
uniform random stimulation, seeded) on 20 held-out targets (seeds 10000-10019) of its own muscle
model: angle RMSE, effort (mean σ²), co-contraction (the smaller of the mean extensor and mean
flexor activity), reward. Writes into --out: <name>.zip, <name>.json, myoelbow_comparison.json
and .md (the table of docs/environments.md) and myoelbow_episode.png (one held-out episode of
both policies). Copy the zips and JSONs to hillmj/data/policies to ship them.

    MUJOCO_GL=egl python scripts/train_myo.py --out out/myo [--timesteps 300000] [--force]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

import gymnasium as gym
import numpy as np

import hillmj  # noqa: F401  (registers the environments)
from hillmj.io import OutputDir
from hillmj.rl import TrainConfig, load_policy, train

ENV_ID = "HillMyoElbow-v0"
POLICIES = {
    "ppo_myoelbow": TrainConfig(env_id=ENV_ID, env_kwargs={"muscles": "hill"}),
    "ppo_myoelbow_native": TrainConfig(env_id=ENV_ID, env_kwargs={"muscles": "native"}),
}
HELD_OUT = range(10_000, 10_020)


def episode(env, act, seed: int) -> dict[str, np.ndarray]:
    """One episode under ``act(obs, rng) -> σ``: the per-step angle, target, σ, activities, reward."""
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    rows = {"angle": [], "target": [], "sigma": [], "activity": [], "co_contraction": [], "reward": []}
    done = False
    while not done:
        obs, r, term, trunc, info = env.step(np.clip(act(obs, rng), 0.0, 1.0).astype(np.float32))
        for key in ("angle", "target", "sigma", "activity", "co_contraction"):
            rows[key].append(info[key])
        rows["reward"].append(r)
        done = term or trunc
    return {k: np.asarray(v) for k, v in rows.items()}


def scores(env, act) -> dict[str, float]:
    eps = [episode(env, act, s) for s in HELD_OUT]
    return {
        "angle_rmse_deg": float(np.degrees(np.mean([np.sqrt(np.mean((e["angle"] - e["target"]) ** 2)) for e in eps]))),
        "effort": float(np.mean([np.mean(e["sigma"] ** 2) for e in eps])),
        "co_contraction": float(np.mean([np.mean(e["co_contraction"]) for e in eps])),
        "reward": float(np.mean([np.sum(e["reward"]) for e in eps])),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/myo")
    ap.add_argument("--timesteps", type=int, default=300_000)
    ap.add_argument("--policies", default=None, help="score the policies in this directory instead of training")
    ap.add_argument("--force", action="store_true")
    args = ap.parse_args(argv)
    with OutputDir(args.out, force=args.force) as out:
        return _main(args, out)


def _main(args: argparse.Namespace, out: OutputDir) -> int:
    out.check(["myoelbow_comparison.json", "myoelbow_comparison.md", "myoelbow_episode.png"])
    models, table, traces = {}, {}, {}
    for name, base in POLICIES.items():
        cfg = dataclasses.replace(base, total_timesteps=args.timesteps)
        if args.policies:
            model, res = load_policy(f"{args.policies}/{name}.zip"), None
        else:
            model, res = train(cfg, out, name=name, progress=True)
        models[name] = model
        env = gym.make(ENV_ID, **cfg.env_kwargs).unwrapped
        n = env.n_muscles

        def ppo(obs, rng, model=model):
            return model.predict(obs, deterministic=True)[0]

        rows = {
            "PPO": scores(env, ppo),
            "zero stimulation": scores(env, lambda o, rng, n=n: np.zeros(n)),
            "random stimulation": scores(env, lambda o, rng, n=n: rng.uniform(0.0, 1.0, n)),
        }
        table[cfg.env_kwargs["muscles"]] = rows
        traces[name] = episode(env, ppo, HELD_OUT[0])
        env.close()
        if res is not None:
            out.write_json(f"{name}.json", {
                "config": dataclasses.asdict(cfg), "timesteps": res.timesteps, "wall_time_s": res.wall_time_s,
                "held_out": rows,
            })  # fmt: skip
            print(f"{name}: {res.timesteps} steps in {res.wall_time_s:.0f} s")
    out.write_json("myoelbow_comparison.json", table)
    lines = [
        "| muscles | controller | angle RMSE [deg] | effort (mean σ²) | co-contraction | return |",
        "|---|---|---|---|---|---|",
    ]
    for muscles, rows in table.items():
        for who, s in rows.items():
            lines.append(f"| {muscles} | {who} | {s['angle_rmse_deg']:.2f} | {s['effort']:.3f} | "
                         f"{s['co_contraction']:.3f} | {s['reward']:.2f} |")  # fmt: skip
    out.write_text("myoelbow_comparison.md", "\n".join(lines) + "\n")
    print("\n".join(lines))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(9, 7.5), sharex=True)
    t = 0.02 * np.arange(1, len(traces["ppo_myoelbow"]["angle"]) + 1)
    axes[0].plot(t, np.degrees(traces["ppo_myoelbow"]["target"]), "k--", label="target")
    for name, label, color in (("ppo_myoelbow", "Hill muscles", "C0"), ("ppo_myoelbow_native", "MuJoCo muscles", "C1")):
        tr = traces[name]
        axes[0].plot(t, np.degrees(tr["angle"]), color=color, label=f"PPO, {label}")
        axes[1].plot(t, tr["activity"][:, :3].mean(axis=1), color=color, label=f"extensors, {label}")
        axes[1].plot(t, tr["activity"][:, 3:].mean(axis=1), color=color, ls=":", label=f"flexors, {label}")
        axes[2].plot(t, tr["sigma"][:, :3].mean(axis=1), color=color, label=f"extensors, {label}")
        axes[2].plot(t, tr["sigma"][:, 3:].mean(axis=1), color=color, ls=":", label=f"flexors, {label}")
    axes[0].set_ylabel("elbow angle [deg]")
    axes[1].set_ylabel("mean activity q [-]")
    axes[2].set_ylabel("mean stimulation σ [-]")
    axes[2].set_xlabel("time [s]")
    for ax in axes:
        ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].set_title(f"HillMyoElbow-v0, held-out target {HELD_OUT[0]}: PPO, Hill vs MuJoCo muscles", fontsize=10)
    fig.tight_layout()
    out.write_figure("myoelbow_episode.png", fig)
    plt.close(fig)
    return 0


if __name__ == "__main__":
    sys.exit(main())
