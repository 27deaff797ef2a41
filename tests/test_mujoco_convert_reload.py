"""The file ``hillmj convert`` writes is the converted model: plain MuJoCo, in a fresh process that
imports nothing but ``mujoco`` (which loads the plugin through its entry point), from another
directory, compiles it to the model the in-memory conversion compiles to, byte for byte, and
steps it along the same trajectory, bit for bit."""

import importlib.util
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from hillmj.mujoco import converter

# a hinge with two muscles and meshes: a mesh geom with Euler angles in degrees, and in a frame a
# mesh geom by axis and angle and a box fitted to the mesh (MuJoCo's writer writes all three
# back from the compiled frames), a length range MuJoCo computes, numbers with 10 digits
MESH_ARM = """
<mujoco model="mesh arm">
  <compiler angle="degree" meshdir="meshes" eulerseq="zyx"/>
  <option timestep="5e-4"/>
  <asset><mesh name="tet" file="tet.obj"/></asset>
  <default>
    <muscle ctrllimited="true" ctrlrange="0.001 1"/>
    <default class="hillmj_muscle"><geom rgba="1 0 0 1"/></default>
  </default>
  <worldbody>
    <site name="s1" pos="0.02 0 0.3"/><site name="s2" pos="-0.02 0 0.3"/>
    <body name="forearm" pos="0 0 1.000452085">
      <joint name="elbow" type="hinge" axis="0 -1 0" range="-45 90" damping="0.2"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.015" mass="1.2"/>
      <geom type="mesh" mesh="tet" pos="0.1 0.01 0.02" euler="10 20 30" mass="0.3"/>
      <frame pos="0.05 0.01 0" euler="5 -7 11">
        <geom type="mesh" mesh="tet" pos="0.1 0.013 0.02" axisangle="1 2 3 17" mass="0.2"/>
        <geom type="box" mesh="tet" pos="0.1 0.013 0.02" mass="0.2"/>
      </frame>
      <site name="i1" pos="0.05 0 0"/><site name="i2" pos="-0.03 0 0"/>
    </body>
  </worldbody>
  <tendon>
    <spatial name="flexor_t"><site site="s1"/><site site="i1"/></spatial>
    <spatial name="extensor_t"><site site="s2"/><site site="i2"/></spatial>
  </tendon>
  <actuator>
    <muscle name="flexor" tendon="flexor_t" force="600" lengthrange="0.26 0.32" timeconst="0.01 0.04"/>
    <muscle name="extensor" tendon="extensor_t" force="-1" scale="200"/>
  </actuator>
</mujoco>
"""
# an off-centre, irregular tetrahedron: its inertial frame is neither at the origin nor aligned
TETRAHEDRON = (
    "v 0.01 0.02 0.03\nv 0.11 0.025 0.035\nv 0.015 0.09 0.04\nv 0.02 0.03 0.17\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"
)

# every model of myo-sim 0.2.3 that MjSpec.from_file compiles and that has muscles: the rest of
# its XML files are <mujocoinclude> fragments, or have no muscles (finger_v0, motorfinger_v0,
# the scenes); the composed models (MyoSuite's hand and arm) are built by myo_sim.build, not read
MYO_MODELS = [
    "elbow/myoelbow_1dof6muscles.xml",
    "elbow/myoelbow_1dof6muscles_1dofexo.xml",
    "elbow/myoelbow_1dof6muscles_1dofSoftexo_Ideal.xml",
    "elbow/myoelbow_1dof6muscles_1dofSoftexo_sim2.xml",
    "elbow/myoelbow_2dof6muscles.xml",
    "finger/myofinger_v0.xml",
    "osl/myolegs_osl.xml",
]

# run in the fresh process, and here for the in-memory conversion: one code for both
STEPPER = """
import hashlib
import sys

import mujoco
import numpy as np

STEPS, HOLD, SEED = 300, 25, 7


def digest(model):
    buffer = np.empty(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buffer)
    return hashlib.sha256(buffer.tobytes()).hexdigest()


def trajectory(model):
    # qpos, act and actuator_force after every step, under a random control of every actuator
    # held for HOLD steps
    data = mujoco.MjData(model)
    rng = np.random.default_rng(SEED)
    out = np.empty((STEPS, model.nq + model.na + model.nu))
    for k in range(STEPS):
        if k % HOLD == 0:
            data.ctrl[:] = rng.uniform(0.0, 1.0, model.nu)
        mujoco.mj_step(model, data)
        out[k] = np.concatenate([data.qpos, data.act, data.actuator_force])
    return out


if __name__ == "__main__":
    found = {}
    for i, path in enumerate(sys.argv[2:]):
        model = mujoco.MjModel.from_xml_path(path)
        found[f"digest{i}"] = np.array(digest(model))
        found[f"trajectory{i}"] = trajectory(model)
        found[f"gaintype{i}"] = model.actuator_gaintype
        found[f"biastype{i}"] = model.actuator_biastype
    np.savez(sys.argv[1], **found)
"""


