"""``hillmj reconstruct``: recover σ(t) behind recorded forces/lengths with several methods,
and report them side by side (the main job; ``make demo`` runs it on the bundled default set)."""

from __future__ import annotations

import argparse
import importlib.util
import sys

from ..io import OutputDir
from ..progress import progress_bar
from ..reconstruction.engines import ENGINES
from ..reconstruction.job import ASM_DEFAULTS, DEFAULT_ALPHA, prepare_jobs, recording_files, run_job, video_job
from ..reconstruction.registry import DEFAULT_METHODS, method_available
from ..reconstruction.report import output_names, write_job
from ..reconstruction.video import preflight_video
from .common import add_mass_option, add_muscle_options, engine_options, muscle_choices, number_or


def register(sub) -> None:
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
    src.add_argument(
        "--bundled", metavar="SET", help="a bundled set: default, clean, artefact, pattern, concentric, mismatch"
    )
    g = p.add_argument_group("experiment (default: the sidecar)")
    g.add_argument("--mode", choices=("isometric", "concentric", "prescribed"), default=None,
                   help="prescribed: the MTC follows the recording's l_mtc_m (a length servo's ramp, stretch-hold or "
                        "work loop) and its force is tracked")  # fmt: skip
    g.add_argument("--l-mtc", type=float, default=None, help="MTC length [m] (isometric) or initial length")
    add_mass_option(g, "lifted mass [kg] (concentric)")
    add_muscle_options(p, from_recording=True)
    m = p.add_argument_group("reconstruction")
    m.add_argument(
        "--method",
        default="all",
        help="ocp, asm, direct, rl, ocp_tv (the adjoint method with a total-variation penalty), "
        "a comma list, or all (default: the first four)",
    )
    m.add_argument("--engine", choices=ENGINES, default="reference",
                   help="forward model the σ are replayed and scored on (default %(default)s)")  # fmt: skip
    m.add_argument("--timestep", type=float, default=None,
                   help="MuJoCo timestep [s] for --engine mujoco (default: the rig's 0.1 ms; 0.5 ms is 2-5x faster "
                        "at about 0.002 %% F_max)")  # fmt: skip
    m.add_argument("--alpha", type=number_or("auto"), default=DEFAULT_ALPHA,
                   help="regularisation weight α of J (Eq 7.18), or auto: per recording by the discrepancy "
                        "principle (default %(default)s)")  # fmt: skip
    m.add_argument("--noise-sd", type=float, default=None, metavar="SD",
                   help="the recordings' noise SD in output units (N, or m for lengths), for the band, the residual "
                        "test and --alpha auto (default: the sidecar's noise_sd, else estimated from the recording)")  # fmt: skip
    m.add_argument("--asm-coarse", choices=tuple(ASM_DEFAULTS), default="model",
                   help="ASM's coarse model: the reference model on a coarser grid (default), or the thesis' "
                        "linear scalings (linear) or the static force curve (static), for the Ch 9 comparison")  # fmt: skip
    m.add_argument("--rl-fine-tune-steps", type=int, default=0, metavar="N",
                   help="fine-tune the RL policy on each recording first, by augmented random search within N "
                        "environment steps (default 0: the shipped policy as it is; make demo uses 82000)")  # fmt: skip
    o = p.add_argument_group("output")
    o.add_argument("--out", required=True, help="output directory")
    o.add_argument("--force", action="store_true", help="overwrite existing result files")
    o.add_argument("--video", action="store_true", help="render the MuJoCo rig replaying the best reconstruction")
    o.add_argument("--video-of", metavar="STEM", default=None,
                   help="which recording to film in a multi-recording run (default: the first)")  # fmt: skip
    o.add_argument("--no-progress", action="store_true", help="no progress output")
    p.set_defaults(func=run)


def _methods(spec: str) -> list[str]:
    names = list(DEFAULT_METHODS) if spec == "all" else [s.strip() for s in spec.split(",") if s.strip()]
    if not names:
        raise ValueError(f"--method {spec!r} is invalid: expected ocp, asm, direct, rl, a comma list or all")
    return list(dict.fromkeys(names))


def run(args: argparse.Namespace) -> int:
    files = recording_files(args.recording, args.bundled)
    methods = _methods(args.method)
    if args.rl_fine_tune_steps < 0:
        raise ValueError(f"--rl-fine-tune-steps {args.rl_fine_tune_steps} is invalid: expected >= 0 environment steps")
    for name in methods:
        method_available(name)
    if (args.engine == "mujoco" or args.video) and importlib.util.find_spec("mujoco") is None:
        raise ImportError("--engine mujoco and --video need mujoco: pip install mujoco")
    # everything is read, resolved and checked against the model before anything is written
    choices = muscle_choices(args)
    preset, activation = choices.pop("preset"), choices.pop("activation")
    parameters, origin = choices.pop("parameters"), choices.pop("origin")
    jobs = prepare_jobs(files, preset=preset, activation=activation, overrides=choices, parameters=parameters,
                        parameters_origin=origin, mode=args.mode, l_mtc=args.l_mtc, mass=args.mass,
                        alpha=args.alpha,
                        noise_sd=args.noise_sd)  # fmt: skip
    engine_opts = engine_options(args)
    if args.video:
        video_job(jobs, args.video_of)  # an unknown --video-of fails before any work
    with OutputDir(args.out, force=args.force) as out:
        if args.video:
            preflight_video()
        out.check(output_names(jobs, methods, video=args.video))
        for j in jobs:
            for w in j.warnings:
                print(f"hillmj reconstruct: warning: {j.stem}: {w}", file=sys.stderr)
        with progress_bar(total=len(jobs) * len(methods), unit="method", enabled=not args.no_progress) as bar:
            for i, j in enumerate(jobs):

                def started(k: int, method: str, i=i, stem=j.stem) -> None:
                    bar.n = i * len(methods) + k
                    bar.set_description(f"{stem}: {method}")

                jobs[i] = j = run_job(j, methods, alpha=args.alpha, engine=args.engine, engine_options=engine_opts,
                                      on_method=started, options={"asm": ASM_DEFAULTS[args.asm_coarse],
                                               "rl": {"fine_tune_steps": args.rl_fine_tune_steps}})  # fmt: skip
                bar.n = (i + 1) * len(methods)
                bar.refresh()
                if not args.no_progress:
                    bar.write(f"{j.stem} (α = {j.run.alpha:.3g}): " + ", ".join(
                        f"{r.method} J = {r.objective.total:.4g} ({r.wall_time_s:.2f} s, {r.status})"
                        for r in j.run.results))  # fmt: skip
        filmed = video_job(jobs, args.video_of) if args.video else None
        _, best = write_job(out, jobs, methods, engine=args.engine, alpha=args.alpha, video=filmed,
                            progress=not args.no_progress)  # fmt: skip
        print(f"reconstructed {len(jobs)} recording(s) with {', '.join(methods)}; report: {out.root / 'report.md'}")
        if filmed is not None:
            print(f"video: {out.root / 'video.mp4'} ({best.method} on {filmed.stem})")
    return 0
