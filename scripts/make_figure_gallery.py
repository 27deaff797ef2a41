"""Every figure a hillmj command writes, made by that command, with its thumbnail and the list.

Runs each command below (small sample sizes where a command has them: the figures' layout,
labels and legends are those of a full run, their numbers are not) into --out, copies a
thumbnail of every figure to docs/img/figures/ and writes docs/figures.md. The figure of a
training run (``scripts/train_myo.py``) and the video frame are listed with the images in
docs/img/ that those runs wrote.

    MUJOCO_GL=egl python scripts/make_figure_gallery.py [--out out/figures] [--only stability,local]
        [--skip-slow] [--no-run]

``--skip-slow`` leaves out the runs of minutes (twin, thesis lengths, the demo's activation
comparison); ``--no-run`` only rebuilds thumbnails and the list from an earlier --out.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
REC = REPO / "hillmj" / "data" / "recordings"
THUMBS = REPO / "docs" / "img" / "figures"
DOC = REPO / "docs" / "figures.md"
THUMB_WIDTH = 420


@dataclass(frozen=True)
class Job:
    key: str
    section: str
    command: str  # as a reader types it (run from --out/<key>)
    argv: tuple[str, ...]  # what runs, "{out}" replaced by the job's directory, "{root}" by --out
    figures: tuple[tuple[str, str], ...]  # (file, what it shows)
    slow: bool = False


def _hillmj(*args: str) -> tuple[str, ...]:
    return (sys.executable, "-m", "hillmj", *args, "--out", "{out}", "--force")


JOBS = (
    Job(
        "simulate",
        "Simulations",
        "hillmj simulate --mode quick_release",
        _hillmj("simulate", "--mode", "quick_release"),
        (("simulation.png", "one simulation: q and σ, F_MTC, CE and MTC lengths, v_CE over time; events dashed"),),
    ),
    Job(
        "simulations",
        "Simulations",
        "python scripts/simulations.py",
        (sys.executable, str(REPO / "scripts" / "simulations.py"), "--out", "{out}", "--force"),
        tuple(
            (f"{m}.png", f"the thesis' {m.replace('_', '-')} protocol set overlaid, one colour per experiment")
            for m in ("isometric", "isotonic", "quick_release", "concentric")
        ),
    ),
    Job(
        "stability",
        "Stability (Ch 2)",
        "hillmj stability",
        _hillmj("stability"),
        (
            ("fig2_1_zajac_slope_field.png", "Fig 2.1: direction field of Zajac's activation ODE with trajectories"),
            ("fig2_3_hatze_slope_field.png", "Fig 2.3: Hatze's activation ODE, its three equilibria"),
            ("fig2_5_fold_bifurcation.png", "Fig 2.5: the fold bifurcation of Eq 2.7 in F_CE"),
            ("fig2_6_phi.png", "Fig 2.6: Φ(l_CE) whose zeros are the isometric equilibria"),
            ("fig2_7_coupled_slope_fields.png", "Fig 2.7: the complete contraction dynamics in l_CE at three lengths"),
            ("fig2_8_equilibrium_map.png", "Fig 2.8: equilibrium CE length over σ, one colour per MTC length"),
        ),
    ),
    Job(
        "local",
        "Sensitivity (Ch 3-5)",
        "hillmj sensitivity local --mode isometric --l-mtc-rel 0.94",
        _hillmj("sensitivity", "local", "--mode", "isometric", "--l-mtc-rel", "0.94"),
        (("local_sensitivity.png", "F_MTC, the top six S̃_λ(t) with the rest as a band, max_t |S̃_λ| ranked"),),
    ),
    Job(
        "activation",
        "Sensitivity (Ch 3-5)",
        "hillmj sensitivity activation",
        _hillmj("sensitivity", "activation"),
        (
            ("fig3_1.png", "Fig 3.1: closed-form sensitivities of the simplified Zajac model"),
            ("fig3_2_zajac.png", "Fig 3.2: Zajac's relative sensitivities, rows (i)-(iv), one column per variant"),
            ("fig3_3_hatze.png", "Fig 3.3: the same for Hatze's activation"),
        ),
    ),
    Job(
        "tables",
        "Sensitivity (Ch 3-5)",
        "hillmj sensitivity tables",
        _hillmj("sensitivity", "tables"),
        (
            ("heatmap.png", "Tables 5.2-5.5: max_t |S̃_λ| of every parameter and experiment as a heat map"),
            ("table_5_2_vs_thesis.png", "Table 5.2: hillmj's cells against the thesis', log-log"),
        ),
    ),
    Job(
        "portraits",
        "Sensitivity (Ch 3-5)",
        "hillmj sensitivity portraits",
        _hillmj("sensitivity", "portraits"),
        (
            (
                "fig5_6_force_length.png",
                "Fig 5.6: F_MTC over l_MTC in the Ch 5 experiments, with the force-length curves",
            ),
            ("fig5_7_force_velocity.png", "Fig 5.7: F_MTC over v_CE, with the force-velocity curve"),
            ("fig5_8_force_see.png", "Fig 5.8: F_MTC over the SEE length, with the SEE force law"),
            ("fig5_9_sde.png", "Fig 5.9: SDE force over F_MTC"),
        ),
    ),
    Job(
        "global",
        "Sensitivity (Ch 3-5)",
        "hillmj sensitivity global --model muscle --mode isometric --n 64",
        _hillmj("sensitivity", "global", "--model", "muscle", "--mode", "isometric", "--n", "64"),
        (
            (
                "vbs_tsi.png",
                "Sobol' VBS_i(t) and TSI_i(t) of F_MTC, top six with the rest as a band; time averages ranked",
            ),
        ),
    ),
    Job(
        "switching",
        "Estimation and design (Ch 4)",
        "hillmj estimate switching --recording iso_clean_1.00.csv",
        _hillmj("estimate", "switching", "--recording", str(REC / "iso_clean_1.00.csv")),
        (("switching_iso_clean_1.00.png", "a recording with its curvature-method switching times and EMD windows"),),
    ),
    Job(
        "fit",
        "Estimation and design (Ch 4)",
        "hillmj estimate fit --recording iso_clean_0.94.csv --recording iso_clean_1.00.csv --fit a_rel0,b_rel0",
        _hillmj(
            "estimate",
            "fit",
            "--recording",
            str(REC / "iso_clean_0.94.csv"),
            "--recording",
            str(REC / "iso_clean_1.00.csv"),
            "--fit",
            "a_rel0,b_rel0",
            "--max-nfev",
            "20",
        ),
        (("fit.png", "recordings with the start and the fitted model's force, one panel per length"),),
    ),
    Job(
        "twin",
        "Estimation and design (Ch 4)",
        "hillmj estimate twin --quick",
        _hillmj("estimate", "twin", "--quick"),
        (
            (
                "twin_fits.png",
                "the twin experiment: the fitted Models 4, 5a, 5b against the Model 5b recordings, per length",
            ),
        ),
        slow=True,
    ),
    Job(
        "design",
        "Estimation and design (Ch 4)",
        "hillmj estimate design --quick",
        _hillmj("estimate", "design", "--quick"),
        (("se_traces.png", "Fig 4.5: S̃_Se(t) of F_MTC under the best design, the thesis' σ_R* and a pulse"),),
    ),
    Job(
        "reconstruct",
        "Reconstruction (Ch 6-9)",
        "hillmj reconstruct conc_100g.csv --method ocp,asm",
        (
            sys.executable,
            "-m",
            "hillmj",
            "reconstruct",
            str(REC / "conc_100g.csv"),
            "--method",
            "ocp,asm",
            "--no-progress",
            "--out",
            "{out}",
            "--force",
        ),
        (("report.png", "σ* of each method against the true σ, recorded vs replayed output (concentric: + velocity)"),),
    ),
    Job(
        "reconstruct_many",
        "Reconstruction (Ch 6-9)",
        "hillmj reconstruct iso_clean_0.94.csv iso_clean_1.00.csv (a directory of them) --method ocp",
        (
            sys.executable,
            "-m",
            "hillmj",
            "reconstruct",
            "{root}/recordings_two",
            "--method",
            "ocp",
            "--no-progress",
            "--out",
            "{out}",
            "--force",
        ),
        (
            ("report.png", "several recordings side by side: outputs above, σ* against the truth below"),
            ("iso_clean_0.94/reconstruction.png", "each recording's own figure, the single-recording layout"),
        ),
    ),
    Job(
        "ocp",
        "Reconstruction (Ch 6-9)",
        "hillmj ocp iso_clean_1.00.csv",
        (sys.executable, "-m", "hillmj", "ocp", str(REC / "iso_clean_1.00.csv"), "--out", "{out}", "--force"),
        (("reconstruction.png", "hillmj ocp / hillmj asm: σ* against the truth, recorded vs replayed F_MTC"),),
    ),
    Job(
        "examples",
        "Reconstruction (Ch 6-9)",
        "hillmj ocp --examples",
        _hillmj("ocp", "--examples"),
        (
            ("example_6_2_2.png", "Figs 6.2-6.4: Example 6.2.2, adjoint solver against the exact optimum per ω"),
            ("example_6_2_3.png", "Figs 6.5-6.7: Example 6.2.3, σ* approaching -δ(t - 1)"),
            ("dengue.png", "Figs 8.1-8.6: dengue model, infectives and controls per ω, J^x and J^u over ω"),
        ),
    ),
    Job(
        "lengths",
        "Reconstruction (Ch 6-9)",
        "hillmj ocp --thesis-lengths",
        _hillmj("ocp", "--thesis-lengths"),
        (("fig_7_3_7_4_by_length.png", "Figs 7.3/7.4: reconstructions at the ten thesis lengths"),),
        slow=True,
    ),
    Job(
        "compare_myo",
        "MuJoCo and MyoSuite",
        "MUJOCO_GL=egl python scripts/compare_myo.py",
        (sys.executable, str(REPO / "scripts" / "compare_myo.py"), "--out", "{out}", "--force"),
        (("myo_elbow_native.png", "myoelbow_1dof6muscles under one random stimulation: Hill vs MuJoCo muscles"),),
    ),
    Job(
        "demo",
        "Reconstruction (Ch 6-9)",
        "python scripts/demo.py (make demo)",
        (sys.executable, str(REPO / "scripts" / "demo.py"), "--out", "{out}", "--force"),
        (
            (
                "activation_comparison.png",
                "plateau σ* over the length, Zajac vs Hatze activation (artefact recordings)",
            ),
            ("reconstruct/report.png", "the main job's reconstruction report (five bundled recordings)"),
        ),
        slow=True,
    ),
)

ELSEWHERE = (
    ("MyoSuite", "python scripts/train_myo.py", "docs/img/myoelbow_episode.png",
     "HillMyoElbow-v0 held-out episode: PPO with Hill vs MuJoCo muscles (needs a training run)"),
    ("Video", "hillmj video / hillmj reconstruct --video", "docs/img/reconstruct_video_frame.png",
     "a frame of video.mp4: the MuJoCo rig beside the traces with a moving cursor (not a PNG the command writes)"),
)  # fmt: skip


def _prepare(out: Path) -> None:
    two = out / "recordings_two"
    two.mkdir(parents=True, exist_ok=True)
    for stem in ("iso_clean_0.94", "iso_clean_1.00"):
        for ext in ("csv", "json"):
            shutil.copyfile(REC / f"{stem}.{ext}", two / f"{stem}.{ext}")


def run(jobs, out: Path) -> dict[str, str]:
    _prepare(out)
    failed = {}
    for job in jobs:
        where = out / job.key
        argv = [a.replace("{out}", str(where)).replace("{root}", str(out)) for a in job.argv]
        t0 = time.perf_counter()
        print(f"gallery: {job.command}", flush=True)
        proc = subprocess.run(argv, cwd=REPO, capture_output=True, text=True)
        print(f"gallery:   {time.perf_counter() - t0:.0f} s, exit {proc.returncode}", flush=True)
        if proc.returncode:
            failed[job.key] = (proc.stderr or proc.stdout).strip().splitlines()[-1:]
    return failed


def _thumb_name(job: Job, fig: str) -> str:
    return f"{job.key}__{fig.replace('/', '__')}"


def thumbnails(jobs, out: Path) -> list[str]:
    from PIL import Image

    THUMBS.mkdir(parents=True, exist_ok=True)
    missing = []
    for job in jobs:
        for fig, _ in job.figures:
            src = out / job.key / fig
            if not src.is_file():
                missing.append(f"{job.key}/{fig}")
                continue
            with Image.open(src) as im:
                im = im.convert("RGB")
                h = round(im.height * THUMB_WIDTH / im.width)
                im = im.resize((THUMB_WIDTH, h), Image.LANCZOS).quantize(colors=128)
                im.save(THUMBS / _thumb_name(job, fig), optimize=True)
    return missing


def write_doc() -> None:
    lines = [
        "# Every figure hillmj writes",
        "",
        "Each figure below is written by the command next to it (into its `--out` directory) and drawn by a",
        "function of `hillmj.plots`, `hillmj.sensitivity.plots`, `hillmj.reconstruction.plots` or",
        "`hillmj.examples.plots` in the shared style of `hillmj.plotstyle`: axis labels with units, a title",
        "that names the experiment, legends beside the data, every parameter in the same colour and line",
        "style in every sensitivity figure, and many series as the top six with the rest as a grey band",
        "next to a ranked bar chart. The thumbnails (420 px wide; the commands write them at 120 dpi) are",
        "made by `MUJOCO_GL=egl python scripts/make_figure_gallery.py`, which runs the commands as listed,",
        "some with small sample sizes (`--n 64`, `--quick`, a directory of two bundled recordings): the",
        "layout is that of a full run, the numbers are not. Recordings named by file are the bundled ones",
        "in `hillmj/data/recordings/`.",
        "",
    ]
    for section in dict.fromkeys(j.section for j in JOBS):
        lines += [f"## {section}", "", "| figure | command | what it shows | thumbnail |", "|---|---|---|---|"]
        for job in (j for j in JOBS if j.section == section):
            for fig, what in job.figures:
                thumb = f"img/figures/{_thumb_name(job, fig)}"
                lines.append(f"| `{fig}` | `{job.command}` | {what} | [![{fig}]({thumb})]({thumb}) |")
        lines.append("")
    lines += ["## Written by runs the gallery does not repeat", "",
              "| figure | command | what it shows | image |", "|---|---|---|---|"]  # fmt: skip
    for _, cmd, path, what in ELSEWHERE:
        rel = path.removeprefix("docs/")
        lines.append(f"| `{Path(path).name}` | `{cmd}` | {what} | [![{Path(path).name}]({rel})]({rel}) |")
    DOC.write_text("\n".join(lines) + "\n", encoding="utf-8")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/figures")
    ap.add_argument("--only", default=None, help="comma-separated job keys")
    ap.add_argument("--skip-slow", action="store_true")
    ap.add_argument("--no-run", action="store_true")
    args = ap.parse_args(argv)
    out = Path(args.out).resolve()
    jobs = [j for j in JOBS if (args.only is None or j.key in args.only.split(",")) and not (args.skip_slow and j.slow)]
    failed = {} if args.no_run else run(jobs, out)
    missing = thumbnails(jobs, out)
    write_doc()
    for key, why in failed.items():
        print(f"gallery: {key} failed: {' '.join(why)}", file=sys.stderr)
    for m in missing:
        print(f"gallery: no figure {m}", file=sys.stderr)
    print(f"gallery: {DOC.relative_to(REPO)} and {THUMBS.relative_to(REPO)}/")
    return 1 if failed or missing else 0


if __name__ == "__main__":
    sys.exit(main())
