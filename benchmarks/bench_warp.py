"""MuJoCo Warp benchmark: world-steps/s of Hill muscles over native muscles in the same engine.

The MyoSuite elbow (``myoelbow_1dof6muscles.xml``) twice in :class:`hillmj.warp.Batch`: as shipped
(six native MuJoCo muscles, run by mujoco_warp's own kernels) and converted by ``hillmj convert``
(six Hill muscles, run by hillmj.warp's kernels), at the model's 2 ms step and constant stimulation
0.5, for nworld from 1 to 4096. As in bench_mujoco, the figure is the median over ``PAIRS`` pairs of
adjacent short slices (the two models in random order within a pair) of the ratio Hill/native, so
that the shared machine's drifting speed cancels; the steps/s columns are the slices' medians.
Warp's kernels are loaded (compiled on a cold cache) before any slice.

Run with ``python benchmarks/bench_warp.py [--device cuda] [--nworld 1 64 ...]``, which also writes
the table to benchmarks/results/bench_warp.md (first line: machine, device, date), or through
``python benchmarks/run.py bench_warp`` (CPU device, Markdown to stdout).
"""

from __future__ import annotations

import argparse
import datetime
import random
import statistics
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

HERE = Path(__file__).resolve().parent
NWORLDS = (1, 16, 64, 256, 1024, 4096)
PAIRS = 5
SLICE_SECONDS = 0.4


def models() -> tuple[mujoco.MjModel, mujoco.MjModel]:
    import myo_sim

    from hillmj.mujoco import conversion

    path = Path(myo_sim.__file__).parent / "models" / "legacy" / "elbow" / "myoelbow_1dof6muscles.xml"
    return conversion(path).spec.compile(), mujoco.MjModel.from_xml_path(str(path))


def _slice(batch, nstep: int) -> float:
    """world-steps/s of nstep steps."""
    t = time.perf_counter()
    batch.step(nstep)
    batch.qpos  # noqa: B018 - waits for the device
    return batch.nworld * nstep / (time.perf_counter() - t)


def measure(nworld: int, device: str, hill_model, native_model) -> tuple[float, float, float, float, float]:
    """(Hill steps/s, native steps/s, median ratio, its lower and upper quartile) at nworld."""
    from hillmj.warp import Batch

    batches = {}
    for name, model in (("hill", hill_model), ("native", native_model)):
        b = Batch(model, nworld, device=device)
        b.ctrl = np.full(model.nu, 0.5)
        b.step()  # kernels loaded
        t = time.perf_counter()
        b.step(2)
        b.qpos  # noqa: B018
        per_step = (time.perf_counter() - t) / 2
        batches[name] = (b, max(1, int(SLICE_SECONDS / max(per_step, 1e-9))))
    speeds = {"hill": [], "native": []}
    ratios = []
    rng = random.Random(nworld)
    for _ in range(PAIRS):
        order = ["hill", "native"]
        rng.shuffle(order)
        got = {name: _slice(batches[name][0], batches[name][1]) for name in order}
        for name in got:
            speeds[name].append(got[name])
        ratios.append(got["hill"] / got["native"])
    q = statistics.quantiles(ratios, n=4) if len(ratios) > 1 else [ratios[0]] * 3
    return statistics.median(speeds["hill"]), statistics.median(speeds["native"]), statistics.median(ratios), q[0], q[2]


def run(device: str = "cpu", nworlds: tuple[int, ...] = NWORLDS) -> list[str]:
    import warp as wp

    wp.config.quiet = True
    hill_model, native_model = models()
    lines = [
        f"### MuJoCo Warp: Hill over native muscles, myoelbow_1dof6muscles, device {wp.get_device(device).name}"
        f" ({wp.get_device(device).alias})",
        "",
        "| nworld | Hill world-steps/s | native world-steps/s | Hill/native (median) | quartiles |",
        "|---:|---:|---:|---:|---|",
    ]
    for n in nworlds:
        hill, native, ratio, lo, hi = measure(n, device, hill_model, native_model)
        lines.append(f"| {n} | {hill:,.0f} | {native:,.0f} | {ratio:.2f} | {lo:.2f}-{hi:.2f} |")
    return lines


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="cpu", help="Warp device: cpu, cuda, cuda:0 (default cpu)")
    parser.add_argument("--nworld", type=int, nargs="+", default=list(NWORLDS))
    args = parser.parse_args(argv)
    sys.path.insert(0, str(HERE))
    import run as harness

    start, load_start = datetime.datetime.now(datetime.UTC), harness.load_average()
    body = "\n".join(run(args.device, tuple(args.nworld)))
    head = harness.label(start, load_start).removesuffix(".") + f", Warp device {args.device}."
    print(harness.write("bench_warp", head, body), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
