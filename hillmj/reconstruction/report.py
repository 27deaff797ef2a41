"""The reports of a reconstruction: what ``hillmj reconstruct`` writes (one CSV per method and
recording, ``summary.json``, ``report.md``, ``report.png``, the video) and the tables of
``hillmj ocp``/``hillmj asm`` and of the demo's activation comparison. The numerics these
report never write files; everything here writes through :class:`hillmj.io.OutputDir`."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from ..control.ocp import trapezoid_weights
from ..io import OutputDir
from ..params import Muscle
from ..recordings import Recording
from .comparison import LengthStudy
from .job import RecordingJob
from .plots import plot_activation_comparison, plot_reconstruction, plot_reconstruction_grid
from .problem import STATUS_MEANINGS, ReconstructionResult
from .scoring import (
    QUALITY_OUTPUT_OVER_NOISE,
    QUALITY_SIGMA_RMSE,
    RESIDUAL_WINDOW_S,
    job_summary,
    observations,
    quality_verdict,
)
from .video import best_result, render_best

__all__ = [
    "NO_CSV",
    "output_names",
    "write_job",
    "markdown",
    "write_method_comparison",
    "METHOD_TABLE_HEADER",
    "method_table_row",
    "TABLE_7_1_FILES",
    "write_table_7_1",
    "activation_comparison",
]

NO_CSV = ("failed", "unsupported")

"""Statuses whose method writes no CSV (summary.json and the report carry the reason)."""


# ------------------------------------------------------------------------------------------
# hillmj reconstruct


def _prefix(jobs: Sequence[RecordingJob]) -> dict[str, str]:
    """Where a recording's files go: a subdirectory per recording when there are several."""
    return {j.stem: (f"{j.stem}/" if len(jobs) > 1 else "") for j in jobs}


def output_names(jobs: Sequence[RecordingJob], methods: Sequence[str], video: bool) -> list[str]:
    """Every file :func:`write_job` may write, to check before any work starts."""
    prefix = _prefix(jobs)
    names = ["summary.json", "report.md", "report.png"] + [f"{prefix[j.stem]}{m}.csv" for j in jobs for m in methods]
    if len(jobs) > 1:
        names += [f"{j.stem}/reconstruction.png" for j in jobs]
    if video:
        names.append("video.mp4")
    return names


def write_job(
    out: OutputDir,
    jobs: Sequence[RecordingJob],
    methods: Sequence[str],
    *,
    engine: str,
    alpha: float | str,
    video: RecordingJob | None = None,
    progress: bool = True,
) -> tuple[dict, ReconstructionResult | None]:
    """Write the results of run jobs (:func:`hillmj.reconstruction.job.run_job`): per recording
    and method ``<method>.csv`` (in a subdirectory per recording when there are several, each
    with its ``reconstruction.png``), ``summary.json`` (:func:`job_summary`), ``report.md``
    (:func:`markdown`), ``report.png`` and, for the ``video`` job, ``video.mp4`` of its best
    reconstruction. With ``out.force`` the files of an earlier run that this one does not
    rewrite go, so that the directory holds one run's results only.

    The video is rendered first: it is the step that can still fail (nothing to film, no GL),
    and until it succeeded nothing is written.

    Returns:
        (the summary, the filmed result or None).
    """
    multi = len(jobs) > 1
    prefix = _prefix(jobs)
    names = output_names(jobs, methods, video is not None)
    best = best_result(video) if video is not None else None
    # a method that failed this time writes no CSV, so an earlier run's CSV of it is stale too
    unwritten = {f"{prefix[j.stem]}{r.method}.csv" for j in jobs for r in j.run.results if r.status in NO_CSV}
    stale = _stale_outputs(out, [n for n in names if n not in unwritten]) if out.force else []
    if video is not None:
        render_best(out, video, best, progress=progress)
    for name in stale:
        out.discard(name)
    for j in jobs:
        for r in j.run.results:
            if r.status not in NO_CSV:  # those are in summary.json, with the reason
                out.write_csv(f"{prefix[j.stem]}{r.method}.csv", r.columns())
        if multi:
            out.write_figure(f"{j.stem}/reconstruction.png", plot_reconstruction(
                _plottable(j.run.results), j.recording, title=_title(j)))  # fmt: skip
    summary = job_summary(jobs, engine=engine, alpha=alpha)
    out.write_json("summary.json", summary)
    out.write_text("report.md", markdown(summary, multi))
    fig = (
        plot_reconstruction_grid({j.stem: _plottable(j.run.results) for j in jobs}, {j.stem: j.recording for j in jobs},
                                 title=f"Stimulation reconstruction ({len(jobs)} recordings, engine {engine})")
        if multi
        else plot_reconstruction(_plottable(jobs[0].run.results), jobs[0].recording, title=_title(jobs[0]))
    )  # fmt: skip
    out.write_figure("report.png", fig)
    return summary, best


