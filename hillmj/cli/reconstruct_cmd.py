"""``hillmj reconstruct``: recover σ(t) behind recorded forces/lengths with several methods,
and report them side by side (the main job; ``make demo`` runs it on the bundled default set)."""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import warnings
from pathlib import Path

import numpy as np

from ..io import OutputDir
from .common import add_muscle_options, muscle_from_args, number_or

NO_CSV = ("failed", "unsupported")
"""Statuses whose method writes no CSV (summary.json and the report carry the reason)."""

END_WINDOW_S = 0.05
"""The end of a recording whose σ the reconstruction cannot see: the activation and the
electro-mechanical delay take longer than this to show in the output."""


def register(sub) -> None:
    from ..control.reconstruct import ENGINES
    from ..reconstruct import DEFAULT_ALPHA

    p = sub.add_parser(
        "reconstruct",
        help="reconstruct the stimulation behind recordings (ocp, asm, direct, rl) and report",
        description=(
            "Reconstruct σ(t) from a recording (CSV: time_s, force_N and/or l_mtc_m, optional sigma; metadata from "
            "the options or a JSON sidecar with the same stem), every recording in a directory, or a bundled set. "
            "Every method's σ is replayed on one forward model and scored alike. Writes <method>.csv per "
            "recording, summary.json, report.md, report.png and with --video an MP4 of the MuJoCo rig replaying "
            "the best reconstruction beside the recording."
        ),
    )
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("recording", nargs="?", help="recording CSV, or a directory of recordings")
    src.add_argument("--bundled", metavar="SET", help="a bundled set: default, clean, artefact, pattern, concentric")
    g = p.add_argument_group("experiment (default: the sidecar)")
    g.add_argument("--mode", choices=("isometric", "concentric"), default=None)
    g.add_argument("--l-mtc", type=float, default=None, help="MTC length [m] (isometric) or initial length")
    g.add_argument("--mass-kg", type=float, default=None, help="lifted mass [kg] (concentric)")
    add_muscle_options(p, from_recording=True)
    m = p.add_argument_group("reconstruction")
    m.add_argument("--method", default="all", help="ocp, asm, direct, rl, a comma list, or all (default)")
    m.add_argument("--engine", choices=ENGINES, default="reference",
                   help="forward model the σ are replayed and scored on (default %(default)s)")  # fmt: skip
    m.add_argument("--timestep", type=float, default=None,
                   help="MuJoCo timestep [s] for --engine mujoco (default: the rig's 0.1 ms; 0.5 ms is 2-5x faster "
                        "at about 0.002 %% F_max)")  # fmt: skip
    m.add_argument("--alpha", type=number_or("auto"), default=DEFAULT_ALPHA,
                   help="regularisation weight α of J (Eq 7.18), or auto: per recording by the discrepancy "
                        "principle (default %(default)s)")  # fmt: skip
    o = p.add_argument_group("output")
    o.add_argument("--out", required=True, help="output directory")
    o.add_argument("--force", action="store_true", help="overwrite existing result files")
    o.add_argument("--video", action="store_true", help="render the MuJoCo rig replaying the best reconstruction")
    o.add_argument("--video-of", metavar="STEM", default=None,
                   help="which recording to film in a multi-recording run (default: the first)")  # fmt: skip
    o.add_argument("--no-progress", action="store_true", help="no progress output")
    p.set_defaults(func=run)


def _methods(spec: str) -> list[str]:
    from ..control.reconstruct import METHOD_NAMES

    names = list(METHOD_NAMES) if spec == "all" else [s.strip() for s in spec.split(",") if s.strip()]
    if not names:
        raise ValueError(f"--method {spec!r} is invalid: expected ocp, asm, direct, rl, a comma list or all")
    return list(dict.fromkeys(names))


def _files(args) -> list[Path]:
    from ..recordings import bundled_recordings

    if args.bundled:
        return bundled_recordings(args.bundled)
    src = Path(args.recording)
    if src.is_dir():
        files = sorted(src.glob("*.csv"))
        if not files:
            raise ValueError(f"no recordings (*.csv) in {src}")
        return files
    if not src.is_file():
        raise FileNotFoundError(f"recording {src} does not exist")
    return [src]


