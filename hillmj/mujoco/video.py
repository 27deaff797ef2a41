"""Offscreen videos of a rig running a protocol, with the stimulation and force traces.

Each frame is the MuJoCo scene (rendered offscreen: :func:`offscreen_renderer` finds an OpenGL
back end that works here, or names the fix) next to a panel with σ/q and the forces over the
whole experiment and a cursor at the frame's time. The MTC tendons are coloured by their muscle's activity q (grey-blue at rest,
red at full activation).

The experiment runs twice: once for the traces, once to render; the simulation is
deterministic, so both runs agree. :func:`render_frames` produces the frames;
:func:`render_video` writes MP4 (ffmpeg from imageio-ffmpeg) and/or GIF files through
:class:`hillmj.io.OutputDir`, which never overwrites a file without ``force``.
"""

from __future__ import annotations

import importlib
import math
import os
import platform
import sys
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NoReturn

import mujoco
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..io import OutputDir
from ..simulate import SimulationResult
from .experiments import run
from .rigs import Rig

__all__ = [
    "VideoSettings",
    "Overlay",
    "render_frames",
    "render_video",
    "activation_rgba",
    "default_camera",
    "offscreen_renderer",
    "OffscreenRenderingError",
]

_REST = np.array([0.55, 0.62, 0.75, 1.0])
_ACTIVE = np.array([0.85, 0.08, 0.08, 1.0])


class OffscreenRenderingError(RuntimeError):
    """MuJoCo cannot render offscreen in this process: no OpenGL back end works here."""


_FIX = "set MUJOCO_GL=egl (or MUJOCO_GL=osmesa, with its library installed) before starting Python"
# Once MuJoCo failed to make a GL context, a second attempt can abort the process (a FatalError
# inside a static initialiser): the first failure is kept and raised again instead.
_gl_failure: str | None = None
_gl_ready = False