def _title(job: RecordingJob) -> str:
    m = job.setup.muscle
    return f"{job.stem}: {job.setup.mode}, {m.name}/{m.variant}"


def _noise_rows(recs: dict) -> list[str]:
    """Per recording: the noise SD the band, the residual test and the α search used, and
    where it came from (estimated, the sidecar's noise_sd or --noise-sd)."""
    rows = []
    for stem, s in recs.items():
        r = next(iter(s["methods"].values()), None)
        if r is None or r.get("noise_std_source") is None:
            continue
        unit = "m" if s["mode"] == "concentric" else "N"  # a lift tracks length, the others force
        rows.append(f"| {stem} | {r['noise_std_estimate']:.4g} {unit} | {r['noise_std_source']} "
                    f"| {_fmt(r.get('noise_lag1'), '.2f')} | {r['noise_std_detail']} |")  # fmt: skip
    if not rows:
        return []
    return ["", "## Noise level", "", "| recording | noise SD | source | lag-1 correlation | how |",
            "|---|---|---|---|---|", *rows]  # fmt: skip


def _fmt(x, spec=".3g") -> str:
    return "–" if x is None or (isinstance(x, float) and not np.isfinite(x)) else format(x, spec)


def markdown(summary: dict, multi: bool) -> str:
    """``report.md`` of a :func:`~hillmj.reconstruction.scoring.job_summary`: the Table 7.1
    layout (J and σ RMSE per recording and method, with a sum per mode over several
    recordings), the per-method table, the quality bar, the σ features with the observations,
    and the warnings and non-converged methods."""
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
        + ". Output RMSE in N (isometric, prescribed) or mm (concentric); σ RMSE against the true stimulation of the sidecar "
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
    left_out = []
    if multi:
        # J of forces and of lengths have different scales: one sum per mode; a recording where a
        # method failed (no J) is left out of every sum of its mode, so the sums compare alike
        for mode in dict.fromkeys(s["mode"] for s in recs.values()):
            stems = [k for k, s in recs.items() if s["mode"] == mode]
            if len(stems) < 2:
                continue

            def totals(stem: str) -> list:
                s = recs[stem]
                js = [s["methods"].get(m, {}).get("objective", {}).get("total") for m in methods]
                return js + ([(s.get("truth_objective") or {}).get("total")] if with_truth else [])

            kept = [k for k in stems if all(v is not None for v in totals(k))]
            left_out += [k for k in stems if k not in kept]
            sums = (
                [float(sum(col)) for col in zip(*(totals(k) for k in kept))] if kept else [None] * len(totals(stems[0]))
            )
            lines.append(f"| Σ {mode} ({len(kept)} of {len(stems)}) | | " + " | ".join(_fmt(v) for v in sums) + " |"
                         + " |" * len(methods))  # fmt: skip
    if left_out:
        lines += ["", "Σ leaves out the recordings where a method failed: " + ", ".join(left_out) + "."]
    lines += [
        "",
        "## Per method",
        "",
        "| recording | method | J | ½∫(Δy/y_scale)² | α/2∫σ² | output RMSE | RMSE / noise | σ RMSE | iterations "
        "| model runs | wall time | status |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for stem, s in recs.items():
        scale, unit = (1e3, "mm") if s["mode"] == "concentric" else (1.0, "N")
        for m, r in s["methods"].items():
            o = r["objective"]
            rmse = r["output_rmse"]
            lines.append(
                f"| {stem} | {m} | {_fmt(o['total'])} | {_fmt(o['tracking'])} | {_fmt(o['regularisation'])} "
                f"| {_fmt(None if rmse is None else rmse * scale)} {unit} | {_fmt(r.get('output_rmse_over_noise'), '.2f')} "
                f"| {_fmt(r['sigma_rmse'], '.3f')} | {r['iterations']} | {r['n_model_evaluations']} "
                f"| {r['wall_time_s']:.2f} s | {r['status']} |"
            )
    seen = dict.fromkeys(r["status"] for s in recs.values() for r in s["methods"].values())
    lines += ["", "Status: " + "; ".join(f"*{w}*: {STATUS_MEANINGS.get(w, w)}" for w in seen) + "."]
    lines += _noise_rows(recs) + _history(recs)
    lines += _quality_rows(recs) + _identifiability(recs) + _features(recs)
    notes = [f"- {stem}: {w}" for stem, s in recs.items() for w in s["warnings"]]
    notes += [f"- {stem}: α = {s['alpha']:.3g} is the end of the searched range: the discrepancy principle was not "
              "met inside it" for stem, s in recs.items() if (s.get("alpha_choice") or {}).get("at_bound")]  # fmt: skip
    notes += [f"- {stem}, {m}: {r['message']}" for stem, s in recs.items() for m, r in s["methods"].items()
              if r["status"] not in ("converged", "completed")]  # fmt: skip
    if notes:
        lines += ["", "## Warnings and non-converged methods", ""] + notes
    return "\n".join(lines) + "\n"


def _history(recs: dict) -> list[str]:
    """Per recording that stretches the active muscle: the history effects the model lacks, and
    the residual over the hold after the stretch against the noise, per method."""
    rows, stems = [], []
    for stem, s in recs.items():
        if "history_effects" not in s:
            continue
        stems.append(stem)
        for m, r in s["methods"].items():
            c = r.get("after_stretch")
            if c is None:
                continue
            hold = "–" if c["hold_start"] is None else f"{c['hold_start']:.3f}-{c['hold_end']:.3f} s"
            verdict = (
                ("**exceeds the noise**" if c["exceeds_noise"] else "within the noise")
                if c["hold_start"] is not None
                else "no hold"
            )
            rows.append(
                f"| {stem} | {m} | {c['stretch_start']:.3f}-{c['stretch_end']:.3f} s | {1e3 * c['stretch_m']:.2f} mm "
                f"| {hold} | {_fmt(c['mean_residual'], '+.3g')} N | {_fmt(c['residual_over_noise'], '+.1f')} | {verdict} |"
            )  # fmt: skip
    if not stems:
        return []
    effects = next(iter(recs[stems[0]]["history_effects"]["not_modelled"]))
    others = recs[stems[0]]["history_effects"]["not_modelled"][1:]
    flagged = [k for k in stems if recs[k]["history_effects"]["exceeds_noise"]]
    return [
        "",
        "## What the model cannot do: history effects after an active stretch",
        "",
        f"{', '.join(stems)} stretch{'es' if len(stems) == 1 else ''} the muscle while it is stimulated. This Hill model "
        f"has no {effects} and no {', '.join(others)}: its force after the stretch settles to the isometric force at the "
        "final length, where a muscle's stays above it while stimulated (and its passive force after the stimulation). "
        "Below, the residual (recorded - model) over the hold after the stretch in units of the recording's noise SD; "
        + (f"in {', '.join(flagged)} it exceeds the noise: the recording shows a force the model cannot produce, and σ "
           "there is what the model needs, not what the muscle received." if flagged
           else "it is within the noise: no history effect shows beyond what the model explains."),
        "",
        "| recording | method | stretch | by | hold | mean residual | / noise SD | |",
        "|---|---|---|---|---|---|---|---|",
        *rows,
    ]  # fmt: skip


def _quality_rows(recs: dict) -> list[str]:
    rows = []
    for stem, s in recs.items():
        verdict = quality_verdict(s)
        if verdict is None:
            continue
        ok, why = verdict
        r = s["methods"]["ocp"]
        rows.append(f"| {stem} | {s['mode']} | {_fmt(r['sigma_rmse'], '.3f')} | {_fmt(r.get('output_rmse_over_noise'), '.2f')} "
                    f"| {'pass' if ok else 'FAIL'} | {why} |")  # fmt: skip
    if not rows:
        return []
    return ["", "## Quality bar (recordings without artefacts, OCP)", "",
            f"σ RMSE ≤ {QUALITY_SIGMA_RMSE:.2f} against the truth and output RMSE ≤ {QUALITY_OUTPUT_OVER_NOISE:g}× the "
            "noise level.", "",
            "| recording | mode | σ RMSE | output RMSE / noise | | why not |", "|---|---|---|---|---|---|"] + rows  # fmt: skip


def _identifiability(recs: dict) -> list[str]:
    """The band of each method that has one: how much of σ the recording determines, where it
    does not (with the σ interval that fits there), and whether the residual looks like noise."""
    rows, segs = [], []
    for stem, s in recs.items():
        for m, r in s["methods"].items():
            b = r.get("band")
            res = r.get("residuals") or {}
            if not b:
                continue
            rows.append(
                f"| {stem} | {m} | {_fmt(b['median_half_width'], '.3f')} | {100 * b['fraction_identified']:.0f} % "
                f"| {_fmt(b.get('truth_coverage') and 100 * b['truth_coverage'], '.0f')} % "
                f"| {_fmt(res.get('lag1_autocorrelation'), '.2f')} | {_fmt(res.get('smoothed_rms_over_expected'), '.2f')} "
                f"| {'structured' if res.get('structured') else 'noise-like'} |"
            )
            for g in b["unidentified_segments"]:
                segs.append(f"- {stem}, {m}: {g['t_start']:.3f}-{g['t_end']:.3f} s: σ* ≈ {g['sigma_mean']:.2f}, "
                            f"any σ in [{g['sigma_low']:.2f}, {g['sigma_high']:.2f}] fits the data")  # fmt: skip
    missing = [f"- {stem}, {m}: no band: {r['band_note']}" for stem, s in recs.items() for m, r in s["methods"].items()
               if not r.get("band") and r.get("band_note") and r["band_note"] != "not asked"]  # fmt: skip
    if not rows:
        return ["", "## How well the recording determines σ", "", *missing] if missing else []
    b0 = next(r["band"] for s in recs.values() for r in s["methods"].values() if r.get("band"))
    lines = [
        "",
        "## How well the recording determines σ",
        "",
        f"{100 * b0['level']:.0f} % band of σ's {1e3 * b0['window_s']:.0f} ms running mean (Laplace approximation of J "
        "at σ*, with the noise level of the section above; single samples of σ are not determined by a force, activation "
        f"filters them). *Determined*: share of the record where the band is within ±{b0['tolerance']:g}. *Covers σ̄*: "
        "share of the samples whose true σ (running mean) lies in the band. Residual: lag-1 autocorrelation ρ₁ (the "
        f"noise's ρ ± 2/√N) and RMS of its {RESIDUAL_WINDOW_S * 1e3:.0f} ms running mean over the noise's (1 for "
        "noise); *structured* when both exceed noise (ρ₁ > ρ + 2/√N and ratio > 2): the model does not represent the "
        "data.",
        "",
        "| recording | method | median band ± | determined | covers σ̄ | residual ρ₁ | smoothed residual / noise | residual |",
        "|---|---|---|---|---|---|---|---|",
        *rows,
    ]
    if segs:
        lines += ["", f"Where the recording does not determine σ to ±{b0['tolerance']:g} (at least "
                  f"{1e3 * b0['window_s']:.0f} ms long):", "", *segs]  # fmt: skip
    if missing:
        lines += ["", *missing]
    return lines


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
        *_observation_lines(recs),
    ]