@dataclasses.dataclass
class _Job:
    stem: str
    recording: object
    setup: object
    warnings: list[str]
    results: list = dataclasses.field(default_factory=list)
    alpha: float = float("nan")
    alpha_choice: object = None
    truth_objective: object = None
    truth_output: object = None


def _captured(fn, *a, **kw):
    """Call fn, returning (result, unique warning texts of the reconstruction layer)."""
    from ..control import TargetOutOfReachWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", TargetOutOfReachWarning)
        value = fn(*a, **kw)
    texts = [str(w.message) for w in caught if issubclass(w.category, TargetOutOfReachWarning)]
    return value, list(dict.fromkeys(texts))


def run(args: argparse.Namespace) -> int:
    from .. import reconstruct as R
    from ..control.reconstruct import forward_model
    from ..recordings import read_recording

    files = _files(args)
    methods = _methods(args.method)
    for name in methods:
        R.method_available(name)
    if args.engine == "mujoco" or args.video:
        import importlib.util

        if importlib.util.find_spec("mujoco") is None:
            raise ImportError("--engine mujoco and --video need mujoco: pip install mujoco")
    # everything is read, resolved and checked against the model before anything is written
    jobs: list[_Job] = []
    for f in files:
        rec = read_recording(f)
        setup = R.setup_for(rec, muscle_from_args(args, rec), mode=args.mode, l_mtc=args.l_mtc,
                            mass=args.mass_kg)  # fmt: skip
        _, texts = _captured(R.check_inputs, setup, rec, alpha=args.alpha)
        jobs.append(_Job(f.stem, rec, setup, texts))
    _engine_options(args)  # its errors before any work
    multi = len(jobs) > 1
    video_job = _video_job(args, jobs) if args.video else None
    out = OutputDir(args.out, force=args.force)
    prefix = {j.stem: (f"{j.stem}/" if multi else "") for j in jobs}
    names = ["summary.json", "report.md", "report.png"] + [f"{prefix[j.stem]}{m}.csv" for j in jobs for m in methods]
    if multi:
        names += [f"{j.stem}/reconstruction.png" for j in jobs]
    if video_job is not None:
        names.append("video.mp4")
        _preflight_video()
    out.check(names)

    for j in jobs:
        for w in j.warnings:
            print(f"hillmj reconstruct: warning: {j.stem}: {w}", file=sys.stderr)
        engine = forward_model(args.engine, j.setup.muscle, j.setup.protocol, j.recording.t, **_engine_options(args))
        done, _ = _captured(R.reconstruct, j.recording, j.setup, methods, alpha=args.alpha, engine=engine)
        j.results, j.alpha, j.alpha_choice = done.results, done.alpha, done.alpha_choice
        j.truth_objective, j.truth_output = done.truth_objective, done.truth_output
        if not args.no_progress:
            print(f"{j.stem} (α = {j.alpha:.3g}): " + ", ".join(
                f"{r.method} J = {r.objective.total:.4g} ({r.wall_time_s:.2f} s, {r.status})" for r in j.results),
                flush=True)  # fmt: skip

    from ..control.plots import plot_reconstruction, plot_reconstruction_grid

    # film first: it is the step that can still fail (nothing to film, no GL), and until it
    # succeeded nothing is written; the video itself is staged and moved into place
    best = _best(video_job) if video_job is not None else None
    # a method that failed this time writes no CSV, so an earlier run's CSV of it is stale too
    unwritten = {f"{prefix[j.stem]}{r.method}.csv" for j in jobs for r in j.results if r.status in NO_CSV}
    stale = _stale_outputs(out, [n for n in names if n not in unwritten]) if args.force else []
    if video_job is not None:
        _render(out, video_job, best, args)
    for path in stale:
        path.unlink()
        if path.parent != out.root and not any(path.parent.iterdir()):
            path.parent.rmdir()
    for j in jobs:
        for r in j.results:
            if r.status not in NO_CSV:  # those are in summary.json, with the reason
                out.write_csv(f"{prefix[j.stem]}{r.method}.csv", r.columns())
        if multi:
            out.write_figure(f"{j.stem}/reconstruction.png", plot_reconstruction(
                _plottable(j.results), j.recording, title=_title(j)))  # fmt: skip
    summary = _summary(args, jobs)
    out.write_json("summary.json", summary)
    out.write_text("report.md", _markdown(summary, multi))
    fig = (
        plot_reconstruction_grid({j.stem: _plottable(j.results) for j in jobs}, {j.stem: j.recording for j in jobs},
                                 title=f"Stimulation reconstruction ({len(jobs)} recordings, engine {args.engine})")
        if multi
        else plot_reconstruction(_plottable(jobs[0].results), jobs[0].recording, title=_title(jobs[0]))
    )  # fmt: skip
    out.write_figure("report.png", fig)
    print(f"reconstructed {len(jobs)} recording(s) with {', '.join(methods)}; report: {out.root / 'report.md'}")
    if video_job is not None:
        print(f"video: {out.root / 'video.mp4'} ({best.method} on {video_job.stem})")
    return 0


