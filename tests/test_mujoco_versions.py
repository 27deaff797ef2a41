"""The plugin under every MuJoCo 4 a user may have: built for the version present, quiet where it cannot be.

Each MuJoCo is installed into a directory of its own (``pip install --target``) and put first on
the path of a fresh process, as if it were the user's; the plugin is built into an empty
``HILLMJ_PLUGIN_DIR``, so the build itself is what is tested.
"""

import json
import os
import shutil
import subprocess
import sys
import tomllib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import mujoco
import numpy as np
import pytest
from packaging.requirements import Requirement
from test_mujoco_plugin import STEP_ISOMETRIC, _reference_isometric

import hillmj.models
from hillmj.mujoco import plugin as P

ROOT = Path(__file__).resolve().parents[1]
OTHERS = ("4.0.1", "4.2.0")  # beside the suite's own MuJoCo (pyproject's dev extra)

# plain MuJoCo: nothing of hillmj's but what `import mujoco` loads through the entry point
PLAIN = (
    r"""
import json, sys
import mujoco
assert "hillmj.mujoco" in sys.modules  # the entry point loaded the plugin
model_path = sys.argv[1]
"""
    + STEP_ISOMETRIC
    + r"""
import hillmj.mujoco
print(json.dumps({"version": mujoco.__version__, "library": hillmj.mujoco.PLUGIN_LIBRARY, "force": out,
                  "warnings": int(sum(w.number for w in d.warning))}))
"""
)


@pytest.fixture(scope="module")
def mujocos(tmp_path_factory):
    """Version -> a directory that holds that MuJoCo (the suite's own: None, the installed one)."""
    if shutil.which("gcc") is None:
        pytest.skip("needs gcc to build the plugin")
    root = tmp_path_factory.mktemp("mujocos")

    def install(version):
        target = root / version
        cmd = [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(target),
               f"mujoco=={version}", f"mujoco-core=={version}"]  # fmt: skip
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=600, check=False)
        assert done.returncode == 0, f"pip could not install MuJoCo {version}:\n{done.stderr}"
        return target

    with ThreadPoolExecutor(2) as pool:
        dirs = dict(zip(OTHERS, pool.map(install, OTHERS)))
    return {mujoco.__version__: None, **dirs}


def _env(path: Path | None, plugin_dir: Path, **extra) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("HILLMJ_PLUGIN_DIR", "CC")}
    if path is not None:
        env["PYTHONPATH"] = os.pathsep.join(filter(None, (str(path), env.get("PYTHONPATH"))))
    env["HILLMJ_PLUGIN_DIR"] = str(plugin_dir)
    env.update(extra)
    return env


