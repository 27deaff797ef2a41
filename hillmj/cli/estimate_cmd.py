"""``hillmj estimate``: switching times, parameter fits, the twin experiment and the S_e design (thesis Ch 4).

Analyses (the first argument):

* ``switching``  t*_start, t*_end and the EMDs of force recordings (curvature method, §4.2.2)
* ``fit``        least-squares estimate of a parameter subset from isometric recordings (Eq 4.8), or
                 from recordings along a prescribed length (``--mode prescribed``: the MTC follows
                 each recording's l_mtc_m)
* ``twin``       refits of Models 1-5b to the bundled Model 5b recordings (or new synthetic ones;
                 Table 4.1 analogue), and the recovery of Λ_D,H plus R_SE and ν_des
* ``design``     rectangle-wave stimulations maximising the S_e sensitivity (§4.3.4)

A recording is the project's format (:mod:`hillmj.recordings`): a CSV with ``time_s`` and
``force_N`` and a JSON sidecar with the MTC length (``hillmj estimate twin`` writes such pairs);
``FILE@L_MTC_REL`` gives or overrides the relative length.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..io import OutputDir
from ..recordings import read_recording
from ..sensitivity import report as R
from .common import add_muscle_options, check_params_option, muscle_from_args

ANALYSES = ("switching", "fit", "twin", "design")


def register(sub) -> None:
    p = sub.add_parser(
        "estimate",
        help="switching times, parameter estimation, twin experiment, S_e design (thesis Ch 4)",
        description=__doc__.split("\n\n", 1)[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("analysis", choices=ANALYSES)
    add_muscle_options(p)
    g = p.add_argument_group("recordings")
    g.add_argument("--recording", action="append", default=[], metavar="FILE[@L_MTC_REL]",
                   help="a recording CSV (time_s, force_N); repeat for several")  # fmt: skip
    g.add_argument("--mode", choices=("isometric", "prescribed"), default=None,
                   help="fit: the experiment of every recording (default: its sidecar's, else isometric); prescribed: "
                        "the MTC follows the recording's l_mtc_m column")  # fmt: skip
    g.add_argument("--f-max", type=float, default=None, help="F_max for the EMD threshold [N] (default: the muscle's)")
    g.add_argument("--smooth", type=float, default=None, help="Savitzky-Golay window before differentiating [s]")
    g.add_argument("--stimulation", default="curvature", choices=("curvature", "truth", "nominal"),
                   help="fit: switching times by the curvature method, from a synthetic recording's sidecar "
                        "(truth), or the nominal 0.1-1.1 s")  # fmt: skip
    f = p.add_argument_group("fit")
    f.add_argument("--fit", default="a_rel0,b_rel0,f_e,s_e,l_rho,rho_c,nu,m,q0", metavar="NAMES",
                   help="parameters to fit, a comma list of names or groups (default Λ_D,H of Eq 4.6); the "
                        "fitted muscle is written to params.json, which --params reads back")  # fmt: skip
    f.add_argument("--bound", action="append", default=[], metavar="NAME=LO:HI", help="bounds of a parameter")
    f.add_argument("--max-nfev", type=int, default=60, help="model evaluations (default %(default)s)")
    t = p.add_argument_group("twin")
    t.add_argument("--synthetic", action="store_true",
                   help="generate new recordings (--noise, --seed) instead of the bundled Model 5b set")  # fmt: skip
    t.add_argument("--noise", type=float, default=0.05, help="Gaussian noise [N] (default %(default)s)")
    t.add_argument(
        "--artefacts", action="store_true", help="recordings with fatigue and passive offsets (model errors)"
    )
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--quick", action="store_true", help="twin: three lengths; design: a coarse grid")
    d = p.add_argument_group("design")
    d.add_argument("--workers", type=int, default=None, help="local worker processes (default: cores)")
    d.add_argument("--scheduler", default=None, help="Dask scheduler address")
    o = p.add_argument_group("output")
    o.add_argument("--out", required=True, help="output directory")
    o.add_argument("--force", action="store_true", help="overwrite existing files")
    p.set_defaults(func=run, params_renamed_to="--fit")


def run(args: argparse.Namespace) -> int:
    check_params_option(args)
    with OutputDir(args.out, force=args.force) as out:
        return _run(args, out)


def _run(args: argparse.Namespace, out: OutputDir) -> int:
    if args.analysis == "switching":
        f_max = args.f_max if args.f_max is not None else muscle_from_args(args).ce.f_max
        written = R.write_switching_times(out, [_read(spec, args.mode) for spec in args.recording], f_max=f_max,
                                          smooth=args.smooth)  # fmt: skip
    elif args.analysis == "fit":
        muscle = muscle_from_args(args)
        written = R.write_fit(out, muscle, [_read(spec, args.mode)[1] for spec in args.recording],
                              [p.strip() for p in args.fit.split(",") if p.strip()], stimulation=args.stimulation,
                              f_max=args.f_max if args.f_max is not None else muscle.ce.f_max, smooth=args.smooth,
                              bounds=_bounds(args.bound), max_nfev=args.max_nfev)  # fmt: skip
    elif args.analysis == "twin":
        written = R.write_twin(out, synthetic=args.synthetic, noise=args.noise, seed=args.seed,
                               artefacts=args.artefacts, quick=args.quick)  # fmt: skip
    else:
        written = R.write_se_design(out, muscle_from_args(args), quick=args.quick, workers=args.workers,
                                    scheduler=args.scheduler)  # fmt: skip
    print("wrote " + ", ".join(str(out.root / n) for n in written))
    return 0


def _read(spec: str, mode: str | None = None):
    """A recording from ``FILE[@L_MTC_REL]`` (the length overrides the sidecar's; ``mode`` the
    sidecar's mode)."""
    path, _, rel = spec.partition("@")
    try:
        l_rel = float(rel) if rel else None
    except ValueError:
        raise ValueError(f"--recording {spec!r} is invalid: {rel!r} is not a relative length") from None
    rec = read_recording(path, l_mtc_rel=l_rel)
    for text in rec.warnings:
        print(f"hillmj estimate: warning: {text}", file=sys.stderr)
    if rel:  # an explicit relative length wins over an absolute one in the sidecar
        rec = rec.with_meta(mode="isometric")
        rec.meta.pop("l_mtc", None)
    if mode is not None:
        rec = rec.with_meta(mode=mode)
    if rec.force is None:
        raise ValueError(f"recording {path!r} has no force_N column")
    return Path(path), rec


def _bounds(items) -> dict[str, tuple[float, float]]:
    out = {}
    for item in items:
        name, _, rng = item.partition("=")
        lo, _, hi = rng.partition(":")
        try:
            out[name.strip()] = (float(lo), float(hi))
        except ValueError:
            raise ValueError(f"--bound {item!r} is invalid: expected NAME=LO:HI") from None
    return out