def _observation_lines(recs: dict) -> list[str]:
    lines = ["", "Observations (adjoint method):", ""]
    for stem, s in recs.items():
        notes = observations(s)
        if notes:
            lines.append(f"- **{stem}**: " + "; ".join(notes) + ".")
    return lines if len(lines) > 3 else []


def _plottable(results: list) -> list:
    finite = [r for r in results if np.all(np.isfinite(r.sigma))]
    return finite or results[:1]


def _stale_outputs(out: OutputDir, names: list[str]) -> list[str]:
    """Files of an earlier run in ``out`` (listed by its summary.json) that this run will not
    rewrite: with --force they go, so that the directory holds one run's results only."""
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
    return [f for f in dict.fromkeys(files) if f not in keep and (out.root / f).is_file()]


# ------------------------------------------------------------------------------------------
# hillmj ocp and hillmj asm


METHOD_TABLE_HEADER = (
    "| method | J (Eq 7.18) | ½∫(y-ȳ)² | α/2∫σ² | output RMSE | σ RMSE vs truth | iterations | wall time | status |\n"
    "|---|---|---|---|---|---|---|---|---|"
)
"""The header of :func:`method_table_row`'s table."""


def method_table_row(res: ReconstructionResult, reference: ReconstructionResult | None = None) -> str:
    """One Markdown row: method, J, its terms, output RMSE, σ RMSE, iterations, time, status."""
    sig = "–" if res.sigma_rmse is None else f"{res.sigma_rmse:.3f}"
    diff = ""
    if reference is not None:
        diff = f" | {np.sqrt(np.mean((res.sigma - reference.sigma) ** 2)):.3f}"
    unit = "N" if res.output_name == "force_N" else "mm"
    scale = 1.0 if unit == "N" else 1e3
    return (
        f"| {res.method} | {res.objective.total:.5g} | {res.objective.tracking:.4g} | {res.objective.regularisation:.4g} "
        f"| {res.output_rmse * scale:.4g} {unit} | {sig}{diff} | {res.iterations} | {res.wall_time_s:.2f} s | {res.status} |"
    )


