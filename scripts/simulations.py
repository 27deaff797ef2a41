"""The thesis simulations: the four contraction modes on the default muscle (the first demo).

Writes, into --out, one CSV per experiment (ten isometric lengths, ten isotonic loads, six
quick-release masses, eight concentric masses), an overview figure per mode, and the
Chapter 2 stability figures; prints where they are. Refuses to overwrite without --force.

    python scripts/simulations.py --out out/simulations [--force] [--preset piglet_soleus] [--activation start]
"""

from __future__ import annotations

import argparse
import sys
import time

import hillmj
from hillmj.cli import main as cli_main
from hillmj.io import OutputDir
from hillmj.plots import plot_simulations
from hillmj.protocols import thesis_protocols

MODES = ("isometric", "isotonic", "quick_release", "concentric")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/simulations")
    ap.add_argument("--force", action="store_true")
    ap.add_argument("--preset", default="piglet_soleus")
    ap.add_argument("--activation", default="start")
    args = ap.parse_args(argv)
    out = OutputDir(args.out, force=args.force)
    names = [f"{m}.png" for m in MODES]
    try:
        out.check(names + ["stability/stability.md"])
    except FileExistsError as exc:
        print(f"simulations: {exc} (pass --force)", file=sys.stderr)
        return 2
    muscle = hillmj.load_muscle(args.preset, activation=args.activation)
    with out:
        t0 = time.perf_counter()
        for mode in MODES:
            protos = thesis_protocols(mode)
            results = [hillmj.simulate(muscle, p) for p in protos]
            labels = []
            for p, r in zip(protos, results):
                tag = {"isometric": f"{p.l_mtc_rel:.2f}lref", "isotonic": f"{getattr(p, 'load', 0):g}N"}.get(
                    mode, f"{getattr(p, 'mass', 0) * 1000:g}g"
                )
                labels.append(tag)
                out.write_csv(f"{mode}/{mode}_{tag}.csv", r.columns())
            out.write_figure(
                f"{mode}.png",
                plot_simulations(results, labels, title=f"{mode}: thesis protocol set ({muscle.variant})"),
            )
    stab = ["stability", "--out", str(out.root / "stability")] + (["--force"] if args.force else [])
    code = cli_main(stab)
    print(
        f"simulations: {sum(len(thesis_protocols(m)) for m in MODES)} simulations in {time.perf_counter() - t0:.1f} s"
    )
    print(f"simulations: results in {out.root.resolve()}")
    return code


if __name__ == "__main__":
    sys.exit(main())