def _one_line(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {' '.join(str(exc).split())}"


def _glfw_opens_a_window(cls) -> bool:
    """Whether mujoco's GLFW context gets a window: without one (no display) it fails silently,
    and MuJoCo's context creation raises FatalError."""
    import glfw

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # GLFWError warnings: the answer is the False below
            ctx = cls(16, 16)
            try:
                ctx.make_current()
                return bool(glfw.get_current_context())
            finally:
                ctx.free()
    except Exception:
        return False


def _working_context(name: str):
    """mujoco's GLContext class of the back end ``name`` ("egl", "osmesa") if it makes a context here."""
    platform_before = os.environ.get("PYOPENGL_PLATFORM")
    try:
        cls = importlib.import_module(f"mujoco.{name}").GLContext  # sets PYOPENGL_PLATFORM if unset
        # without __del__, as mujoco.Renderer makes its contexts: a constructor that raised leaves
        # an object whose __del__ fails with "Exception ignored" noise at exit
        ctx = type(f"_Probe{cls.__name__}", (cls,), {"__del__": lambda self: None})(16, 16)
        try:
            ctx.make_current()
        finally:
            ctx.free()
        return cls
    except Exception:
        # the next back end's import refuses a PYOPENGL_PLATFORM naming another one
        if platform_before is None:
            os.environ.pop("PYOPENGL_PLATFORM", None)
        raise


def _ensure_gl_context() -> None:
    """Make mujoco.Renderer's GL back end one that works here (see :func:`offscreen_renderer`),
    or raise OffscreenRenderingError. Only GLFW is probed: EGL and OSMesa raise Python errors
    of their own before MuJoCo makes its context."""
    global _gl_ready
    if _gl_failure is not None:
        raise OffscreenRenderingError(_gl_failure)
    if _gl_ready:
        return
    # the module mujoco.Renderer takes its GLContext from (mujoco.rendering.classic.gl_context in 4.x)
    gl_context = sys.modules[mujoco.Renderer.__module__].gl_context
    cls = getattr(gl_context, "GLContext", None)
    if cls is None or not cls.__module__.startswith("mujoco.glfw") or _glfw_opens_a_window(cls):
        _gl_ready = True
        return
    requested = os.environ.get("MUJOCO_GL", "")
    if requested.strip().lower() == "glfw" or platform.system() != "Linux":
        _fail(
            f"MuJoCo cannot render offscreen: GLFW opens no window here (MUJOCO_GL={requested!r}, no display?); {_FIX}"
        )
    tried = []
    for name in ("egl", "osmesa"):
        try:
            gl_context.GLContext = _working_context(name)
        except Exception as exc:
            tried.append(f"{name}: {_one_line(exc)}")
            continue
        os.environ["MUJOCO_GL"] = name
        _gl_ready = True
        return
    _fail(
        f"MuJoCo cannot render offscreen: MUJOCO_GL is {'unset' if not requested else repr(requested)} and GLFW "
        f"opens no window here (no display), and neither offscreen back end works ({'; '.join(tried)}); {_FIX}"
    )


def _fail(message: str) -> NoReturn:
    global _gl_failure
    _gl_failure = message
    raise OffscreenRenderingError(message)


def offscreen_renderer(model: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
    """A ``mujoco.Renderer`` on an OpenGL back end that works in this process.

    mujoco picks its back end once, from MUJOCO_GL, when it is first imported; unset, that is
    GLFW, which needs a display. Where GLFW opens no window on Linux, mujoco.Renderer is
    switched to EGL, or else OSMesa, as if MUJOCO_GL had named it (and MUJOCO_GL is set for
    child processes). A back end MUJOCO_GL names is kept. A machine where none works gets one
    line that says what to set, never MuJoCo's FatalError or an abort at the next attempt.

    Raises:
        OffscreenRenderingError: no back end works here (raised again by every later call).
        ValueError: the size exceeds the model's offscreen buffer.
    """
    _ensure_gl_context()
    try:
        return mujoco.Renderer(model, height=height, width=width)
    except ValueError:
        raise  # the model's offscreen buffer is too small: nothing to do with GL
    except Exception as exc:  # GL back ends raise assorted types (ImportError, RuntimeError, FatalError)
        gl = os.environ.get("MUJOCO_GL")
        _fail(f"MuJoCo cannot render offscreen (MUJOCO_GL={gl!r}; {_one_line(exc)}); {_FIX}")


def activation_rgba(q: float) -> np.ndarray:
    """Tendon colour for activity q ∈ [0, 1]: grey-blue at rest to red when fully active.

    The colour is blended with √q, so that the low activities of a held posture show.
    """
    w = float(np.sqrt(np.clip(q, 0.0, 1.0)))
    return (1.0 - w) * _REST + w * _ACTIVE


@dataclass(frozen=True)
class VideoSettings:
    """How to render.

    Attributes:
        fps: frames per second of the video.
        speed: playback speed (0.25: four times slower than real time).
        width, height: size of the scene view [px] (rounded to multiples of 16 for the codec).
        panel_width: width of the trace panel [px]; 0 for none.
        trace_dt: sample interval of the traces [s] (a multiple of the rig's timestep).
    """

    fps: float = 30.0
    speed: float = 0.25
    width: int = 640
    height: int = 480
    panel_width: int = 480
    trace_dt: float = 1e-3

    def __post_init__(self) -> None:
        for name in ("fps", "speed", "trace_dt"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"VideoSettings.{name} = {v!r} is invalid: expected a positive number")
        for name in ("width", "height"):
            v = getattr(self, name)
            if not (isinstance(v, int) and 16 <= v <= 4096):
                raise ValueError(f"VideoSettings.{name} = {v!r} is invalid: expected pixels in [16, 4096]")
        if not (isinstance(self.panel_width, int) and 0 <= self.panel_width <= 4096):
            raise ValueError(
                f"VideoSettings.panel_width = {self.panel_width!r} is invalid: expected pixels in [0, 4096]"
            )

    @property
    def size(self) -> tuple[int, int, int]:
        """(scene width, scene height, panel width) rounded to multiples of 16."""

        def r16(x: int) -> int:
            return max(16, int(round(x / 16.0)) * 16)

        return r16(self.width), r16(self.height), (r16(self.panel_width) if self.panel_width else 0)

    def frame_times(self, t_span: tuple[float, float]) -> np.ndarray:
        t0, t1 = map(float, t_span)
        step = self.speed / self.fps
        return t0 + step * np.arange(int(np.floor((t1 - t0) / step + 1e-9)) + 1)


@dataclass(frozen=True, eq=False)
class Overlay:
    """An extra trace in the panel, e.g. the recording a replayed reconstruction should match.

    Attributes:
        label: legend entry.
        t: times [s]; y: values (N on the ``"force"`` axis, σ on the ``"sigma"`` axis, mm on
            the ``"length"`` axis, which adds a panel with the rig's l_MTC).
        axis: ``"force"``, ``"sigma"`` or ``"length"``.
    """

    label: str
    t: np.ndarray
    y: np.ndarray
    axis: str = "force"

    def __post_init__(self) -> None:
        if self.axis not in ("force", "sigma", "length"):
            raise ValueError(f"Overlay.axis = {self.axis!r} is invalid: expected 'force', 'sigma' or 'length'")


class _Panel:
    """The trace panel: drawn once, then a cursor per frame (matplotlib blitting)."""

    def __init__(
        self,
        results: dict[str, SimulationResult],
        width: int,
        height: int,
        title: str,
        overlays: Sequence[Overlay] = (),
    ):
        dpi = 100
        self.fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.fig)
        with_length = any(ov.axis == "length" for ov in overlays)
        axes = self.fig.subplots(3 if with_length else 2, 1, sharex=True)
        ax_s, ax_f = axes[0], axes[1]
        # margins in pixels, so that labels fit at any panel size
        self.fig.subplots_adjust(
            left=58 / width, right=1 - 12 / width, top=1 - 30 / height, bottom=40 / height, hspace=0.12
        )
        colors = ["tab:red", "tab:blue", "tab:green", "tab:purple"]
        first = next(iter(results.values()))
        for (name, r), c in zip(results.items(), colors):
            lab = name if len(results) > 1 else None
            ax_s.plot(r.t, r.sigma, color=c, lw=1.0, ls=":", label=None)
            ax_s.plot(r.t, r.q, color=c, lw=1.4, label=lab)
            ax_f.plot(r.t, r.F_MTC, color=c, lw=1.4, label=(f"F_MTC {name}" if lab else "F_MTC"))
        if "transducer_force_N" in first.extra:
            ax_f.plot(first.t, first.extra["transducer_force_N"], color="0.35", lw=0.9, ls="--", label="transducer")
        if with_length:
            ax_l = axes[2]
            for r, c in zip(results.values(), colors):
                ax_l.plot(r.t, r.l_MTC * 1e3, color=c, lw=1.4, label="l_MTC")
            ax_l.set_ylabel("l_MTC [mm]", fontsize=8)
        for ov in overlays:
            ax = {"force": ax_f, "sigma": ax_s, "length": axes[-1]}[ov.axis]
            ax.plot(ov.t, ov.y, color="0.55", lw=2.2, alpha=0.7, zorder=0, label=ov.label)
        ax_s.set_ylabel("σ (dotted), q", fontsize=8)
        ax_s.set_ylim(-0.05, 1.05)
        ax_f.set_ylabel("force [N]", fontsize=8)
        axes[-1].set_xlabel("t [s]", fontsize=8)
        ax_f.legend(fontsize=7, loc="upper right")
        if with_length:
            axes[2].legend(fontsize=7, loc="upper right")
        if len(results) > 1 or any(ov.axis == "sigma" for ov in overlays):
            ax_s.legend(fontsize=7, loc="upper right")
        for ax in axes:
            ax.grid(alpha=0.3)
            ax.tick_params(labelsize=7)
        ax_f.set_xlim(first.t[0], first.t[-1])
        # scale to the muscle forces: a transducer's transients must not squash them
        f_all = np.concatenate([r.F_MTC for r in results.values()] + [ov.y for ov in overlays if ov.axis == "force"])
        lo, hi = float(np.nanmin(f_all)), float(np.nanmax(f_all))
        pad = 0.08 * max(hi - lo, 1e-6)
        ax_f.set_ylim(lo - pad, hi + pad)
        self.title = self.fig.suptitle(title, fontsize=9)
        self.canvas.draw()
        self.background = self.canvas.copy_from_bbox(self.fig.bbox)
        self.cursors = [ax.axvline(first.t[0], color="k", lw=1.0, animated=True) for ax in axes]
        # mid-height, boxed: σ and q sit near 0 or 1 most of the time, so the clock stays legible
        self.clock = ax_s.text(0.02, 0.5, "", transform=ax_s.transAxes, fontsize=8, va="center", animated=True,
                               bbox={"facecolor": "white", "alpha": 0.85, "edgecolor": "none", "pad": 1.5})  # fmt: skip
        self.axes = tuple(axes)

    def image(self, t: float) -> np.ndarray:
        self.canvas.restore_region(self.background)
        for cur, ax in zip(self.cursors, self.axes):
            cur.set_xdata([t, t])
            ax.draw_artist(cur)
        self.clock.set_text(f"t = {t:.3f} s")
        self.axes[0].draw_artist(self.clock)
        self.canvas.blit(self.fig.bbox)
        return np.asarray(self.canvas.buffer_rgba())[:, :, :3].copy()


def default_camera(rig: Rig, aspect: float) -> mujoco.MjvCamera:
    """The MJCF camera "view" if the rig has one, else a side view framing the apparatus.

    The framing uses the geoms' oriented bounding boxes, not their bounding spheres: a long
    thin base plate has a sphere as tall as it is long, which left the rig a sliver in the
    middle of the frame. ``aspect`` is the scene's width / height."""
    cam = mujoco.MjvCamera()
    m, d = rig.model, rig.data
    view = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, "view")
    if view >= 0:
        cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        cam.fixedcamid = view
        return cam
    if not (isinstance(aspect, (int, float)) and math.isfinite(aspect) and aspect > 0):
        raise ValueError(f"aspect = {aspect!r} is invalid: expected the scene's width / height, a positive number")
    keep = [g for g in range(m.ngeom) if m.geom_type[g] != mujoco.mjtGeom.mjGEOM_PLANE]
    if not keep:
        raise ValueError(f"the {rig.name} rig has no geoms but planes: nothing to frame (give it a 'view' camera)")
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
    corners = []
    for g in keep:
        centre, half = m.geom_aabb[g, :3], m.geom_aabb[g, 3:]
        local = centre + signs * half
        corners.append(d.geom_xpos[g] + local @ d.geom_xmat[g].reshape(3, 3).T)
    pts = np.concatenate(corners)
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.azimuth, cam.elevation = 90.0, -15.0  # a side view: x across, z up, slightly from above
    cam.lookat[:] = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    az, el = np.radians(cam.azimuth), np.radians(cam.elevation)
    forward = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    tan_v = np.tan(np.radians(float(m.vis.global_.fovy)) / 2.0)
    tan_h = tan_v * aspect
    # the nearest distance at which every corner projects inside the frame with a 10 % margin,
    # exact under perspective (parts nearer the camera than the look-at point appear larger)
    rel = pts - cam.lookat
    depth_offset = rel @ forward
    need = np.maximum(np.abs(rel @ right) / tan_h, np.abs(rel @ up) / tan_v) * 1.1 - depth_offset
    cam.distance = float(need.max())
    return cam