def test_the_dependency_admits_every_mujoco_4_and_the_build_requires_none():
    """Installing hillmj leaves the user's MuJoCo 4 as it is: the runtime requirement admits each,
    and the build needs no MuJoCo (the plugin is compiled on first use)."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    (req,) = [Requirement(r) for r in project["project"]["dependencies"] if Requirement(r).name == "mujoco"]
    assert all(req.specifier.contains(v) for v in ("4.0.0", "4.0.1", "4.1.0", "4.2.0"))
    assert not req.specifier.contains("3.17.0") and not req.specifier.contains("5.0.0")
    assert not any(Requirement(r).name.startswith("mujoco") for r in project["build-system"]["requires"])


@pytest.fixture(scope="module")
def plain_runs(mujocos, tmp_path_factory):
    """Version -> (plugin directory, finished process) of PLAIN under that MuJoCo, each building
    the plugin into an empty directory of its own."""
    model = str(hillmj.models.path("isometric"))
    root = tmp_path_factory.mktemp("plain")

    def run(item):
        version, path = item
        plugin_dir = root / f"plugin-{version}"
        proc = subprocess.run([sys.executable, "-c", PLAIN, model], capture_output=True, text=True, cwd=root,
                              env=_env(path, plugin_dir), timeout=600, check=False)  # fmt: skip
        return version, (plugin_dir, proc)

    with ThreadPoolExecutor(2) as pool:
        return dict(pool.map(run, mujocos.items()))


def test_plain_mujoco_runs_the_plugin_built_for_each_mujoco_4(plain_runs):
    """In one go, for the suite's MuJoCo and two others: a fresh process whose only hillmj is the
    entry point builds the plugin for its MuJoCo, says nothing while doing so, and runs the shipped
    isometric rig as the reference model does (within 0.005 % F_max, as under the suite's MuJoCo)."""
    muscle, ref = _reference_isometric()
    assert set(plain_runs) == {mujoco.__version__, *OTHERS}
    for version, (plugin_dir, proc) in plain_runs.items():
        assert proc.returncode == 0, f"MuJoCo {version}:\n{proc.stderr}"
        assert proc.stderr == "", f"MuJoCo {version} said:\n{proc.stderr}"
        out = json.loads(proc.stdout)
        assert out["version"] == version
        library = Path(out["library"])
        assert library.is_file() and library.parent.parent == plugin_dir
        assert library.parent.name.startswith(f"mujoco-{version}-")
        rms = np.sqrt(np.mean((np.array(out["force"]) - ref.F_MTC) ** 2)) / muscle.ce.f_max
        assert out["warnings"] == 0 and rms < 0.005 * 0.01, (version, rms)


def test_a_build_for_another_mujoco_in_the_wrong_place_is_refused_naming_both(plain_runs, tmp_path):
    """A library built for MuJoCo 4.0.1 copied by hand to where the build for the suite's MuJoCo
    belongs is refused with a PluginError that names the library and both versions, not loaded
    into a MuJoCo whose structs it would misread."""
    built = next(plain_runs["4.0.1"][0].glob("mujoco-4.0.1-*/*.so"))
    ours = Path(P.PLUGIN_LIBRARY)
    wrong = tmp_path / ours.parent.name / ours.name
    wrong.parent.mkdir()
    shutil.copy(built, wrong)
    script = "try:\n    import hillmj.mujoco\nexcept ImportError as exc:\n    print(type(exc).__name__, exc)\n"
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=tmp_path,
                          env=_env(None, tmp_path), timeout=300, check=False)  # fmt: skip
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    assert proc.stdout.startswith(f"PluginError cannot load the hillmj.muscle plugin library {wrong} into MuJoCo "
                                  f"{mujoco.__version__}"), proc.stdout  # fmt: skip
    assert "libmujoco.so.4.0.1" in proc.stdout


def test_without_a_compiler_import_mujoco_is_quiet_and_hillmj_mujoco_says_why(mujocos, tmp_path):
    """MuJoCo 4.2.0 with no build for it and no compiler: ``import mujoco`` works and says nothing;
    ``import hillmj.mujoco`` raises one PluginError naming the running version, the version a build
    exists for here, and the fixes."""
    plugin_dir = tmp_path / "plugins"
    # a build for the suite's MuJoCo is there (copied where the plugin would look for it)
    ours = Path(P.PLUGIN_LIBRARY)
    (plugin_dir / ours.parent.name).mkdir(parents=True)
    shutil.copy(ours, plugin_dir / ours.parent.name / ours.name)
    script = (
        "import mujoco\n"
        "print('mujoco', mujoco.__version__, flush=True)\n"
        "try:\n"
        "    import hillmj.mujoco\n"
        "except ImportError as exc:\n"
        "    print(type(exc).__module__ + '.' + type(exc).__name__)\n"
        "    print(exc)\n"
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=tmp_path,
                          env=_env(mujocos["4.2.0"], plugin_dir, CC="no-such-compiler"), timeout=300,
                          check=False)  # fmt: skip
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0] == "mujoco 4.2.0" and lines[1] == "hillmj.mujoco.PluginError" and len(lines) == 3
    message = lines[2]
    assert "for MuJoCo 4.2.0, which this process runs" in message
    assert "no C compiler 'no-such-compiler'" in message
    assert f"pip install mujoco=={mujoco.__version__}" in message and "install a C compiler" in message
    assert not list(plugin_dir.glob("mujoco-4.2.0-*/*.so"))


CONVERT = r"""
import json, sys
from pathlib import Path
import mujoco
from hillmj.mujoco import conversion
out = {}
for source in sys.argv[2:]:
    conv = conversion(source)
    path = Path(sys.argv[1]) / Path(source).name
    path.write_text(conv.to_xml(path.parent))
    out[Path(source).name] = conv.differences(mujoco.MjModel.from_xml_path(str(path)))
print(json.dumps({"version": mujoco.__version__, "differences": out}))
"""


