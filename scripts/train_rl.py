"""Train the PPO baselines that hillmj ships (hillmj/data/policies) and record their scores.

Policies: ``ppo_isometric`` on HillIsometric-v0 with the MTC length drawn per episode from
[0.85, 1.10] l_ref, and ``ppo_concentric`` on HillConcentric-v0 (100 g from 0.97 l_ref), both for
the piglet Model 5b muscle of the bundled recordings, on the reference backend, two
environments per rollout (in-process: faster than worker processes for these cheap steps). Writes <name>.zip, <name>.json (config, wall time, evaluation on 20
held-out generated targets) into --out; copy the zips to hillmj/data/policies to ship them.

    python scripts/train_rl.py --out out/rl [--timesteps 1000000] [--force]
    python scripts/train_rl.py --out out/rl --only ppo_isometric_la300   # an issue-15 candidate
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

from hillmj.io import OutputDir
from hillmj.rl import TrainConfig, evaluate, train

POLICIES = {
    "ppo_isometric": TrainConfig(
        env_id="HillIsometric-v0",
        env_kwargs={
            "backend": "reference",
            "activation": "model5b",
            "protocol_options": {"l_mtc_rel_range": [0.85, 1.10]},
        },
    ),
    "ppo_concentric": TrainConfig(
        env_id="HillConcentric-v0",
        env_kwargs={
            "backend": "reference",
            "activation": "model5b",
            "duration": 0.5,
            "protocol_options": {"mass": 0.1, "l_mtc_rel": 0.97},
        },
    ),
}

# issue 15 candidates (not shipped, trained only with --only): a 300 ms look-ahead, targets with the
# recordings' noise and an effort weight 100x smaller, so that the reward no longer prefers
# σ ≈ 0.75 over the saturating σ = 1 of the bundled pulses
_CANDIDATE = {"lookahead": 0.3, "w_effort": 1e-5}
CANDIDATES = {
    "ppo_isometric_la300": dataclasses.replace(
        POLICIES["ppo_isometric"],
        env_kwargs={**POLICIES["ppo_isometric"].env_kwargs, **_CANDIDATE, "target_noise": 0.05},
    ),
    "ppo_concentric_la300": dataclasses.replace(
        POLICIES["ppo_concentric"],
        env_kwargs={**POLICIES["ppo_concentric"].env_kwargs, **_CANDIDATE, "target_noise": 5e-6},
    ),
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/rl")
    ap.add_argument("--timesteps", type=int, default=1_000_000)
    ap.add_argument("--only", choices=sorted(POLICIES) + sorted(CANDIDATES), default=None)
    ap.add_argument("--force", action="store_true")
    args = ap.parse_args(argv)
    out = OutputDir(args.out, force=args.force)
    for name, base in {**POLICIES, **CANDIDATES}.items():
        if (args.only and name != args.only) or (not args.only and name in CANDIDATES):
            continue
        cfg = dataclasses.replace(base, total_timesteps=args.timesteps)
        with out:  # the policy and its record appear together
            model, res = train(cfg, out, name=name, progress=True)
            ev = evaluate(model, cfg.env_id, cfg.env_kwargs, n_episodes=20)
            out.write_json(f"{name}.json", {
                "config": dataclasses.asdict(cfg), "timesteps": res.timesteps, "wall_time_s": res.wall_time_s,
                "mean_output_rmse": ev.mean_output_rmse, "mean_sigma_rmse": ev.mean_sigma_rmse,
                "episodes": [dataclasses.asdict(e) for e in ev.episodes],
            })  # fmt: skip
        print(f"{name}: {res.timesteps} steps in {res.wall_time_s:.0f} s; held-out output RMSE "
              f"{ev.mean_output_rmse:.4f}, sigma RMSE {ev.mean_sigma_rmse:.4f}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
