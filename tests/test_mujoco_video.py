"""Offscreen videos and the MuJoCo command line (``hillmj video``, ``hillmj simulate --engine mujoco``)."""

import json

import imageio.v2 as imageio
import imageio_ffmpeg
import numpy as np
import pytest

import hillmj
from hillmj.cli import main
from hillmj.io import read_csv_columns
from hillmj.mujoco import IsometricRig
from hillmj.mujoco.video import VideoSettings, activation_rgba, render_frames, render_video

SMALL = VideoSettings(fps=20.0, speed=1.0, width=160, height=128, panel_width=160)
SHORT = hillmj.Isometric(stimulation=hillmj.Stimulation.pulse(0.05, 1.0), t_span=(0.0, 0.25))


def red_pixels(img):
    r, g, b = (img[..., k].astype(int) for k in range(3))
    return int(np.count_nonzero((r > 150) & (g < 90) & (b < 90)))


def test_frames_show_the_scene_with_the_tendon_coloured_by_activation():
    rig = IsometricRig(hillmj.load_muscle("piglet_soleus"))
    frames, times = [], []
    result = render_frames(rig, SHORT, lambda img, t: (frames.append(img), times.append(t)), SMALL, progress=False)
    assert len(frames) == 6 and np.allclose(times, np.arange(6) * 0.05)
    assert frames[0].shape == (128, 160 + 160, 3) and frames[0].dtype == np.uint8
    for img in frames:
        scene = img[:, :160]
        assert scene.std() > 10.0  # not blank
        assert len(np.unique(scene.reshape(-1, 3), axis=0)) > 50
    # at rest the tendon is grey-blue, fully activated it is red
    assert result.q[0] < 0.01 and result.q[-1] > 0.9
    assert red_pixels(frames[-1][:, :160]) > red_pixels(frames[0][:, :160]) + 20
    # the rig's tendon colour is restored afterwards
    np.testing.assert_allclose(rig.model.tendon_rgba[0], [0.8, 0.25, 0.25, 1.0], atol=1e-6)
    np.testing.assert_allclose(activation_rgba(0.0)[:3], [0.55, 0.62, 0.75])


def read_mp4(path):
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    w, h = meta["size"]
    return [np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in reader]


def test_render_video_writes_mp4_and_gif_and_never_overwrites(tmp_path):
    rig = IsometricRig(hillmj.load_muscle("piglet_soleus"))
    files = render_video(rig, SHORT, tmp_path, "clip", ("mp4", "gif"), SMALL, progress=False, gif_scale=0.5)
    mp4 = read_mp4(files["mp4"])
    assert len(mp4) == 6 and mp4[0].shape == (128, 320, 3)
    assert all(f.std() > 10.0 for f in mp4)
    gif = imageio.mimread(files["gif"])
    assert len(gif) == 6 and gif[0].shape[:2] == (64, 160)
    assert not list(tmp_path.glob("*.part"))
    with pytest.raises(hillmj.io.OutputExistsError, match="clip.mp4"):
        render_video(rig, SHORT, tmp_path, "clip", ("mp4",), SMALL, progress=False)
    with pytest.raises(ValueError, match="video formats"):
        render_video(rig, SHORT, tmp_path, "other", ("avi",), SMALL, progress=False)


def test_hillmj_video_command(tmp_path, capsys):
    args = ["video", "--mode", "isometric", "--t-end", "0.1", "--fps", "20", "--speed", "1", "--width", "160"]
    args += ["--height", "128", "--panel-width", "0", "--out", str(tmp_path), "--name", "iso", "--no-progress"]
    assert main(args) == 0
    frames = read_mp4(tmp_path / "iso.mp4")
    assert len(frames) == 3 and frames[0].shape == (128, 160, 3)
    assert main(args) == 2
    assert "pass --force" in capsys.readouterr().err
    assert main(args + ["--force"]) == 0
    assert main(["video", "--mode", "isometric", "--rig", "antagonist", "--out", str(tmp_path)]) == 2
    assert "co_contraction" in capsys.readouterr().err


@pytest.mark.parametrize(
    "mode, options", [("isometric", ["--l-mtc-rel", "0.94"]), ("quick_release", ["--mass", "0.6", "--t-end", "0.3"])]
)
def test_simulate_with_the_mujoco_engine_writes_the_same_outputs(tmp_path, mode, options):
    common = ["simulate", "--mode", mode, *options, "--activation", "ch7_zajac", "--out", str(tmp_path)]
    assert main(common + ["--name", "ref"]) == 0
    assert main(common + ["--name", "mj", "--engine", "mujoco"]) == 0
    ref, mj = read_csv_columns(tmp_path / "ref.csv"), read_csv_columns(tmp_path / "mj.csv")
    assert list(ref) == list(mj)
    np.testing.assert_array_equal(ref["time_s"], mj["time_s"])
    assert np.sqrt(np.mean((ref["force_N"] - mj["force_N"]) ** 2)) < 0.003 * 30
    np.testing.assert_array_equal(ref["phase"], mj["phase"])
    setup = json.loads((tmp_path / "mj.json").read_text())
    assert setup["engine"] == "mujoco" and setup["mujoco"]["apparatus"]["type"].endswith("Apparatus")
    assert setup["mujoco"]["rig"] == ("isometric" if mode == "isometric" else "pulley")
    assert (tmp_path / "mj.png").stat().st_size > 10_000
    assert main(common + ["--name", "x", "--rig", "lever"]) == 2  # needs --engine mujoco
    assert main(common + ["--name", "y", "--engine", "mujoco", "--rig", "lever"]) == 2  # wrong rig


@pytest.mark.parametrize("rig_type", ["IsometricRig", "LeverRig", "PulleyRig"])
@pytest.mark.parametrize("size", [(320, 240), (480, 160)])
def test_default_camera_frames_the_whole_apparatus_legibly(rig_type, size):
    """The apparatus fills most of the frame along its long side and touches no edge (the
    bounding-sphere framing left the isometric rig at half the width of the scene)."""
    import mujoco

    import hillmj.mujoco as hm
    from hillmj.mujoco.video import default_camera

    width, height = size
    rig = getattr(hm, rig_type)(hillmj.load_muscle("piglet_soleus"))
    m, d = rig.model, rig.data
    mujoco.mj_forward(m, d)
    cam = default_camera(rig, width / height)
    with mujoco.Renderer(m, height=height, width=width) as renderer:
        renderer.update_scene(d, camera=cam)
        scene = renderer.render().astype(int)
        m.geom_rgba[:, 3] = 0.0
        m.tendon_rgba[:, 3] = 0.0
        renderer.update_scene(d, camera=cam)
        empty = renderer.render().astype(int)
    rows, cols = np.nonzero(np.abs(scene - empty).sum(axis=2) > 30)
    assert rows.size, "nothing of the rig is visible"
    assert rows.min() > 0 and cols.min() > 0 and rows.max() < height - 1 and cols.max() < width - 1
    fill = max((cols.max() - cols.min()) / width, (rows.max() - rows.min()) / height)
    assert fill > 0.6


def test_default_camera_rejects_a_bad_aspect_ratio():
    from hillmj.mujoco.video import default_camera

    rig = IsometricRig(hillmj.load_muscle("piglet_soleus"))
    for bad in (0.0, -1.5, float("nan")):
        with pytest.raises(ValueError, match="aspect = .* is invalid"):
            default_camera(rig, bad)