TABLE_HEADER = (
    "| method | J (Eq 7.18) | ½∫(y-ȳ)² | α/2∫σ² | output RMSE | σ RMSE vs truth | iterations | wall time | status |\n"
    "|---|---|---|---|---|---|---|---|---|"
)


def write_method_comparison(
    out: OutputDir, results: Sequence[ReconstructionResult], recording: Recording, muscle: Muscle, protocol, title: str
) -> list[str]:
    """What ``hillmj ocp`` and ``hillmj asm`` write for one recording: ``<method>.csv`` per method,
    ``summary.json`` (the results' summaries and iteration logs), ``reconstruction.png`` and
    ``report.md`` (:data:`METHOD_METHOD_TABLE_HEADER`, one :func:`method_table_row` per method).
    Returns the names written."""
    written = []
    for r in results:
        out.write_csv(f"{r.method}.csv", r.columns())
        written.append(f"{r.method}.csv")
    out.write_json(
        "summary.json",
        {
            "recording": recording.source,
            "muscle": {"name": muscle.name, "variant": muscle.variant},
            "experiment": {k: v for k, v in dataclasses.asdict(protocol).items() if k != "stimulation"},
            "methods": {r.method: r.summary() for r in results},
            "logs": {r.method: [dataclasses.asdict(x) for x in r.log] for r in results},
        },
    )
    out.write_figure("reconstruction.png", plot_reconstruction(results, recording, title=title))
    lines = [f"# {title}", "", f"Recording: {recording.source}", "", METHOD_TABLE_HEADER]
    lines += [method_table_row(r) for r in results]
    lines += ["", "J is evaluated for every method by replaying σ on the reference model (trapezoidal rule)."]
    out.write_text("report.md", "\n".join(lines) + "\n")
    return written + ["summary.json", "reconstruction.png", "report.md"]