def test_the_converted_file_is_the_converted_model_under_each_mujoco_4(mujocos, plain_runs, tmp_path):
    """The converter's exact numbers come from MuJoCo's own XML writer: under each MuJoCo 4 the
    file it writes for myo-sim's elbow and finger compiles to the in-memory conversion, field for
    field (plain_runs has built the plugin for each version already)."""
    myo_sim = pytest.importorskip("myo_sim")
    legacy = Path(myo_sim.__file__).parent / "models" / "legacy"
    sources = [str(legacy / "elbow" / "myoelbow_1dof6muscles.xml"), str(legacy / "finger" / "myofinger_v0.xml")]
    for version, path in mujocos.items():
        out = tmp_path / version
        out.mkdir()
        proc = subprocess.run([sys.executable, "-c", CONVERT, str(out), *sources], capture_output=True, text=True,
                              cwd=tmp_path, env=_env(path, plain_runs[version][0]), timeout=600, check=False)  # fmt: skip
        assert proc.returncode == 0, f"MuJoCo {version}:\n{proc.stderr}"
        result = json.loads(proc.stdout)
        assert result["version"] == version
        assert result["differences"] == {"myoelbow_1dof6muscles.xml": {}, "myofinger_v0.xml": {}}, version


# a rigid muscle pulling 50 g on a slide (J = 1) at 2 ms under implicitfast, in MJCF: its damping state
# act[2] and the affine gain "0 0 -1" through which MuJoCo's implicit step reads it, from a class
RIGID = r"""
import json
import mujoco
import numpy as np
from hillmj.mujoco import HillMuscles
from hillmj.mujoco import plugin as P
from hillmj import kernels as K
xml = '''
<mujoco>
  <option timestep="2e-3" integrator="implicitfast" gravity="0 0 0"/>
  <default><default class="rigid"><general gaintype="affine" gainprm="0 0 -1"/></default></default>
  <extension><plugin plugin="hillmj.muscle"/></extension>
  <worldbody>
    <site name="a"/>
    <body name="b" pos="0.0615 0 0"><joint name="x" type="slide" axis="1 0 0"/><geom size="0.005" mass="0.05"/><site name="s"/></body>
  </worldbody>
  <tendon><spatial name="t"><site site="a"/><site site="s"/></spatial></tendon>
  <actuator>
    <plugin name="m" class="rigid" plugin="hillmj.muscle" tendon="t" actdim="3" dyntype="user"><config key="tendon" value="rigid"/></plugin>
  </actuator>
</mujoco>'''
m = mujoco.MjModel.from_xml_string(xml)
d = mujoco.MjData(m)
d.ctrl[0] = 0.5
d.qvel[0] = 0.01
mujoco.mj_step(m, d)
hill = HillMuscles(m)
p, _, _ = K.pack(hill.muscle(), rigid=True)
mujoco.mj_forward(m, d)
st = hill.state(d)
law = P.force_law_rigid(st.l_mtc, st.v_mtc, st.q, p)
force = float(-d.actuator_force[0])
mujoco.mj_step(m, d)  # its implicit part from the state just evaluated, act[2] included
print(json.dumps({"version": mujoco.__version__, "force": force, "law_force": float(law[0]),
                  "law_slope": float(law[8]), "act2": float(d.act[2]), "qderiv": float(d.qDeriv[0]),
                  "gaintype": int(m.actuator_gaintype[0])}))
"""


def test_every_mujoco_4_takes_a_rigid_muscle_s_damping_from_its_third_state(mujocos, plain_runs, tmp_path):
    """Under each MuJoCo 4, implicitfast's velocity derivative of a rigid muscle's force is the damping
    the plugin writes into act[2] (read through the class's affine gain), and the force stays the
    plugin's: the derivative a plugin actuator's gain gives, which the force skips."""
    for version, path in mujocos.items():
        proc = subprocess.run([sys.executable, "-c", RIGID], capture_output=True, text=True, cwd=tmp_path,
                              env=_env(path, plain_runs[version][0]), timeout=600, check=False)  # fmt: skip
        assert proc.returncode == 0, f"MuJoCo {version}:\n{proc.stderr}"
        out = json.loads(proc.stdout)
        assert out["version"] == version and out["gaintype"] == int(mujoco.mjtGain.mjGAIN_AFFINE)
        assert out["force"] == out["law_force"] and out["act2"] == out["law_slope"] > 0.0, (version, out)
        assert out["qderiv"] == pytest.approx(-out["act2"], rel=1e-12), (version, out)
