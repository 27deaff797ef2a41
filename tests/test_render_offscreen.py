"""Rendering without MUJOCO_GL and without a display: a working offscreen back end or one line
that says what to set, never MuJoCo's FatalError or an aborted process.

Each case runs in a fresh process: mujoco reads MUJOCO_GL once, when it is first imported, and
a failed GL context leaves a process that aborts at its next attempt.
"""

import importlib.util
import json
import os
import platform
import subprocess
import sys

import numpy as np
import pytest

pytestmark = pytest.mark.skipif(platform.system() != "Linux", reason="the headless back ends are Linux's")

ENV_IDS = ["HillIsometric-v0", "HillAntagonist-v0"] + (
    ["HillMyoElbow-v0"] if importlib.util.find_spec("myo_sim") else []
)

RENDER_TWO = """
import json, os, sys
import gymnasium as gym
import hillmj
from hillmj.mujoco.video import OffscreenRenderingError
out = []
for env_id in sys.argv[1:]:
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=0)
    try:
        frame = env.render()
    except OffscreenRenderingError as exc:
        out.append({"error": str(exc)})
    else:
        out.append({"shape": list(frame.shape), "dtype": str(frame.dtype), "std": float(frame.std())})
    env.close()
print(json.dumps({"renders": out, "MUJOCO_GL": os.environ.get("MUJOCO_GL")}))
"""


def headless(**extra: str) -> dict[str, str]:
    """This process's environment without a display or a chosen GL back end (the tests' conftest sets one)."""
    gone = ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY", "PYOPENGL_PLATFORM")
    return {**{k: v for k, v in os.environ.items() if k not in gone}, "PYTHONWARNINGS": "ignore", **extra}


def render_in_a_fresh_process(env: dict[str, str]) -> dict:
    proc = subprocess.run([sys.executable, "-c", RENDER_TWO, *ENV_IDS], env=env, capture_output=True, text=True,
                          timeout=300)  # fmt: skip
    assert proc.returncode == 0, f"exit code {proc.returncode}: {proc.stderr[-2000:]}"
    return json.loads(proc.stdout.strip().splitlines()[-1])


def assert_one_line_naming_the_fix(message: str) -> None:
    assert "\n" not in message and "MuJoCo cannot render offscreen" in message and "set MUJOCO_GL=egl" in message


def test_environments_render_one_after_the_other_without_mujoco_gl_or_a_display():
    got = render_in_a_fresh_process(headless())
    renders = got["renders"]
    assert len(renders) == len(ENV_IDS)
    if "error" in renders[0]:  # no offscreen back end on this machine: the same line each time
        for r in renders:
            assert_one_line_naming_the_fix(r["error"])
        assert len({r["error"] for r in renders}) == 1
        return
    for r in renders:
        assert r["shape"] == [480, 640, 3] and r["dtype"] == "uint8" and r["std"] > 5.0, r
    assert got["MUJOCO_GL"] in ("egl", "osmesa")  # the choice, for child processes too


@pytest.mark.parametrize(
    "setting",
    [
        {"MUJOCO_GL": "glfw"},  # a back end named on purpose is kept, and GLFW needs a display
        {"PYOPENGL_PLATFORM": "osmesa"},  # EGL refused: OSMesa is the one left
    ],
    ids=["glfw named", "egl refused"],
)
def test_without_a_working_back_end_every_render_raises_one_line(setting):
    renders = render_in_a_fresh_process(headless(**setting))["renders"]
    assert len(renders) == len(ENV_IDS)
    if "MUJOCO_GL" in setting or "error" in renders[0]:
        for r in renders:
            assert_one_line_naming_the_fix(r["error"])
    else:  # OSMesa is installed here
        for r in renders:
            assert r["shape"] == [480, 640, 3] and r["std"] > 5.0, r


def hillmj_video(tmp_path, env: dict[str, str]) -> subprocess.CompletedProcess:
    args = ["video", "--t-end", "0.1", "--fps", "20", "--speed", "1", "--width", "160", "--height", "128"]
    args += ["--panel-width", "0", "--out", str(tmp_path), "--no-progress"]
    return subprocess.run([sys.executable, "-m", "hillmj", *args], env=env, capture_output=True, text=True,
                          timeout=300)  # fmt: skip


def test_hillmj_video_renders_without_mujoco_gl_or_a_display(tmp_path):
    import imageio_ffmpeg

    proc = hillmj_video(tmp_path, headless())
    if proc.returncode == 2:  # no offscreen back end on this machine
        (line,) = proc.stderr.strip().splitlines()
        assert line.startswith("hillmj video: error: ")
        assert_one_line_naming_the_fix(line)
        return
    assert proc.returncode == 0, proc.stderr[-2000:]
    reader = imageio_ffmpeg.read_frames(str(tmp_path / "video.mp4"))
    w, h = next(reader)["size"]
    frames = [np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in reader]
    assert len(frames) == 3 and frames[0].shape == (128, 160, 3) and frames[-1].std() > 5.0


def test_hillmj_video_without_a_working_back_end_is_one_line_and_writes_nothing(tmp_path):
    proc = hillmj_video(tmp_path / "out", headless(MUJOCO_GL="glfw"))
    assert proc.returncode == 2, proc.stderr[-2000:]
    (line,) = proc.stderr.strip().splitlines()
    assert line.startswith("hillmj video: error: ")
    assert_one_line_naming_the_fix(line)
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())
