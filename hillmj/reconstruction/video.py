"""The video of ``hillmj reconstruct --video``: the MuJoCo rig replaying the best
reconstruction of a recording beside the recording."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from ..io import OutputDir
from ..stimulation import Stimulation
from .job import RecordingJob
from .problem import ReconstructionResult

__all__ = ["preflight_video", "best_result", "render_best"]


def preflight_video() -> None:
    """Fail before the reconstructions run if offscreen rendering is impossible here.

    Raises:
        hillmj.mujoco.video.OffscreenRenderingError: no OpenGL back end works; the message says
            what to set.
    """
    import mujoco

    from ..mujoco.video import offscreen_renderer

    offscreen_renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), 16, 16).close()


def best_result(job: RecordingJob) -> ReconstructionResult:
    """The result with the least J among the job's methods.

    Raises:
        ValueError: no method produced a finite result.
    """
    finite = [r for r in job.run.results if np.isfinite(r.objective.total)]
    if not finite:
        raise ValueError(f"--video: no method produced a finite result for {job.stem}; nothing was written")
    return min(finite, key=lambda r: r.objective.total)


def render_best(out: OutputDir, job: RecordingJob, best: ReconstructionResult, *, progress: bool = True) -> Path:
    """Render ``best`` on the experiment's ideal MuJoCo rig to ``video.mp4`` in ``out``, from rest
    (the σ = 0 equilibrium, as every method's replay starts), with the recording overlaid."""
    from ..mujoco import apparatus_for, default_rig_for, make_rig
    from ..mujoco.video import Overlay, VideoSettings, render_video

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
    files = render_video(rig, protocol, out, "video", ("mp4",), VideoSettings(), progress=progress,
                         overlays=overlays, title=f"{job.stem}: {best.method} σ (J = {best.objective.total:.3g}) "
                                                  f"on the {rig_name} rig", initial_sigma=0.0)  # fmt: skip
    return files["mp4"]
