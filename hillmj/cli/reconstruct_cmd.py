"""``hillmj reconstruct``: recover σ(t) behind recorded forces/lengths with several methods."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ..io import OutputDir

ALL = ("ocp", "asm", "direct", "rl")


def register(sub) -> None:
    p = sub.add_parser(
        "reconstruct",
        help="reconstruct the stimulation behind a recording (ocp, asm, rl, direct) and report",
        description=(
            "Reconstruct σ(t) from a recording (CSV: time_s, force_N and/or l_mtc_m; sidecar JSON with metadata) "
            "or every recording in a directory; write one CSV per method, summary.json, report.md, report.png."
        ),
    )
    p.add_argument("recording", help="recording CSV, or a directory of recordings")
    p.add_argument("--mode", choices=("isometric", "concentric"), default=None, help="default: from the sidecar")
    p.add_argument("--l-mtc", type=float, default=None, help="MTC length [m] (isometric; default: sidecar)")
    p.add_argument("--mass-kg", type=float, default=None, help="lifted mass [kg] (concentric; default: sidecar)")
    p.add_argument("--method", default="all", help="ocp, asm, rl, direct, a comma list, or all (default)")
    p.add_argument(
        "--activation", default=None, help="activation variant (hatze, zajac, model5b, ...; default: sidecar)"
    )
    p.add_argument("--preset", default=None, help="muscle preset (default: sidecar, else piglet_soleus)")
    p.add_argument(
        "--engine", choices=("reference", "mujoco"), default="reference", help="forward model (default %(default)s)"
    )
    p.add_argument("--alpha", type=float, default=1e-3, help="regularisation weight α of J (default %(default)s)")
    p.add_argument("--out", required=True)
    p.add_argument("--force", action="store_true")
    p.add_argument("--video", action="store_true", help="also render the MuJoCo rig replaying the best reconstruction")
    p.set_defaults(func=run)


def _methods(spec: str) -> list[str]:
    names = list(ALL) if spec == "all" else [s.strip() for s in spec.split(",") if s.strip()]
    if not names:
        raise ValueError(f"--method {spec!r} is invalid: expected ocp, asm, rl, direct, a comma list or all")
    return names


def run(args: argparse.Namespace) -> int:
    from .. import reconstruct as R
    from ..recordings import read_recording

    src = Path(args.recording)
    files = sorted(src.glob("*.csv")) if src.is_dir() else [src]
    if not files:
        raise ValueError(f"no recordings (*.csv) in {src}")
    methods = _methods(args.method)
    for m in methods:
        R.method_available(m)
    if args.engine == "mujoco" or args.video:
        import importlib.util

        if importlib.util.find_spec("hillmj.mujoco.rigs") is None:
            raise ImportError("the MuJoCo engine is not available in this installation")
    # everything is read and resolved before anything is written
    jobs = []
    for f in files:
        rec = read_recording(f)
        setup = R.setup_for(rec, mode=args.mode, preset=args.preset, activation=args.activation, l_mtc=args.l_mtc,
                            mass=args.mass_kg, alpha=args.alpha)  # fmt: skip
        jobs.append((f.stem, rec, setup))
    multi = len(jobs) > 1
    out = OutputDir(args.out, force=args.force)
    names = ["summary.json", "report.md", "report.png"] + [
        (f"{stem}/" if multi else "") + f"{m}.csv" for stem, _, _ in jobs for m in methods
    ]
    out.check(names)
    summary: dict = {}
    figures = {}
    for stem, rec, setup in jobs:
        results = R.reconstruct(rec, methods, setup)
        prefix = f"{stem}/" if multi else ""
        col = "force_N" if setup.mode == "isometric" else "l_mtc_m"
        for r in results:
            out.write_csv(f"{prefix}{r.method}.csv", {"time_s": r.t, "sigma": r.sigma, col: r.output})
        summary[stem] = {"mode": setup.mode, "muscle": f"{setup.muscle.name}/{setup.muscle.variant}",
                         "alpha": setup.alpha, "methods": {r.method: r.summary() for r in results}}  # fmt: skip
        figures[stem] = (rec, setup, results)
    from ..plotting import plot_reconstructions

    out.write_json("summary.json", summary)
    out.write_text("report.md", _markdown(summary))
    out.write_figure("report.png", plot_reconstructions(figures))
    print(f"reconstructed {len(jobs)} recording(s) with {', '.join(methods)}; report: {out.root / 'report.md'}")
    return 0


def _fmt(x, spec=".3g"):
    return "–" if x is None or (isinstance(x, float) and not np.isfinite(x)) else format(x, spec)


def _markdown(summary: dict) -> str:
    methods = sorted({m for s in summary.values() for m in s["methods"]})
    lines = ["# Stimulation reconstruction", ""]
    lines.append(
        "Objective J = ½∫(y − ȳ)² dt + α/2 ∫σ² dt of the reference model under each σ(t); output RMSE in N (isometric) or m (concentric)."
    )
    lines.append("")
    header = (
        "| recording | "
        + " | ".join(f"J {m}" for m in methods)
        + " | "
        + " | ".join(f"σ RMSE {m}" for m in methods)
        + " |"
    )
    lines += [header, "|" + "---|" * (1 + 2 * len(methods))]
    totals = {m: 0.0 for m in methods}
    for stem, s in summary.items():
        row = [stem]
        for m in methods:
            j = s["methods"].get(m, {}).get("objective", {}).get("total")
            totals[m] += j if j is not None and np.isfinite(j) else np.nan
            row.append(_fmt(j))
        row += [_fmt(s["methods"].get(m, {}).get("sigma_rmse")) for m in methods]
        lines.append("| " + " | ".join(row) + " |")
    if len(summary) > 1:
        lines.append("| Σ | " + " | ".join(_fmt(totals[m]) for m in methods) + " |" + " |" * len(methods))
    lines += [
        "",
        "| recording | method | output RMSE | σ RMSE | iterations | wall time [s] | status |",
        "|---|---|---|---|---|---|---|",
    ]
    for stem, s in summary.items():
        for m, r in s["methods"].items():
            lines.append(
                f"| {stem} | {m} | {_fmt(r['output_rmse'])} | {_fmt(r['sigma_rmse'])} | {_fmt(r['iterations'], 'd') if r['iterations'] is not None else '–'} | {_fmt(r['wall_time_s'], '.2f')} | {r['status']} |"
            )
    return "\n".join(lines) + "\n"