def _plottable(results: list) -> list:
    finite = [r for r in results if np.all(np.isfinite(r.sigma))]
    return finite or results[:1]


def _stale_outputs(out: OutputDir, names: list[str]) -> list[Path]:
    """Files of an earlier run in ``out`` (listed by its summary.json) that this run will not
    rewrite: with --force they go, so that the directory holds one run's results only."""
    import json

    try:
        old = json.loads((out.root / "summary.json").read_text(encoding="utf-8"))
        recs = old["recordings"]
    except (OSError, ValueError, KeyError, TypeError):
        return []
    multi = len(recs) > 1
    files = ["report.md", "report.png", "video.mp4"]
    for stem, entry in recs.items():
        pre = f"{stem}/" if multi else ""
        files += [f"{pre}{m}.csv" for m in entry.get("methods", {})]
        if multi:
            files.append(f"{stem}/reconstruction.png")
    keep = set(names)
    return [out.root / f for f in dict.fromkeys(files) if f not in keep and (out.root / f).is_file()]


def _engine_options(args) -> dict:
    if args.timestep is None:
        return {}
    if args.engine != "mujoco":
        raise ValueError("--timestep needs --engine mujoco")
    return {"timestep": args.timestep}


def _title(job: _Job) -> str:
    m = job.setup.muscle
    return f"{job.stem}: {job.setup.mode}, {m.name}/{m.variant}"


# ------------------------------------------------------------------------------------------
# video


def _video_job(args, jobs: list[_Job]) -> _Job:
    if args.video_of is None:
        return jobs[0]
    for j in jobs:
        if j.stem == args.video_of:
            return j
    raise ValueError(f"--video-of {args.video_of!r} is not among the recordings ({', '.join(j.stem for j in jobs)})")


