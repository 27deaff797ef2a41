"""``hillmj video``: render a rig running a protocol offscreen to MP4 and/or GIF."""

from __future__ import annotations

import argparse

from ..io import OutputDir
from .common import (
    add_mujoco_options,
    add_muscle_options,
    add_protocol_options,
    muscle_from_args,
    protocol_from_args,
    rig_from_args,
)

MODES = ("isometric", "isotonic", "quick_release", "concentric", "co_contraction")


def register(sub) -> None:
    p = sub.add_parser(
        "video",
        help="render a MuJoCo rig running a contraction experiment to MP4/GIF",
        description=(
            "Run a thesis experiment on a MuJoCo rig and render it offscreen (without a display with EGL, else "
            "OSMesa; MUJOCO_GL=egl|osmesa|glfw chooses) with the stimulation and force traces beside the scene; "
            "the muscle tendon is coloured by its activity. Writes <name>.mp4 and/or <name>.gif. The antagonist rig runs "
            "--mode co_contraction (flexor, then both muscles)."
        ),
    )
    p.add_argument("--mode", default="isometric", choices=MODES)
    add_muscle_options(p)
    add_mujoco_options(p, rigs=("isometric", "lever", "pulley", "antagonist"))
    add_protocol_options(p)
    v = p.add_argument_group("video")
    v.add_argument("--format", nargs="+", default=["mp4"], choices=("mp4", "gif"), help="file formats (default mp4)")
    v.add_argument("--fps", type=float, default=30.0, help="frames per second (default %(default)s)")
    v.add_argument(
        "--speed", type=float, default=0.25, help="playback speed, 0.25 = 4x slow motion (default %(default)s)"
    )
    v.add_argument("--width", type=int, default=640, help="scene width [px] (default %(default)s)")
    v.add_argument("--height", type=int, default=480, help="scene height [px] (default %(default)s)")
    v.add_argument("--panel-width", type=int, default=480, help="trace panel width [px], 0 for none")
    v.add_argument("--gif-scale", type=float, default=0.5, help="scale of the GIF frames (default %(default)s)")
    v.add_argument("--no-progress", action="store_true", help="no progress bar")
    s = p.add_argument_group("output")
    s.add_argument("--out", required=True, help="output directory")
    s.add_argument("--name", default="video", help="base name of the files (default %(default)s)")
    s.add_argument("--force", action="store_true", help="overwrite existing files")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    with OutputDir(args.out, force=args.force) as out:
        return _run(args, out)


def _run(args: argparse.Namespace, out: OutputDir) -> int:
    out.check([f"{args.name}.{f}" for f in args.format])

    from ..mujoco import AntagonistRig, CoContraction, apparatus_for
    from ..mujoco.video import VideoSettings, render_video

    settings = VideoSettings(
        fps=args.fps,
        speed=args.speed,
        width=args.width,
        height=args.height,
        panel_width=args.panel_width,
    )
    if args.mode == "co_contraction" or args.rig == "antagonist":
        if args.mode != "co_contraction" or args.rig not in (None, "antagonist"):
            raise ValueError("the antagonist rig runs --mode co_contraction, and only it does")
        muscle = muscle_from_args(args) if args.activation or args.set or args.preset or args.params else None
        rig = AntagonistRig(
            muscle,
            apparatus_for("antagonist", args.apparatus),
            timestep=args.timestep,
            integrator=args.integrator,
        )
        protocol = CoContraction()
        if args.t_end is not None:
            protocol = CoContraction(t_span=(protocol.t_span[0], args.t_end))
    else:
        muscle = muscle_from_args(args)
        protocol = protocol_from_args(args)
        rig = rig_from_args(args, muscle, protocol)
    written = render_video(
        rig,
        protocol,
        out,
        args.name,
        args.format,
        settings,
        progress=not args.no_progress,
        gif_scale=args.gif_scale,
    )
    print(f"wrote {', '.join(str(p) for p in written.values())}")
    return 0
