"""Train the PPO baselines that hillmj ships (hillmj/data/policies) and record their scores.

Policies: ``ppo_isometric`` on HillIsometric-v0 with the MTC length drawn per episode from
[0.85, 1.10] l_ref, and ``ppo_concentric`` on HillConcentric-v0 (100 g from 0.97 l_ref), both for
the piglet Model 5b muscle of the bundled recordings, on the reference backend, two
environments per rollout (in-process: faster than worker processes for these cheap steps). Writes <name>.zip, <name>.json (config, wall time, evaluation on 20
held-out generated targets) into --out; copy the zips to hillmj/data/policies to ship them.

    python scripts/train_rl.py --out out/rl [--timesteps N] [--force]   # every policy, each its own steps
    python scripts/train_rl.py --out out/rl --only ppo_isometric_la300   # one of them

``ppo_isometric_la300`` and ``ppo_concentric_la150`` are the policies ``hillmj reconstruct
--method rl`` uses (issue 15; docs/control.md).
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
        total_timesteps=1_000_000,
        env_kwargs={
            "backend": "reference",
            "activation": "model5b",
            "protocol_options": {"l_mtc_rel_range": [0.85, 1.10]},
        },
    ),
    "ppo_concentric": TrainConfig(
        env_id="HillConcentric-v0",
        total_timesteps=1_000_000,
        env_kwargs={
            "backend": "reference",
            "activation": "model5b",
            "duration": 0.5,
            "protocol_options": {"mass": 0.1, "l_mtc_rel": 0.97},
        },
    ),
}

# the reconstruction policies of issue 15 (BUNDLED_POLICIES, hillmj reconstruct --method rl): a 300 ms
# look-ahead, targets with the recordings' noise, and effort and smoothness weights small enough
# (1e-6, 1e-5) that the reward is the tracking error down to the noise: with the environments'
# defaults (1e-3, 1e-2) a 0 -> 1 switch costs as much as a 3 N error for one step, so the policy
# ramps its edges, and the effort term prefers σ ≈ 0.75 to the saturating σ = 1 of the pulses
_RECON = {"lookahead": 0.3, "w_effort": 1e-6, "w_smoothness": 1e-5}
RECONSTRUCTION = {
    "ppo_isometric_la300": dataclasses.replace(
        POLICIES["ppo_isometric"],
        env_kwargs={**POLICIES["ppo_isometric"].env_kwargs, **_RECON, "target_noise": 0.05},
    ),
    # the lift needs its switch to a fraction of a millisecond: 5 ms control, the last five
    # tracking errors observed, a 150 ms look-ahead (the mass rises within 70 ms); 600k steps
    "ppo_concentric_la150": dataclasses.replace(
        POLICIES["ppo_concentric"],
        total_timesteps=600_000,
        env_kwargs={
            **POLICIES["ppo_concentric"].env_kwargs,
            **_RECON,
            "lookahead": 0.15,
            "control_dt": 0.005,
            "error_history": 5,
            "target_noise": 5e-6,
        },
    ),
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/rl")
    ap.add_argument("--timesteps", type=int, default=None, help="steps of each policy (default: its own, 1M)")
    ap.add_argument("--only", choices=sorted(POLICIES) + sorted(RECONSTRUCTION), default=None)
    ap.add_argument("--force", action="store_true")
    args = ap.parse_args(argv)
    out = OutputDir(args.out, force=args.force)
    for name, base in {**POLICIES, **RECONSTRUCTION}.items():
        if args.only and name != args.only:
            continue
        cfg = base if args.timesteps is None else dataclasses.replace(base, total_timesteps=args.timesteps)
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