# ------------------------------------------------------------------------------------------
# hillmj ocp --thesis-lengths

TABLE_7_1_FILES = ("table_7_1.md", "table_7_1.csv", "fig_7_3_7_4_by_length.png")
"""What :func:`write_table_7_1` writes."""


def write_table_7_1(out: OutputDir, study: LengthStudy) -> list[str]:
    """The Table 7.1 layout of a :class:`~hillmj.reconstruction.comparison.LengthStudy`
    (``table_7_1.md``, ``table_7_1.csv``) and Figs 7.3-7.6 by length. Returns the names written."""
    direct = study.with_direct
    lines = [
        f"# Table 7.1 layout: synthetic isometric recordings, {study.muscle.name}/{study.muscle.variant}, α = {study.alpha:g}",
        "",
        "Objective J of Eq 7.18 (integral form, replayed on the reference model) per MTC length; the true",
        "σ̄ (rectangular, Eq 7.17) is the twin experiment's stimulation.",
        "",
    ]
    head = "| l_MTC/l_ref | adjoint J | adjoint σ RMSE | adjoint time | adjoint status"
    sep = "|---|---|---|---|---"
    if direct:
        head += (" | direct J | direct σ RMSE | direct time | direct status | ½‖F*-F_P‖² + α/2‖σ*-σ_P‖² "
                 "| σ* - σ_P RMS")  # fmt: skip
        sep += "|---|---|---|---|---|---"
    head += " | direct output J(σ̄) |"
    sep += "|---|"
    lines += [head, sep]
    csv_cols: dict[str, list] = {"l_mtc_rel": [], "J_adjoint": [], "sigma_rmse_adjoint": [], "time_adjoint_s": [],
                                 "status_adjoint": [], "J_true_sigma": [], "in_sums": []}  # fmt: skip
    if direct:
        csv_cols.update({"J_direct": [], "sigma_rmse_direct": [], "time_direct_s": [], "status_direct": [],
                         "J_difference": []})  # fmt: skip
    excluded = []
    for rel in study.lengths:
        res, jtrue = study.results[rel], study.truth[rel]
        a = res[0]
        w = trapezoid_weights(a.t)
        failed = [r for r in res if r.status in NO_CSV]
        if failed:
            excluded.append(f"{rel:g} ({', '.join(f'{r.method}: {r.status}, {r.message}' for r in failed)})")
        cells = [f"{rel:g}", f"{a.objective.total:.5g}", f"{a.sigma_rmse:.3f}", f"{a.wall_time_s:.2f} s", a.status]
        csv_cols["l_mtc_rel"].append(rel)
        csv_cols["J_adjoint"].append(a.objective.total)
        csv_cols["sigma_rmse_adjoint"].append(a.sigma_rmse)
        csv_cols["time_adjoint_s"].append(a.wall_time_s)
        csv_cols["status_adjoint"].append(a.status)
        csv_cols["J_true_sigma"].append(jtrue.total)
        csv_cols["in_sums"].append(not failed)
        if direct:
            d = res[1]
            jd = 0.5 * float(np.sum(w * (a.output - d.output) ** 2)) + 0.5 * study.alpha * float(
                np.sum(w * (a.sigma - d.sigma) ** 2)
            )
            cells += [f"{d.objective.total:.5g}", f"{d.sigma_rmse:.3f}", f"{d.wall_time_s:.2f} s", d.status,
                      f"{jd:.3g}", f"{np.sqrt(np.mean((a.sigma - d.sigma) ** 2)):.3f}"]  # fmt: skip
            csv_cols["J_direct"].append(d.objective.total)
            csv_cols["sigma_rmse_direct"].append(d.sigma_rmse)
            csv_cols["time_direct_s"].append(d.wall_time_s)
            csv_cols["status_direct"].append(d.status)
            csv_cols["J_difference"].append(jd)
        cells.append(f"{jtrue.total:.5g}")
        lines.append("| " + " | ".join(cells) + " |")
    keep = np.asarray(csv_cols["in_sums"], bool)

    def total_of(key: str) -> float:
        return float(np.sum(np.asarray(csv_cols[key], float)[keep]))

    total = ["Σ", f"{total_of('J_adjoint'):.5g}", "", f"{total_of('time_adjoint_s'):.2f} s", ""]
    if direct:
        total += [f"{total_of('J_direct'):.5g}", "", f"{total_of('time_direct_s'):.2f} s", "",
                  f"{total_of('J_difference'):.3g}", ""]  # fmt: skip
    total.append(f"{total_of('J_true_sigma'):.5g}")
    lines.append("| " + " | ".join(total) + " |")
    if excluded:
        lines += ["", f"Σ is over the {int(keep.sum())} of {keep.size} lengths where no solve failed; left out: "
                  + "; ".join(excluded) + "."]  # fmt: skip
    out.write_text("table_7_1.md", "\n".join(lines) + "\n")
    out.write_csv("table_7_1.csv", csv_cols)
    labels = {rel: f"{rel:g} l_ref" for rel in study.lengths}
    out.write_figure("fig_7_3_7_4_by_length.png", plot_reconstruction_grid(
        {labels[k]: v for k, v in study.results.items()}, {labels[k]: v for k, v in study.recordings.items()},
        title=f"Reconstructions at the thesis lengths ({study.muscle.name}/{study.muscle.variant})"))  # fmt: skip
    return list(TABLE_7_1_FILES)


