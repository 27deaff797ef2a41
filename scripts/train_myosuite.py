"""PPO on MyoSuite's own myoElbowPose1D6MRandom-v0 with Hill and with MuJoCo's muscles (issue 27).

Each policy is PPO (hillmj.rl's settings, two in-process environments, one torch thread) on
``HillMyo/myoElbowPose1D6MRandom-v0`` (MyoSuite's environment with its six muscles converted,
Hatze activation) or on MyoSuite's native id, with the same budget and seed; the policies are
scored on 20 held-out episodes (seeds 10000-10019) by MyoSuite's own ``solved`` flag
(:func:`hillmj.rl.evaluate_myosuite`).

    python scripts/train_myosuite.py train --out out/myosuite --name hill_s0   # one policy
    python scripts/train_myosuite.py evaluate --policies out/myosuite --out out/myosuite

``train`` writes <prefix><name>.zip and .json (configuration, steps, wall time); ``evaluate``
adds the held-out scores to every policy's JSON and writes myosuite_elbow_pose.md, the table of
docs/environments.md. Copy the zips, JSONs and the table to hillmj/data/policies to ship them.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import hillmj.myosuite  # noqa: F401  (registers the HillMyo/ ids)
from hillmj.io import OutputDir
from hillmj.rl import MYOSUITE_ELBOW_POLICIES, TrainConfig, evaluate_myosuite, load_policy, myosuite_table, train

PREFIX = "ppo_myosuite_elbow_"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="action", required=True)
    t = sub.add_parser("train")
    t.add_argument("--name", required=True, choices=sorted(MYOSUITE_ELBOW_POLICIES))
    t.add_argument("--timesteps", type=int, default=400_000)
    t.add_argument("--out", default="out/myosuite")
    t.add_argument("--force", action="store_true")
    e = sub.add_parser("evaluate")
    e.add_argument("--policies", default="out/myosuite")
    e.add_argument("--out", default="out/myosuite")
    e.add_argument("--force", action="store_true")
    args = ap.parse_args(argv)
    with OutputDir(args.out, force=args.force) as out:
        if args.action == "train":
            env_id, seed = MYOSUITE_ELBOW_POLICIES[args.name]
            cfg = TrainConfig(env_id=env_id, total_timesteps=args.timesteps, seed=seed)
            _, res = train(cfg, out, name=PREFIX + args.name, progress=True)
            out.write_json(f"{PREFIX}{args.name}.json", {
                "config": dataclasses.asdict(cfg), "timesteps": res.timesteps, "wall_time_s": res.wall_time_s,
            })  # fmt: skip
            print(f"{args.name}: {res.timesteps} steps in {res.wall_time_s:.0f} s")
            return 0
        records = {}
        for name in MYOSUITE_ELBOW_POLICIES:
            path = Path(args.policies) / f"{PREFIX}{name}.zip"
            if not path.is_file():
                continue
            record = json.loads(path.with_suffix(".json").read_text(encoding="utf-8"))
            ev = evaluate_myosuite(load_policy(path), record["config"]["env_id"])
            record["held_out"] = {"seeds": [10_000, 10_019], **ev.scores()}
            out.write_json(f"{PREFIX}{name}.json", record)
            records[name] = record
        table = myosuite_table(records)
        out.write_text("myosuite_elbow_pose.md", table)
        print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