def _preflight_video() -> None:
    """Fail before the reconstructions run if offscreen rendering is impossible here."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco

    try:
        renderer = mujoco.Renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), height=16, width=16)
    except Exception as exc:  # the GL back ends raise assorted types
        raise ImportError(
            f"--video cannot render offscreen ({type(exc).__name__}: {exc}); set MUJOCO_GL=egl or osmesa"
        ) from None
    renderer.close()


def _best(job: _Job):
    finite = [r for r in job.results if np.isfinite(r.objective.total)]
    if not finite:
        raise ValueError(f"--video: no method produced a finite result for {job.stem}; nothing was written")
    return min(finite, key=lambda r: r.objective.total)


def _render(out: OutputDir, job: _Job, best, args) -> Path:
    from ..mujoco import apparatus_for, default_rig_for, make_rig
    from ..mujoco.video import Overlay, VideoSettings, render_video
    from ..stimulation import Stimulation

    protocol = dataclasses.replace(
        job.setup.protocol, stimulation=Stimulation.samples(best.t, best.sigma, hold="linear")
    )
    rig_name = default_rig_for(protocol)
    rig = make_rig(rig_name, job.setup.muscle, apparatus_for(rig_name, "ideal"))
    rec = job.recording
    overlays = [Overlay("recording", rec.t, rec.force, "force") if best.output_name == "force_N"
                else Overlay("recording", rec.t, rec.l_mtc * 1e3, "length")]  # fmt: skip
    if rec.sigma is not None:
        overlays.append(Overlay("true σ", rec.t, rec.sigma, "sigma"))
    # from rest, as every method's replay starts (the σ = 0 equilibrium)
    files = render_video(rig, protocol, out, "video", ("mp4",), VideoSettings(), progress=not args.no_progress,
                         overlays=overlays, title=f"{job.stem}: {best.method} σ (J = {best.objective.total:.3g}) "
                                                  f"on the {rig_name} rig", initial_sigma=0.0)  # fmt: skip
    return files["mp4"]


# ------------------------------------------------------------------------------------------
# summary and report


def _experiment_fields(protocol) -> dict:
    """The protocol's fields for summary.json, without the ones the reconstruction ignores:
    the stimulation and the onset ``t_stim`` that only builds its default (σ is what is
    reconstructed), and ``l_mtc_rel`` when an explicit ``l_mtc`` overrides it; their defaults
    would otherwise be reported as if used."""
    fields = {k: v for k, v in dataclasses.asdict(protocol).items() if k not in ("stimulation", "t_stim")}
    if fields.get("l_mtc") is not None:
        fields.pop("l_mtc_rel", None)
    return fields


def _summary(args, jobs: list[_Job]) -> dict:
    from ..reconstruct import saturation_sigma, stimulation_features, stimulation_gain

    recs = {}
    for j in jobs:
        rec, setup = j.recording, j.setup
        truth_noise = (rec.truth.get("noise") or {}) if rec.truth else {}
        noise = truth_noise.get("force_N_sd", truth_noise.get("l_mtc_m_sd"))
        entry = {
            "source": rec.source,
            "mode": setup.mode,
            "family": rec.meta.get("family"),
            "muscle": f"{setup.muscle.name}/{setup.muscle.variant}",
            "experiment": _experiment_fields(setup.protocol),
            "l_mtc_m": setup.protocol.initial_length(setup.muscle),
            "l_mtc_rel": setup.protocol.initial_length(setup.muscle) / setup.muscle.l_mtc_ref,
            "noise_std_true": noise,
            "artefacts": (rec.truth or {}).get("artefacts"),
            "warnings": j.warnings,
            "alpha": j.alpha,
            "methods": {},
        }
        if j.alpha_choice is not None:
            c = j.alpha_choice
            entry["alpha_choice"] = {"rule": "discrepancy principle (largest α with output RMSE <= target)",
                                     "target_rmse": c.target_rmse, "noise_std_estimate": c.noise_std,
                                     "trials": [{"alpha": a, "output_rmse": e} for a, e in c.trials],
                                     "wall_time_s": c.wall_time_s, "at_bound": c.at_bound}  # fmt: skip
        if j.truth_objective is not None:
            entry["truth_objective"] = dataclasses.asdict(j.truth_objective)
        reach = next((r.achievable for r in j.results if r.achievable is not None), None)
        if setup.mode == "isometric" and reach is not None:
            rest = rec.t <= rec.t[0] + 0.05  # before any stimulation of the bundled protocols
            entry["passive_excess_N"] = float(np.mean(rec.force[rest] - reach.lower[rest]))
        if setup.mode == "isometric":
            entry["saturation_sigma"] = saturation_sigma(setup.muscle, entry["l_mtc_m"])
            entry["force_gain_0.8_to_1_N"] = stimulation_gain(setup.muscle, entry["l_mtc_m"])
            truth_muscle = (rec.truth or {}).get("muscle") or {}
            entry["generated_by"] = truth_muscle.get("variant")
            if rec.sigma is not None:
                f = stimulation_features(rec.t, rec.sigma, rec.sigma)
                entry["truth_features"] = None if f is None else dataclasses.asdict(f)
        for r in j.results:
            s = r.summary()
            if noise:
                s["output_rmse_over_noise"] = r.output_rmse / noise
            if rec.sigma is not None:
                inner = r.t <= r.t[-1] - END_WINDOW_S
                s[f"sigma_rmse_without_last_{END_WINDOW_S * 1e3:.0f}ms"] = float(
                    np.sqrt(np.mean((r.sigma[inner] - rec.sigma[inner]) ** 2))
                )
            if j.truth_output is not None:
                # how far the true σ's output is from this σ's: below the noise, no recording tells them apart
                s["output_rms_vs_true_sigma"] = float(np.sqrt(np.mean((r.output - j.truth_output) ** 2)))
            if setup.mode == "isometric":
                f = stimulation_features(r.t, r.sigma, rec.sigma)
                s["features"] = None if f is None else dataclasses.asdict(f)
            entry["methods"][r.method] = s
        recs[j.stem] = entry
    return {
        "engine": args.engine,
        "alpha": args.alpha,
        "methods": list(dict.fromkeys(r.method for j in jobs for r in j.results)),
        "objective": "J = ½∫((y - ȳ)/y_scale)² dt + α/2 ∫σ² dt (Eq 7.18), y_scale 1 N (force) or 0.1 mm (length)",
        "recordings": recs,
    }


def _fmt(x, spec=".3g") -> str:
    return "–" if x is None or (isinstance(x, float) and not np.isfinite(x)) else format(x, spec)


def _markdown(summary: dict, multi: bool) -> str:
    recs = summary["recordings"]
    methods = list(dict.fromkeys(m for s in recs.values() for m in s["methods"]))
    with_truth = any("truth_objective" in s for s in recs.values())
    lines = [
        "# Stimulation reconstruction",
        "",
        f"Every method's σ(t) is replayed on the **{summary['engine']}** model and scored with {summary['objective']}, "
        + (
            "α chosen per recording by the discrepancy principle (the largest α whose adjoint reconstruction fits "
            "to the estimated noise level; the ocp row, when present, is that reconstruction and its wall time "
            "includes the search)"
            if summary["alpha"] == "auto"
            else f"α = {summary['alpha']:g}"
        )
        + ". Output RMSE in N (isometric) or mm (concentric); σ RMSE against the true stimulation of the sidecar "
        "(synthetic recordings only)"
        + ("; J(σ̄) is the true stimulation replayed and scored the same way" if with_truth else "")
        + ".",
        "",
        "## Objective J and σ RMSE (Table 7.1 layout)",
        "",
        "| recording | α | " + " | ".join(f"J {m}" for m in methods) + (" | J(σ̄)" if with_truth else "") + " | "
        + " | ".join(f"σ RMSE {m}" for m in methods) + " |",
        "|---|---|" + "---|" * (2 * len(methods) + with_truth),
    ]  # fmt: skip
    for stem, s in recs.items():
        js = [s["methods"].get(m, {}).get("objective", {}).get("total") for m in methods]
        truth = [(s.get("truth_objective") or {}).get("total")] if with_truth else []
        sig = [s["methods"].get(m, {}).get("sigma_rmse") for m in methods]
        lines.append(f"| {stem} | {_fmt(s['alpha'])} | " + " | ".join(_fmt(j) for j in js + truth) + " | "
                     + " | ".join(_fmt(x, ".3f") for x in sig) + " |")  # fmt: skip
    if multi:
        # J of forces and of lengths have different scales: one sum per mode
        for mode in dict.fromkeys(s["mode"] for s in recs.values()):
            group = [s for s in recs.values() if s["mode"] == mode]
            if len(group) < 2:
                continue
            cols = [[s["methods"].get(m, {}).get("objective", {}).get("total") for s in group] for m in methods]
            if with_truth:
                cols.append([(s.get("truth_objective") or {}).get("total") for s in group])
            sums = [None if any(v is None for v in c) else float(sum(c)) for c in cols]
            lines.append(f"| Σ {mode} ({len(group)}) | | " + " | ".join(_fmt(v) for v in sums) + " |"
                         + " |" * len(methods))  # fmt: skip
    lines += [
        "",
        "## Per method",
        "",
        "| recording | method | J | ½∫(Δy/y_scale)² | α/2∫σ² | output RMSE | RMSE / noise | σ RMSE | iterations "
        "| model runs | wall time | status |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for stem, s in recs.items():
        scale, unit = (1.0, "N") if s["mode"] == "isometric" else (1e3, "mm")
        for m, r in s["methods"].items():
            o = r["objective"]
            rmse = r["output_rmse"]
            lines.append(
                f"| {stem} | {m} | {_fmt(o['total'])} | {_fmt(o['tracking'])} | {_fmt(o['regularisation'])} "
                f"| {_fmt(None if rmse is None else rmse * scale)} {unit} | {_fmt(r.get('output_rmse_over_noise'), '.2f')} "
                f"| {_fmt(r['sigma_rmse'], '.3f')} | {r['iterations']} | {r['n_model_evaluations']} "
                f"| {r['wall_time_s']:.2f} s | {r['status']} |"
            )
    lines += _quality(recs) + _features(recs)
    notes = [f"- {stem}: {w}" for stem, s in recs.items() for w in s["warnings"]]
    notes += [f"- {stem}: α = {s['alpha']:.3g} is the end of the searched range: the discrepancy principle was not "
              "met inside it" for stem, s in recs.items() if (s.get("alpha_choice") or {}).get("at_bound")]  # fmt: skip
    notes += [f"- {stem}, {m}: {r['message']}" for stem, s in recs.items() for m, r in s["methods"].items()
              if r["status"] not in ("converged", "completed")]  # fmt: skip
    if notes:
        lines += ["", "## Warnings and non-converged methods", ""] + notes
    return "\n".join(lines) + "\n"


def _quality(recs: dict) -> list[str]:
    """The issue's quality bar on recordings without artefacts: OCP σ RMSE <= 0.10 against the
    truth and output RMSE <= 1.5× the noise (stated for forces; lifts are listed too)."""
    rows = []
    for stem, s in recs.items():
        art = s.get("artefacts") or {}
        clean = s.get("noise_std_true") and not any(art.get(k) for k in ("decline_per_s", "passive_offset"))
        if not (clean and "ocp" in s["methods"]):
            continue
        r = s["methods"]["ocp"]
        sigma_ok = r["sigma_rmse"] is not None and r["sigma_rmse"] <= 0.10
        output_ok = r.get("output_rmse_over_noise") is not None and r["output_rmse_over_noise"] <= 1.5
        ok = sigma_ok and output_ok
        # both explanations are about σ: they do not excuse a fit that misses the data
        why = "" if output_ok else "the output misfit is above the bar"
        gain, noise = s.get("force_gain_0.8_to_1_N"), s.get("noise_std_true")
        if not ok and output_ok and gain is not None and gain < 2 * noise:
            why = (f"lowering σ from 1 to 0.8 changes the steady force by only {gain:.3f} N here (noise {noise:g} N; "
                   f"the force saturates from σ ≈ {s['saturation_sigma']:.2f}): σ near 1 is weakly determined and the "
                   "regularisation biases it low")  # fmt: skip
        inner = r.get(f"sigma_rmse_without_last_{END_WINDOW_S * 1e3:.0f}ms")
        if not ok and output_ok and not why and inner is not None and inner <= 0.10:
            why = (f"σ in the last {END_WINDOW_S * 1e3:.0f} ms cannot act on the recorded output before the window "
                   f"ends (the co-state vanishes at T), so the regularisation drives it down there; without them "
                   f"σ RMSE = {inner:.3f}")  # fmt: skip
        rows.append(f"| {stem} | {s['mode']} | {_fmt(r['sigma_rmse'], '.3f')} | {_fmt(r.get('output_rmse_over_noise'), '.2f')} "
                    f"| {'pass' if ok else 'FAIL'} | {why} |")  # fmt: skip
    if not rows:
        return []
    return ["", "## Quality bar (recordings without artefacts, OCP)", "",
            "σ RMSE ≤ 0.10 against the truth and output RMSE ≤ 1.5× the noise level.", "",
            "| recording | mode | σ RMSE | output RMSE / noise | | why not |", "|---|---|---|---|---|---|"] + rows  # fmt: skip


def _features(recs: dict) -> list[str]:
    rows = []
    for stem, s in recs.items():
        tf = s.get("truth_features")
        for m, r in s["methods"].items():
            f = r.get("features")
            if not f:
                continue
            early = None if not tf else (tf["onset_s"] - f["onset_s"]) * 1e3
            rows.append(
                f"| {stem} | {m} | {_fmt(f['plateau'], '.2f')} | {_fmt(f['onset_s'], '.3f')} "
                f"| {_fmt(early, '.0f')} | {_fmt(f['peak'], '.2f')} at {_fmt(f['peak_time_s'], '.2f')} s "
                f"| {_fmt(f['offset_s'], '.3f')} | {_fmt(tf and tf['offset_s'], '.3f')} |"
            )
    if not rows:
        return []
    return [
        "",
        "## What the reconstructed σ shows (thesis Ch 7.4)",
        "",
        "Windows relative to the true stimulation period [t_on, t_off], D = t_off - t_on (for the thesis' pulse on "
        "[0.1, 1.1) s: plateau 0.3-0.7 s, late window 0.8-1.2 s). Plateau: mean σ over [t_on + 0.2 D, t_on + 0.6 D]. "
        "Onset/offset: when σ first/last stays at half the plateau for 10 ms; *early* is how much sooner than the "
        "true onset σ rises. Late peak: largest σ in [t_on + 0.7 D, t_off + 0.1 D].",
        "",
        "| recording | method | plateau σ | onset [s] | early [ms] | late peak | offset [s] | true offset [s] |",
        "|---|---|---|---|---|---|---|---|",
        *rows,
        *_observations(recs),
    ]


def _observations(recs: dict) -> list[str]:
    """What the adjoint reconstruction shows on each recording with known truth, in the thesis'
    terms (Ch 7.4): each effect is stated only where the numbers show it, with its cause."""
    lines = ["", "Observations (adjoint method):", ""]
    for stem, s in recs.items():
        tf = s.get("truth_features")
        f = s["methods"].get("ocp", {}).get("features")
        if not (tf and f):
            continue
        art = s.get("artefacts") or {}
        notes = []
        early = (tf["onset_s"] - f["onset_s"]) * 1e3
        if early > 4 and f["pre_onset"] < 0.5 * f["plateau"]:
            notes.append(f"σ* rises {early:.0f} ms before the true onset (the thesis' early rise: a recorded rise "
                         "steeper than the model's)")  # fmt: skip
        excess = s.get("passive_excess_N")
        if excess is not None and excess > 0.1:
            notes.append(f"the recorded passive force exceeds the model's by {excess:.2f} N and σ* = {f['pre_onset']:.2f} "
                         "before the onset produces it (thesis Fig 7.4 at 1.1 l_ref)")  # fmt: skip
        elif excess is not None and excess < -0.1:
            notes.append(f"the recorded passive force lies {-excess:.2f} N below what the model produces at σ = 0: "
                         "σ* stays 0 there and the fit follows the achievable bound (thesis at 1.06 l_ref)")  # fmt: skip
        gap = tf["plateau"] - f["plateau"]
        if gap > 0.1:
            why = []
            if s.get("generated_by") and s["generated_by"] != s["muscle"].split("/")[-1]:
                why.append(f"the data come from activation {s['generated_by']}, the model uses "
                           f"{s['muscle'].split('/')[-1]}")  # fmt: skip
            if art.get("decline_per_s"):
                why.append("the fatigue-like force decline lowers the force the model must produce")
            gain = s.get("force_gain_0.8_to_1_N")
            if gain is not None and s.get("noise_std_true") and gain < 2 * s["noise_std_true"]:
                why.append(f"the model's force saturates from σ ≈ {s['saturation_sigma']:.2f} at this length (σ 0.8 -> 1 "
                           f"adds only {gain:.3f} N), so σ near 1 is weakly determined and the regularisation biases "
                           "it low")  # fmt: skip
            notes.append(f"plateau σ* = {f['plateau']:.2f} against the true {tf['plateau']:.2f}"
                         + (": " + "; ".join(why) if why else ""))  # fmt: skip
        rise = f["peak"] - f["before_peak"]
        on, d = tf["reference_onset_s"], tf["reference_offset_s"] - tf["reference_onset_s"]
        window = f"{on + 0.65 * d:.2f}-{on + 0.75 * d:.2f} s"  # StimulationFeatures.before_peak
        if rise > 0.05 and f["peak_time_s"] > on + 0.75 * d:
            notes.append(f"a local peak σ* = {f['peak']:.2f} at {f['peak_time_s']:.2f} s, {rise:.2f} above σ* over "
                         f"{window} (the thesis' peak near 1 s, Ch 7.4.1)")  # fmt: skip
        elif f["plateau"] - f["before_peak"] > 0.02:
            notes.append(f"σ* follows the decline (from {f['plateau']:.2f} to {f['before_peak']:.2f} over {window}) without a "
                         "local peak near 1 s: in these synthetic data the force decays after switch-off as the model's "
                         "does at the lowered σ; the thesis' peak came from real data whose decay it could not match "
                         "otherwise")  # fmt: skip
        late = f["offset_s"] - tf["offset_s"]
        if abs(late) > 0.006:
            notes.append(f"σ* ends {late * 1e3:+.0f} ms from the true switch-off ({tf['offset_s']:.3f} s)")
        if notes:
            lines.append(f"- **{stem}**: " + "; ".join(notes) + ".")
    return lines if len(lines) > 3 else []