# ------------------------------------------------------------------------------------------
# the demo's activation comparison


def activation_comparison(summaries: dict[str, dict], variants: dict[str, str]) -> tuple[str, Figure]:
    """The thesis' activation comparison (Ch 7.4.2, 8) as a Markdown table and a figure:
    plateau σ*, J and σ RMSE per length of the ``ocp`` reconstructions of the artefact
    recordings, from two :func:`~hillmj.reconstruction.scoring.job_summary` dicts keyed
    ``"zajac"`` and ``"hatze"`` (``variants`` names the activation variant of each).

    Raises:
        KeyError: a summary without the ``ocp`` method or the truth's features.
    """
    rows = {}
    for key, s in summaries.items():
        for r in s["recordings"].values():
            ocp = r["methods"]["ocp"]
            rows.setdefault(round(r["l_mtc_rel"], 2), {})[key] = (ocp["features"]["plateau"], ocp["objective"]["total"],
                                                       ocp["sigma_rmse"], r["truth_features"]["plateau"])  # fmt: skip
    lines = [
        "# Zajac vs Hatze activation: reconstructing the artefact recordings (thesis Ch 7.4.2, 8)",
        "",
        "The recordings were generated with Hatze activation (Model 5b) and carry the thesis' artefacts; the adjoint",
        "OCP reconstructs σ with Zajac's activation (ch7_zajac) and with Hatze's. Plateau: mean σ* over 0.3-0.7 s",
        "(true: 1). α per recording by the discrepancy principle.",
        "",
        "| l_MTC/l_ref | plateau σ* Zajac | plateau σ* Hatze | J Zajac | J Hatze | σ RMSE Zajac | σ RMSE Hatze |",
        "|---|---|---|---|---|---|---|",
    ]
    lengths = sorted(rows)
    for rel in lengths:
        z, h = rows[rel]["zajac"], rows[rel]["hatze"]
        lines.append(f"| {rel:.2f} | {z[0]:.2f} | {h[0]:.2f} | {z[1]:.4g} | {h[1]:.4g} | {z[2]:.3f} | {h[2]:.3f} |")
    jz = sum(rows[r]["zajac"][1] for r in lengths)
    jh = sum(rows[r]["hatze"][1] for r in lengths)
    lines += [
        f"| Σ | | | {jz:.4g} | {jh:.4g} | | |",
        "",
        f"Σ J with Hatze is {100 * (1 - jh / jz):.0f} % lower than with Zajac (thesis Ch 8: about 40 %). Zajac's activity",
        "does not depend on the CE length, so where Hatze's length dependence lowers the force at short lengths, a",
        "Zajac model can only explain it by a lower σ (thesis Ch 7.4.2: σ* < 0.6 at 0.85 l_ref with real data).",
    ]
    return "\n".join(lines) + "\n", plot_activation_comparison(
        {key: [rows[r][key][0] for r in lengths] for key in variants}, lengths, variants
    )
