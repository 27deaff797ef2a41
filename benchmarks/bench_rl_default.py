"""The RL baseline on the default set (issue #15): output RMSE / noise and σ RMSE per recording.

The default set is ``hillmj reconstruct --bundled default`` (iso_clean_0.94, iso_clean_1.00,
iso_artefact_1.00, iso_plateau_0.94, conc_100g); the noise is the generator's (0.05 N, 5 µm).
The bar of the issue: output RMSE ≤ 3 × noise on every recording and σ RMSE ≤ 0.12.

Usage: ``python benchmarks/bench_rl_default.py [--iso POLICY.zip] [--conc POLICY.zip]
[--fine-tune-steps N] [--fine-tune-method ars|ppo]`` (default: the shipped policies, no
fine-tuning; a few seconds, or about 0.3-0.5 s per thousand ARS fine-tuning steps per recording
on one core of the 2-core machine; the bar is met with ``--fine-tune-steps 82000``,
docs/control.md).
"""

from __future__ import annotations

import argparse
import sys
import time

from hillmj.reconstruction.job import prepare_jobs
from hillmj.reconstruction.methods.rl import FINE_TUNE_BUDGET, reconstruct_rl
from hillmj.recordings import bundled_recordings

DEFAULT = ("iso_clean_0.94", "iso_clean_1.00", "iso_artefact_1.00", "iso_plateau_0.94", "conc_100g")
NOISE = {"isometric": 0.05, "concentric": 5e-6}  # the generator's noise [N, m]


HEADER = (
    "| recording | output RMSE / noise | σ RMSE | fine-tuning steps | ARS iterations | wall time |",
    "|---|---|---|---|---|---|",
)


def rows(iso=None, conc=None, fine_tune_steps=0, fine_tune_method="ars", seed=0):
    """One Markdown row per default recording (policies: the shipped ones where None)."""
    files = {p.stem: p for p in bundled_recordings()}
    for job in prepare_jobs([files[s] for s in DEFAULT]):
        policy = conc if job.recording.mode == "concentric" else iso
        t0 = time.perf_counter()
        r = reconstruct_rl(job.setup.muscle, job.setup.protocol, job.recording, policy=policy,
                           fine_tune_steps=fine_tune_steps, fine_tune_method=fine_tune_method,
                           seed=seed)  # fmt: skip
        yield (f"| {job.stem} | {r.output_rmse / NOISE[r.mode]:.2f} | {r.sigma_rmse:.3f} | "
               f"{r.n_model_evaluations - len(r.details['control_sigma'])} | {r.iterations} | "
               f"{time.perf_counter() - t0:.1f} s |")  # fmt: skip


def run() -> list[str]:
    """For benchmarks/run.py: the shipped policies fine-tuned within issue 15's budget (about 2.5 min)."""
    title = f"### RL on the default set, fine-tuned within FINE_TUNE_BUDGET = {FINE_TUNE_BUDGET} steps (bar: ≤ 3 × noise, σ RMSE ≤ 0.12)"
    return [title, "", *HEADER, *rows(fine_tune_steps=FINE_TUNE_BUDGET)]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iso", default=None, help="isometric policy (default: the shipped one)")
    ap.add_argument("--conc", default=None, help="concentric policy (default: the shipped one)")
    ap.add_argument("--fine-tune-steps", type=int, default=0)
    ap.add_argument("--fine-tune-method", choices=("ars", "ppo"), default="ars")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    print("\n".join(HEADER))
    for row in rows(args.iso, args.conc, args.fine_tune_steps, args.fine_tune_method, args.seed):
        print(row, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
