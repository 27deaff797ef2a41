"""``hillmj estimate``: switching times, parameter fits, the twin experiment and the S_e design (thesis Ch 4).

Analyses (the first argument):

* ``switching``  t*_start, t*_end and the EMDs of force recordings (curvature method, §4.2.2)
* ``fit``        least-squares estimate of a parameter subset from isometric recordings (Eq 4.8)
* ``twin``       refits of Models 1-5b to the bundled Model 5b recordings (or new synthetic ones;
                 Table 4.1 analogue), and the recovery of Λ_D,H plus R_SE and ν_des
* ``design``     rectangle-wave stimulations maximising the S_e sensitivity (§4.3.4)

A recording is the project's format (:mod:`hillmj.recordings`): a CSV with ``time_s`` and
``force_N`` and a JSON sidecar with the MTC length (``hillmj estimate twin`` writes such pairs);
``FILE@L_MTC_REL`` gives or overrides the relative length.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from ..io import OutputDir
from .common import add_muscle_options, muscle_from_args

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
    g.add_argument("--f-max", type=float, default=None, help="F_max for the EMD threshold [N] (default: the muscle's)")
    g.add_argument("--smooth", type=float, default=None, help="Savitzky-Golay window before differentiating [s]")
    g.add_argument("--stimulation", default="curvature", choices=("curvature", "truth", "nominal"),
                   help="fit: switching times by the curvature method, from a synthetic recording's sidecar "
                        "(truth), or the nominal 0.1-1.1 s")  # fmt: skip
    f = p.add_argument_group("fit")
    f.add_argument("--params", default="a_rel0,b_rel0,f_e,s_e,l_rho,rho_c,nu,m,q0",
                   help="parameters to fit, names or groups (default Λ_D,H of Eq 4.6)")  # fmt: skip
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
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    out = OutputDir(args.out, force=args.force)
    written = {"switching": _switching, "fit": _fit, "twin": _twin, "design": _design}[args.analysis](args, out)
    print("wrote " + ", ".join(str(out.root / n) for n in written))
    return 0


def _read(spec: str):
    """A recording from ``FILE[@L_MTC_REL]`` (the length overrides the sidecar's)."""
    from ..recordings import read_recording

    path, _, rel = spec.partition("@")
    try:
        l_rel = float(rel) if rel else None
    except ValueError:
        raise ValueError(f"--recording {spec!r} is invalid: {rel!r} is not a relative length") from None
    rec = read_recording(path, l_mtc_rel=l_rel)
    if rel:  # an explicit relative length wins over an absolute one in the sidecar
        rec = rec.with_meta(mode="isometric")
        rec.meta.pop("l_mtc", None)
    if rec.force is None:
        raise ValueError(f"recording {path!r} has no force_N column")
    return Path(path), rec


def _switching(args, out: OutputDir) -> list[str]:
    from ..sensitivity.estimation import switching_times
    from ..sensitivity.plots import plot_switching_times

    if not args.recording:
        raise ValueError("no recordings given: pass --recording FILE")
    names = ["switching_times.csv"] + [f"switching_{Path(s.partition('@')[0]).stem}.png" for s in args.recording]
    out.check(names)
    f_max = args.f_max if args.f_max is not None else muscle_from_args(args).ce.f_max
    rows = []
    for spec, fig_name in zip(args.recording, names[1:]):
        path, rec = _read(spec)
        st = switching_times(rec.t, rec.force, f_max=f_max, smooth=args.smooth)
        rows.append((path.name, st))
        out.write_figure(fig_name, plot_switching_times(rec.t, rec.force, st))
    out.write_csv("switching_times.csv", {
        "recording": [r[0] for r in rows],
        "t_start_s": np.array([r[1].t_on for r in rows]), "t_end_s": np.array([r[1].t_off for r in rows]),
        "emd_cc_s": np.array([r[1].emd_on for r in rows]), "emd_ec_s": np.array([r[1].emd_off for r in rows]),
        "threshold_N": np.array([r[1].threshold for r in rows]),
    })  # fmt: skip
    return names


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


def _fit(args, out: OutputDir) -> list[str]:
    from ..sensitivity.estimation import experiment_from_recording, fit_parameters
    from ..sensitivity.plots import plot_recordings
    from ..simulate import simulate

    if not args.recording:
        raise ValueError("no recordings given: pass --recording FILE[@L_MTC_REL]")
    names = ["fit_parameters.csv", "fit_residuals.csv", "fit.json", "fit.png"]
    out.check(names)
    muscle = muscle_from_args(args)
    f_max = args.f_max if args.f_max is not None else muscle.ce.f_max
    recs = []
    for spec in args.recording:
        _, rec = _read(spec)
        recs.append(experiment_from_recording(rec, stimulation=args.stimulation, f_max=f_max, smooth=args.smooth))
    params = [p.strip() for p in args.params.split(",") if p.strip()]
    from tqdm.auto import tqdm

    with tqdm(desc="model evaluations", unit="eval") as bar:
        fit = fit_parameters(muscle, recs, params, bounds=_bounds(args.bound), max_nfev=args.max_nfev,
                             progress=lambda k, cost: (bar.update(1), bar.set_postfix(cost=f"{cost:.4g}")))  # fmt: skip
    out.write_csv("fit_parameters.csv", fit.as_columns())
    labels = [r.label for r in recs]
    out.write_csv("fit_residuals.csv", {
        "recording": labels, "start_N": np.array([fit.start_residual_norms[k] for k in labels]),
        "fit_N": np.array([fit.residual_norms[k] for k in labels]),
    })  # fmt: skip
    out.write_json("fit.json", {
        "success": fit.success, "message": fit.message, "evaluations": fit.n_evaluations, "rms_N": fit.rms,
        "condition": fit.condition, "active_bounds": list(fit.active_bounds),
        "switching_times": {r.label: list(map(float, r.protocol.get_stimulation().times)) for r in recs},
    })  # fmt: skip
    models = {
        "start": [simulate(muscle, r.protocol, t_eval=r.t).F_MTC for r in recs],
        "fit": [simulate(fit.muscle, r.protocol, t_eval=r.t).F_MTC for r in recs],
    }
    out.write_figure("fit.png", plot_recordings(recs, models))
    return names


def _twin(args, out: OutputDir) -> list[str]:
    from ..recordings import write_recording
    from ..sensitivity.estimation import bundled_experiments, twin_experiment, twin_recordings
    from ..sensitivity.plots import plot_recordings
    from ..simulate import simulate

    if args.synthetic:
        recs = twin_recordings(noise=args.noise, seed=args.seed, artefacts=args.artefacts)
    else:
        recs = bundled_experiments("artefact" if args.artefacts else "clean")
    if args.quick:
        recs = [r for r in recs if r.label in ("0.91", "1.00", "1.06")]
    names = ["table_4_1.csv", "table_4_1.md", "recovery.csv", "recovery_model5b.csv", "twin_fits.png"]
    names += [f"recordings/recording_{r.label}.{ext}" for r in recs for ext in ("csv", "json")]
    out.check(names)
    from tqdm.auto import tqdm

    with tqdm(total=7, desc="twin experiment", unit="model") as bar:
        tw = twin_experiment(recs, progress=lambda name: (bar.set_postfix(model=name), bar.update(1)))
    cols = tw.table_4_1()
    out.write_csv("table_4_1.csv", cols)
    models = [k for k in cols if k != "l_mtc_rel"]
    md = ["| l_MTC/l_ref | " + " | ".join(models) + " |", "|---|" + "---|" * len(models)]
    for i, lab in enumerate(cols["l_mtc_rel"]):
        md.append(f"| {lab} | " + " | ".join(f"{cols[m][i]:.2f}" for m in models) + " |")
    out.write_text("table_4_1.md", "\n".join(md) + "\n")
    out.write_csv("recovery.csv", tw.recovery("recovery"))
    out.write_csv("recovery_model5b.csv", tw.recovery("model5b"))
    for rec in recs:
        write_recording(out, f"recordings/recording_{rec.label}", rec.recording)
    fitted = {k: [simulate(f.muscle, r.protocol, t_eval=r.t).F_MTC for r in recs] for k, f in tw.fits.items()
              if k != "recovery"}  # fmt: skip
    out.write_figure("twin_fits.png", plot_recordings(recs, fitted))
    return names


def _design(args, out: OutputDir) -> list[str]:
    from ..protocols import Isometric
    from ..sensitivity.design import rectangle_wave, se_design_search
    from ..sensitivity.local import forward_sensitivities
    from ..sensitivity.plots import plot_se_traces
    from ..stimulation import Stimulation

    names = ["se_design.csv", "se_design.md", "se_traces.png"]
    out.check(names)
    muscle = muscle_from_args(args)
    grid = (
        {"amplitudes": (0.1, 0.2, 0.4), "frequencies": (1.0, 2.0, 4.0), "means": (0.2, 0.5), "lengths": (0.94, 1.03)}
        if args.quick
        else {"amplitudes": (0.05, 0.1, 0.2, 0.3, 0.4), "frequencies": (1.0, 2.0, 3.0, 4.0, 6.0, 10.0),
              "means": (0.1, 0.2, 0.3, 0.5, 0.7), "lengths": (0.85, 0.88, 0.91, 0.94, 0.97, 1.0, 1.03, 1.06, 1.08, 1.1)}
    )  # fmt: skip
    res = se_design_search(muscle, workers=args.workers, scheduler=args.scheduler, progress=True, **grid)
    out.write_csv("se_design.csv", res.as_columns())
    lines = [
        "# S_e experiment design (thesis §4.3.4)", "",
        f"Norms of S̃_Se(t) on [0, 1.6] s sampled every 1 ms ({res.n_samples} samples): L∞ = max |S̃|, "
        "L2 = (∫ S̃² dt)^½ (continuous), L2_discrete = (Σ S̃(t_k)²)^½. A continuous L2 cannot exceed "
        f"L∞·√1.6 = {math.sqrt(1.6):.3f}·L∞, so the thesis' 0.76 next to L∞ 0.117 is a discrete norm.", "",
        "| design | a_R | f_R [Hz] | d_R | l_MTC/l_ref | L∞ | L2 | L2_discrete |", "|---|---|---|---|---|---|---|---|",
    ]  # fmt: skip
    for lab, n in (("best L∞", res.best_linf), ("best L2 among best L∞", res.best_l2)):
        lines.append(f"| {lab} | {n.amplitude:g} | {n.frequency:g} | {n.mean:g} | {n.l_mtc_rel:g} | {n.linf:.4f} | "
                     f"{n.l2:.4f} | {n.l2_discrete:.4f} |")  # fmt: skip
    for n in res.reference:
        lines.append(f"| pulse σ̄ | - | - | - | {n.l_mtc_rel:g} | {n.linf:.4f} | {n.l2:.4f} | {n.l2_discrete:.4f} |")
    lines.append("| thesis σ_R* | 0.2 | 2 | 0.5 | 1.03 | 0.117 | 0.76 (?) | - |")
    out.write_text("se_design.md", "\n".join(lines) + "\n")
    traces = {}
    b = res.best_l2
    for lab, stim, rel, s0 in (
        (f"best: a={b.amplitude:g}, f={b.frequency:g} Hz, d={b.mean:g}", rectangle_wave(b.amplitude, b.frequency, b.mean), b.l_mtc_rel, b.mean),
        ("thesis σ_R*: a=0.2, f=2 Hz, d=0.5", rectangle_wave(0.2, 2.0, 0.5), 1.03, 0.5),
        (f"pulse σ̄ at {b.l_mtc_rel:g}", Stimulation.pulse(0.1, 1.1), b.l_mtc_rel, 0.0),
    ):  # fmt: skip
        from ..equilibrium import find_equilibrium

        protocol = Isometric(l_mtc_rel=rel, stimulation=stim)
        eq = find_equilibrium(muscle, protocol.initial_length(muscle), s0)
        r = forward_sensitivities(
            muscle, protocol, ["s_e"], initial="fixed", initial_state=(eq.q, eq.l_ce, eq.l_mtc, 0)
        )
        traces[lab] = (r.t, r.normalised("F_MTC")[:, 0], stim(r.t))
    out.write_figure("se_traces.png", plot_se_traces(traces))
    return names