def render_frames(
    rig: Rig,
    protocol,
    on_frame: Callable[[np.ndarray, float], None],
    settings: VideoSettings = VideoSettings(),
    progress: bool = True,
    overlays: Sequence[Overlay] = (),
    title: str | None = None,
    initial_sigma: float | None = None,
) -> SimulationResult:
    """Render ``protocol`` on ``rig`` and hand each RGB frame (uint8, H×W×3) to ``on_frame(frame, t)``.

    ``overlays`` are drawn into the trace panel; ``title`` replaces its default title;
    ``initial_sigma`` is passed to :func:`hillmj.mujoco.run`.

    Returns:
        The result of the traced run.
    """
    from ..progress import progress_bar

    width, height, panel_w = settings.size
    m = rig.model
    if width > m.vis.global_.offwidth or height > m.vis.global_.offheight:
        raise ValueError(
            f"video size {width}x{height} exceeds the model's offscreen buffer "
            f"{m.vis.global_.offwidth}x{m.vis.global_.offheight} (<visual><global offwidth/offheight>)"
        )
    _ensure_gl_context()  # a machine that cannot render says so before the traced run
    result = run(rig, protocol, dt=settings.trace_dt, initial_sigma=initial_sigma)
    results = result.extra.get("muscles", {rig.muscle_names[0]: result})
    title = title or f"{protocol.mode} on the {rig.name} rig ({rig.muscle().name}/{rig.muscle().variant})"
    panel = _Panel(results, panel_w, height, title, overlays) if panel_w else None
    times = settings.frame_times(protocol.t_span)
    tendons = [int(t) for t in rig.hill.tendon_ids]
    original_rgba = m.tendon_rgba[tendons].copy()
    renderer = offscreen_renderer(m, height, width)
    state: dict = {}
    bar = progress_bar(total=len(times), desc=f"rendering {protocol.mode}", unit="frame", enabled=progress)

    def frame(rig_: Rig, t: float) -> None:
        if "camera" not in state:
            state["camera"] = default_camera(rig_, width / height)
        for name, tid in zip(rig_.muscle_names, tendons):
            m.tendon_rgba[tid] = activation_rgba(rig_.activation(name))
        renderer.update_scene(rig_.data, camera=state["camera"])
        img = renderer.render()
        if panel is not None:
            img = np.concatenate([img, panel.image(t)], axis=1)
        on_frame(img, t)
        bar.update(1)

    try:
        run(rig, protocol, dt=settings.trace_dt, frame_times=times, on_frame=frame, initial_sigma=initial_sigma)
    finally:
        bar.close()
        renderer.close()
        m.tendon_rgba[tendons] = original_rgba
    return result