def _sources(tmp_path):
    source = tmp_path / "source"
    (source / "meshes").mkdir(parents=True)
    (source / "meshes" / "tet.obj").write_text(TETRAHEDRON)
    (source / "mesh_arm.xml").write_text(MESH_ARM)
    paths = [source / "mesh_arm.xml"]
    if importlib.util.find_spec("myo_sim") is not None:
        import myo_sim

        legacy = Path(myo_sim.__file__).parent / "models" / "legacy"
        paths += [legacy / rel for rel in MYO_MODELS]
    return paths


def test_the_written_file_is_the_converted_model_in_a_fresh_process(tmp_path, cli, monkeypatch):
    sources = _sources(tmp_path)
    # the conversions the command makes, kept: the in-memory models the files must be
    made = []

    def conversion(*args, **kwargs):
        made.append(convert(*args, **kwargs))
        return made[-1]

    convert = converter.conversion
    monkeypatch.setattr(converter, "conversion", conversion)
    written = []
    for source in sources:
        # another directory than the source's, so the asset paths must be rewritten
        out = tmp_path / "out" / f"{source.stem}_hill.xml"
        code, cap = cli(["convert", source, "--out", out])
        assert code == 0, cap.err
        assert "compiles to another model" not in cap.out and "does not load" not in cap.out, cap.out
        assert out.with_name(f"{source.stem}_hill.muscles.csv").is_file()
        written.append(out)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "stepper.py").write_text(STEPPER)
    proc = subprocess.run([sys.executable, "stepper.py", "found.npz", *map(str, written)], cwd=elsewhere,
                          capture_output=True, text=True, timeout=600, check=False)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    found = np.load(elsewhere / "found.npz")
    stepper = {"__name__": "stepper"}
    exec(STEPPER, stepper)
    assert len(made) == len(sources)
    for i, (source, out, conv) in enumerate(zip(sources, written, made)):
        memory = conv.spec.compile()
        hill = [memory.actuator(m.actuator).id for m in conv.muscles]
        # detached from the muscle class: MuJoCo's fixed gain and no bias, the plugin's force; a rigid
        # tendon's affine gain, through which implicit integrators read its damping state
        rigid = np.array([m.muscle.tendon == "rigid" for m in conv.muscles])
        gain = np.where(rigid, mujoco.mjtGain.mjGAIN_AFFINE, mujoco.mjtGain.mjGAIN_FIXED)
        assert np.array_equal(found[f"gaintype{i}"][hill], gain), source.name
        assert np.all(found[f"biastype{i}"][hill] == mujoco.mjtBias.mjBIAS_NONE), source.name
        # the whole compiled model, every array and option, as MuJoCo saves it
        if str(found[f"digest{i}"]) != stepper["digest"](memory):
            differences = conv.differences(mujoco.MjModel.from_xml_path(str(out)))
            pytest.fail(f"{source.name}: the written file compiles to another model: {differences}")
        expected = stepper["trajectory"](memory)
        got = found[f"trajectory{i}"]
        assert np.all(np.isfinite(expected)), source.name
        assert np.array_equal(got, expected), f"{source.name}: largest difference {np.max(np.abs(got - expected))}"


def test_a_relative_out_path_is_the_same_model_and_another_mesh_file_is_not(tmp_path, cli, monkeypatch):
    # MuJoCo keeps asset paths as they were reached (through the written meshdir, from the working
    # directory), so the comparison is by the file named; a file that names another mesh differs
    source = _sources(tmp_path)[0]
    monkeypatch.chdir(tmp_path)
    code, cap = cli(["convert", str(source.relative_to(tmp_path)), "--out", "sub/arm.xml"])
    assert code == 0, cap.err
    assert "compiles to another model" not in cap.out, cap.out
    conv = converter.conversion(str(source))
    written = tmp_path / "sub" / "arm.xml"
    assert conv.differences(mujoco.MjModel.from_xml_path("sub/arm.xml")) == {}
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "tet.obj").write_text(TETRAHEDRON)
    text = written.read_text()
    meshdir = text.split('meshdir="', 1)[1].split('"', 1)[0]
    (tmp_path / "sub" / "moved.xml").write_text(text.replace(f'meshdir="{meshdir}"', 'meshdir="../other"'))
    differences = conv.differences(mujoco.MjModel.from_xml_path("sub/moved.xml"))
    assert list(differences) == ["mesh_file"], differences