class _Mp4Writer:
    """H.264 MP4 through imageio-ffmpeg's frame pipe (it accepts any output file name)."""

    def __init__(self, path: str, fps: float):
        self.path, self.fps, self._gen = path, fps, None

    def append_data(self, img: np.ndarray) -> None:
        if self._gen is None:
            import imageio_ffmpeg

            h, w = img.shape[:2]
            # the temporary output name has no video suffix: name the container explicitly
            self._gen = imageio_ffmpeg.write_frames(
                self.path, (w, h), fps=self.fps, codec="libx264", quality=7, macro_block_size=16,
                output_params=["-f", "mp4"], ffmpeg_log_level="error",
            )  # fmt: skip
            self._gen.send(None)
        self._gen.send(np.ascontiguousarray(img))

    def close(self) -> None:
        if self._gen is not None:
            self._gen.close()


def _gif_writer(path: str, fps: float):
    import imageio.v2 as imageio

    return imageio.get_writer(path, format="GIF", mode="I", duration=1000.0 / fps, loop=0)


def render_video(
    rig: Rig,
    protocol,
    out: str | os.PathLike | OutputDir,
    name: str = "video",
    formats: Sequence[str] = ("mp4",),
    settings: VideoSettings = VideoSettings(),
    *,
    force: bool = False,
    progress: bool = True,
    gif_scale: float = 0.5,
    overlays: Sequence[Overlay] = (),
    title: str | None = None,
    initial_sigma: float | None = None,
) -> dict[str, Path]:
    """Render ``protocol`` on ``rig`` to ``<out>/<name>.mp4`` and/or ``.gif``.

    Args:
        rig, protocol: what to film (see :func:`hillmj.mujoco.run`).
        out: output directory (an :class:`hillmj.io.OutputDir` or a path).
        name: base file name.
        formats: any of ``"mp4"``, ``"gif"``.
        settings: frame rate, playback speed, sizes.
        force: overwrite existing files.
        progress: show a progress bar.
        gif_scale: the GIF's frames are scaled by this factor (GIFs of full-size frames are large).
        overlays, title, initial_sigma: see :func:`render_frames`.

    Returns:
        The written files by format.
    """
    formats = tuple(dict.fromkeys(f.lower().lstrip(".") for f in formats))
    bad = [f for f in formats if f not in ("mp4", "gif")]
    if bad or not formats:
        raise ValueError(f"video formats {list(formats)} are invalid: expected 'mp4' and/or 'gif'")
    if not (0.0 < gif_scale <= 1.0):
        raise ValueError(f"gif_scale = {gif_scale!r} is invalid: expected a factor in (0, 1]")
    if not isinstance(out, OutputDir):
        with OutputDir(out, force=force) as outdir:
            return render_video(rig, protocol, outdir, name, formats, settings, progress=progress, overlays=overlays,
                                title=title, initial_sigma=initial_sigma, gif_scale=gif_scale)  # fmt: skip
    outdir = out
    files = {f: f"{name}.{f}" for f in formats}
    outdir.check(files.values())
    step = max(1, int(round(1.0 / gif_scale)))
    written: dict[str, Path] = {}

    # each file is written to a temporary sibling and moved into place when complete
    def write_all(tmp_paths: dict[str, str]) -> None:
        writers = {}
        try:
            for f, p in tmp_paths.items():
                writers[f] = _Mp4Writer(p, settings.fps) if f == "mp4" else _gif_writer(p, settings.fps)

            def on_frame(img: np.ndarray, t: float) -> None:
                for f, w in writers.items():
                    w.append_data(img if f == "mp4" else img[::step, ::step])

            render_frames(rig, protocol, on_frame, settings, progress, overlays, title, initial_sigma)
        finally:
            for w in writers.values():
                w.close()

    pending: dict[str, str] = {}

    # OutputDir writes one file at a time; nest the staged writers so all temporaries exist
    # while the frames are rendered once, and each is renamed only after rendering succeeded
    def nested(i: int) -> None:
        if i == len(formats):
            return
        f = formats[i]

        def writer(tmp: str) -> None:
            pending[f] = tmp
            if i + 1 < len(formats):
                nested(i + 1)
            else:
                write_all(pending)

        written[f] = outdir.write_bytes_from(files[f], writer)

    nested(0)
    return {f: written[f] for f in formats}
