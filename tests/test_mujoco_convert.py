"""hillmj convert: MuJoCo <muscle> actuators become hillmj.muscle actuators, the rest of the model kept."""

import csv
import math
import re
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
from mujoco import rollout

import hillmj
from hillmj.mujoco import ConversionError, HillMuscles, conversion, convert
from hillmj.mujoco.converter import apply_overrides, map_muscle

ROOT = Path(__file__).resolve().parents[1]

# two muscles on tendons around a hinge, between a motor and a position actuator; one muscle in
# the <general> spelling with computed force (scale/acc0) and length range
ARM = """
<mujoco model="arm">
  <option timestep="5e-4" integrator="RK4"/>
  <default><muscle ctrllimited="true" ctrlrange="0.001 1"/></default>
  <worldbody>
    <site name="s1" pos="0.02 0 0.3"/><site name="s2" pos="-0.02 0 0.3"/>
    <body name="forearm">
      <joint name="elbow" type="hinge" axis="0 -1 0" range="-0.8 1.6" limited="true" damping="0.2"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.015" mass="1.2"/>
      <site name="i1" pos="0.05 0 0"/><site name="i2" pos="-0.03 0 0"/>
    </body>
  </worldbody>
  <tendon>
    <spatial name="flexor_t"><site site="s1"/><site site="i1"/></spatial>
    <spatial name="extensor_t"><site site="s2"/><site site="i2"/></spatial>
  </tendon>
  <actuator>
    <motor name="assist" joint="elbow" gear="1" ctrlrange="-1 1" ctrllimited="true"/>
    <muscle name="flexor" tendon="flexor_t" force="600" lengthrange="0.26 0.32" timeconst="0.01 0.04"/>
    <general name="extensor" tendon="extensor_t" dyntype="muscle" gaintype="muscle" biastype="muscle"
             gainprm="0.75 1.05 -1 200 0.5 1.6 10 1.3 1.4" biasprm="0.75 1.05 -1 200 0.5 1.6 10 1.3 1.4"
             dynprm="0.01 0.04" ctrllimited="true" ctrlrange="0 1"/>
    <position name="hold" joint="elbow" kp="5"/>
  </actuator>
  <sensor><actuatorfrc name="flexor_force" actuator="flexor"/></sensor>
</mujoco>
"""


@pytest.fixture(scope="module")
def arm_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("arm") / "arm.xml"
    path.write_text(ARM)
    return path


def test_muscles_become_plugin_actuators_in_place(arm_path):
    native = mujoco.MjModel.from_xml_path(str(arm_path))
    result = conversion(arm_path)
    model = result.spec.compile()
    names = [model.actuator(i).name for i in range(model.nu)]
    assert names == ["assist", "flexor", "extensor", "hold"]  # ctrl indices unchanged
    hill = HillMuscles(model)
    assert hill.names == ("flexor", "extensor")
    np.testing.assert_array_equal(model.actuator_ctrlrange, native.actuator_ctrlrange)
    np.testing.assert_array_equal(model.actuator_trnid, native.actuator_trnid)
    assert model.actuator_plugin[0] == -1 and model.actuator_plugin[3] == -1
    # one plugin instance for all muscles, each with its own parameters
    assert model.nplugin == 1 and mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_PLUGIN, 0) == "hillmj_muscles"
    assert hill.instance_ids.tolist() == [0, 0] and hill.muscle("flexor").name == "flexor"
    assert model.nsensor == 1 and model.actuator_gainprm[3, 0] == 5.0  # the rest is untouched
    # the mapped parameters are the compiled native model's (force = -1 resolved to scale/acc0)
    flexor, extensor = hill.muscle("flexor"), hill.muscle("extensor")
    assert flexor.ce.f_max == 600.0
    assert extensor.ce.f_max == pytest.approx(200.0 / native.actuator_acc0[2], rel=1e-12)
    l0 = (0.32 - 0.26) / (1.05 - 0.75)
    assert flexor.ce.l_ce_opt == pytest.approx(l0, rel=1e-12)
    strain = 0.0425 + 0.6 / 0.4 * 0.017
    assert flexor.see.l_see0 == pytest.approx((0.26 - 0.75 * l0) / (1 + strain), rel=1e-12)
    assert flexor.see.delta_f_see0 == pytest.approx(0.4 * 600.0)
    assert extensor.ce.b_rel0 == pytest.approx(10 * 0.25) and extensor.ce.f_e == 1.4


def test_the_mapping_reproduces_mujoco_s_curves_where_it_says_it_does():
    native = {"range0": 0.75, "range1": 1.05, "force": 500.0, "lmin": 0.5, "lmax": 1.6, "vmax": 10.0,
              "fpmax": 1.3, "fvmax": 1.4, "lr0": 0.2, "lr1": 0.26, "tau_act": 0.01, "tau_deact": 0.04,
              "force_given": True}  # fmt: skip
    m = map_muscle("x", native).muscle
    l_opt = m.ce.l_ce_opt
    # half isometric force halfway between lmin and 1, and between 1 and lmax (MuJoCo's FL = 0.5 there)
    for rel in (0.75, 1.3):
        f_isom = hillmj.mtc_forces(m, rel * l_opt, rel * l_opt + 0.5 * m.see.l_see0, 0.0, 1.0).F_isom
        assert float(f_isom) == pytest.approx(0.5, rel=1e-12)
    # the passive force at lmax is MuJoCo's: 1.5 fpmax F_max
    f = hillmj.mtc_forces(m, 1.6 * l_opt, 1.6 * l_opt + 0.5 * m.see.l_see0, 0.0, 0.5)
    assert float(f.F_PEE) == pytest.approx(1.5 * 1.3 * 500.0, rel=1e-12)
    # unloaded shortening at vmax L0/s (q = 1, at the optimum)
    assert m.ce.b_rel0 / m.ce.a_rel0 == pytest.approx(10.0)
    z = map_muscle("x", native, activation="zajac").muscle.activation
    assert (z.tau, z.beta) == (0.01, 0.25)


def test_a_tendon_the_native_data_leave_no_room_for_falls_back_with_a_warning():
    native = {"range0": 0.5, "range1": 1.5, "force": 100.0, "lmin": 0.5, "lmax": 1.6, "vmax": 10.0,
              "fpmax": 1.3, "fvmax": 1.0, "lr0": 0.02, "lr1": 0.1, "tau_act": 0.01, "tau_deact": 0.04,
              "force_given": True}  # fmt: skip
    mapping = map_muscle("adab", native)
    tendon = 0.02 - 0.5 * 0.08
    assert tendon < 0
    assert any(re.search(r"muscle 'adab': .* imply a tendon of -0.02 m", w) for w in mapping.warnings)
    assert any("fvmax = 1 gives no eccentric force enhancement" in w for w in mapping.warnings)
    m = mapping.muscle
    # a tendon of 10 % of lengthrange[0] at F_max, and the middle of the length range (6 cm) at
    # the middle of MuJoCo's operating range (L = 1)
    strain = m.see.delta_u_nll + (m.ce.f_max / m.see.delta_f_see0 - 1.0) * m.see.delta_u_l
    assert m.see.l_see0 * (1.0 + strain) == pytest.approx(0.1 * 0.02, rel=1e-12)
    assert (0.06 - 0.002) / m.ce.l_ce_opt == pytest.approx(1.0, rel=1e-12)
    assert m.l_mtc_ref == pytest.approx(0.002 + m.ce.l_ce_opt, rel=1e-12)
    assert m.ce.f_e == 1.5
    assert mapping.sources["l_see0"].startswith("fallback")


def test_overrides_replace_mapped_values_and_keep_the_muscle_consistent():
    native = {"range0": 0.75, "range1": 1.05, "force": 400.0, "lmin": 0.5, "lmax": 1.6, "vmax": 10.0,
              "fpmax": 1.3, "fvmax": 1.4, "lr0": 0.26, "lr1": 0.32, "tau_act": 0.01, "tau_deact": 0.04,
              "force_given": True}  # fmt: skip
    mapping = map_muscle("biceps", native)
    m0 = mapping.muscle
    # OpenSim's values: F_max doubled scales the tendon's force scale with it; new lengths move l_mtc_ref
    new = apply_overrides(mapping, {"max_isometric_force": "800", "optimal_fiber_length": 0.12,
                                    "tendon_slack_length": 0.15}, "biceps.osim").muscle  # fmt: skip
    assert new.ce.f_max == 800.0 and new.see.delta_f_see0 == pytest.approx(2 * m0.see.delta_f_see0, rel=1e-12)
    strain = m0.l_mtc_ref / m0.see.l_see0 - m0.ce.l_ce_opt / m0.see.l_see0 - 1.0  # unchanged by the scaling
    assert new.l_mtc_ref == pytest.approx(0.15 * (1 + strain) + 0.12, rel=1e-12)
    assert new.ce.delta_w_asc == m0.ce.delta_w_asc  # the rest is the mapping's
    src = apply_overrides(mapping, {"f_max": 800}, "x.csv").sources
    assert src["f_max"] == "x.csv" and "scales with F_max" in src["delta_f_see0"]
    # a given ΔF_SEE,0 is kept; pennation folds into the line of action
    kept = apply_overrides(mapping, {"f_max": 800, "delta_f_see0": 100}).muscle
    assert kept.see.delta_f_see0 == 100.0
    pen = apply_overrides(mapping, {"pennation_angle_at_optimal": math.pi / 3}).muscle
    assert pen.ce.f_max == pytest.approx(200.0, rel=1e-12)
    assert pen.ce.l_ce_opt == pytest.approx(0.5 * m0.ce.l_ce_opt, rel=1e-12)
    for bad, message in [({"f_maxx": 1}, "override 'f_maxx' is not a parameter"),
                         ({"f_max": "abc"}, "override f_max = 'abc' is invalid: expected a finite number"),
                         ({"f_max": -5}, "the overrides are invalid"),
                         ({"pennation": 2.0}, r"pennation 2.0 rad is invalid: expected an angle in \[0, pi/2\)")]:  # fmt: skip
        with pytest.raises(ConversionError, match=f"muscle 'biceps': {message}"):
            apply_overrides(mapping, bad)


def test_cli_reads_its_own_table_back_as_overrides(tmp_path, arm_path, cli):
    out = tmp_path / "arm_hill.xml"
    assert cli(["convert", str(arm_path), "--out", str(out)])[0] == 0
    table = out.with_name("arm_hill.muscles.csv")
    rows = list(csv.DictReader(table.open(newline="")))
    for row in rows:
        if row["actuator"] == "flexor" and row["parameter"] == "l_see0":
            row["value"] = "0.2"
    edited = tmp_path / "edited.csv"
    with edited.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    again = tmp_path / "again.xml"
    code, cap = cli(["convert", str(arm_path), "--out", str(again), "--params", str(edited)])
    assert code == 0, cap.err
    hill = HillMuscles(mujoco.MjModel.from_xml_path(str(again)))
    assert hill.muscle("flexor").see.l_see0 == 0.2
    assert hill.muscle("extensor") == HillMuscles(mujoco.MjModel.from_xml_path(str(out))).muscle("extensor")
    back = {(r["actuator"], r["parameter"]): r for r in csv.DictReader(again.with_name("again.muscles.csv").open())}
    assert back["flexor", "l_see0"]["source"] == "--params edited.csv"
    (tmp_path / "o.json").write_text('{"flexor": {"max_isometric_force": 900}}')
    code, cap = cli(["convert", str(arm_path), "--out", str(tmp_path / "j.xml"), "--params", str(tmp_path / "o.json")])
    assert (
        code == 0
        and HillMuscles(mujoco.MjModel.from_xml_path(str(tmp_path / "j.xml"))).muscle("flexor").ce.f_max == 900
    )
    (tmp_path / "bad.json").write_text('{"biceps": {"f_max": 900}}')
    code, cap = cli(
        ["convert", str(arm_path), "--out", str(tmp_path / "b.xml"), "--params", str(tmp_path / "bad.json")]
    )
    assert code == 2 and "overrides names 'biceps'" in cap.err and not (tmp_path / "b.xml").exists()
    code, cap = cli(
        ["convert", str(arm_path), "--out", str(tmp_path / "z.xml"), "--params", str(table), "--activation", "zajac"]
    )
    assert code == 2 and "has activation 'hatze' but --activation is 'zajac'" in cap.err


def test_a_converted_model_runs_and_rollout_is_thread_independent(arm_path):
    model = convert(arm_path).compile()
    hill = HillMuscles(model)
    rng = np.random.default_rng(5)
    nbatch, nstep = 6, 600
    control = np.zeros((nbatch, nstep, model.nu))
    control[:, :, 1:3] = np.repeat(rng.uniform(0, 1, (nbatch, nstep // 100, 2)), 100, axis=1)
    data = mujoco.MjData(model)
    size = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    init = np.zeros((nbatch, size))
    for b in range(nbatch):
        mujoco.mj_getState(model, data, init[b], mujoco.mjtState.mjSTATE_FULLPHYSICS)
    one, _ = rollout.rollout(model, [mujoco.MjData(model)], init, control)
    two, _ = rollout.rollout(model, [mujoco.MjData(model) for _ in range(2)], init, control)
    np.testing.assert_array_equal(one, two)
    assert np.all(np.isfinite(one))
    # and stepping it directly: no warning, no frozen muscle
    data = mujoco.MjData(model)
    for k in range(4000):
        if k % 200 == 0:
            data.ctrl[hill.ctrl_adr] = rng.uniform(0, 1, 2)
        mujoco.mj_step(model, data)
    hill.check(data)
    assert not any(w.number for w in data.warning)


def test_conversion_errors_are_named(tmp_path, arm_path):
    with pytest.raises(ConversionError, match="has no MuJoCo muscles to convert"):
        conversion(hillmj.models.path("isometric"))
    joint = ARM.replace('<muscle name="flexor" tendon="flexor_t"', '<muscle name="flexor" joint="elbow"')
    path = tmp_path / "joint.xml"
    path.write_text(joint)
    with pytest.raises(ConversionError, match="muscle 'flexor' acts on a joint, not a tendon"):
        conversion(path)
    with pytest.raises(ConversionError, match="no such model file"):
        conversion(tmp_path / "missing.xml")
    garbage = tmp_path / "garbage.xml"
    garbage.write_bytes(b"\x00\xffnot xml")
    with pytest.raises(ConversionError, match="garbage.xml: not a model MuJoCo can read"):
        conversion(garbage)
    with pytest.raises(ConversionError, match="activation 'frog' is invalid"):
        conversion(arm_path, activation="frog")


def test_cli_writes_the_model_and_its_table_and_never_overwrites(tmp_path, arm_path, cli):
    out = tmp_path / "out" / "arm_hill.xml"
    code, cap = cli(["convert", str(arm_path), "--out", str(out), "--activation", "zajac"])
    assert code == 0, cap.err
    assert "converted 2 muscles (zajac activation, 0 rigid tendons)" in cap.out
    model = mujoco.MjModel.from_xml_path(str(out))  # loads from its own directory
    assert HillMuscles(model).muscle("flexor").activation_kind == "zajac"
    with open(out.with_name("arm_hill.muscles.csv"), newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert {r["actuator"] for r in rows} == {"flexor", "extensor"}
    assert all(r["source"] for r in rows)
    f_max = next(r for r in rows if r["actuator"] == "flexor" and r["parameter"] == "f_max")
    assert math.isclose(float(f_max["value"]), 600.0) and f_max["source"] == "force"
    before = out.read_text()
    code, cap = cli(["convert", str(arm_path), "--out", str(out)])
    assert code == 2 and "pass --force" in cap.err and out.read_text() == before
    code, cap = cli(["convert", str(hillmj.models.path("isometric")), "--out", str(tmp_path / "iso.xml")])
    assert code == 2 and "no MuJoCo muscles" in cap.err and not (tmp_path / "iso.xml").exists()
    code, cap = cli(["convert", str(arm_path), "--out", str(tmp_path / "arm.txt")])
    assert code == 2 and "expected a path ending in .xml" in cap.err


def test_the_muscles_instance_takes_another_name_where_the_model_has_one_of_its_name():
    """A source with a Hill muscle of its own on an instance named hillmj_muscles keeps it; the converted
    muscles get hillmj_muscles_hill, and each keeps its parameters."""
    spec = mujoco.MjSpec.from_string(
        ARM.replace("<worldbody>", '<extension><plugin plugin="hillmj.muscle"><instance name="hillmj_muscles">'
                    '<config key="f_max" value="77"/></instance></plugin></extension><worldbody>')
        .replace('<position name="hold" joint="elbow" kp="5"/>', '<plugin name="own" plugin="hillmj.muscle" '
                 'instance="hillmj_muscles" tendon="flexor_t" actdim="2" dyntype="user"/>')
    )  # fmt: skip
    result = conversion(spec)
    model = result.spec.compile()
    hill = HillMuscles(model)
    names = sorted(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_PLUGIN, i) for i in range(model.nplugin))
    assert names == ["hillmj_muscles", "hillmj_muscles_hill"]
    assert hill.muscle("own").ce.f_max == 77.0 and hill.muscle("own").name == "hillmj_muscles"
    assert hill.muscle("flexor").to_array().tolist() == result.muscles[0].muscle.to_array().tolist()
    assert hill.muscle("extensor").to_array().tolist() == result.muscles[1].muscle.to_array().tolist()


def test_import_mujoco_alone_loads_the_plugin_through_the_entry_point(tmp_path):
    script = (
        "import sys, mujoco\n"
        "m = mujoco.MjModel.from_xml_path(sys.argv[1])\n"
        "d = mujoco.MjData(m); mujoco.mj_step(m, d)\n"
        "print(m.nplugin, float(d.act[1]))\n"
    )
    proc = subprocess.run([sys.executable, "-c", script, str(hillmj.models.path("isometric"))],
                          capture_output=True, text=True, cwd=tmp_path, timeout=120, check=False)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    nplugin, l_ce = proc.stdout.split()
    assert int(nplugin) == 1 and float(l_ce) == pytest.approx(0.014572, rel=1e-4)


def test_the_docs_config_table_is_the_plugin_s():
    from hillmj.mujoco.plugin import config_keys

    text = (ROOT / "docs" / "mujoco.md").read_text()
    table = text.split("### Config keys", 1)[1].split("\n\n", 3)[2]
    rows = [line.split("|")[1:-1] for line in table.splitlines()[2:]]
    documented = {r[0].strip().strip("`"): r[3].strip() for r in rows}
    keys = config_keys()
    assert list(documented) == [k.key for k in keys]
    for k in keys:
        if k.default is not None:
            assert float(documented[k.key]) == k.default, k.key


def test_the_docs_opensim_recipe_feeds_convert(tmp_path, arm_path, cli):
    import importlib.util

    if importlib.util.find_spec("opensim") is None:
        pytest.skip("needs the optional extra hillmj[opensim]")
    text = (ROOT / "docs" / "mujoco.md").read_text()
    recipe = text.split("From an OpenSim model", 1)[1].split("```python\n", 1)[1].split("```", 1)[0]
    make_osim = (
        "import opensim\n"
        "model = opensim.Model()\n"
        "model.addForce(opensim.Millard2012EquilibriumMuscle('flexor', 750.0, 0.05, 0.24, 0.2))\n"
        "model.printToXML('arm26.osim')\n"
    )
    # a process of its own, as a user runs the recipe (opensim's libraries clash with casadi's
    # when both are loaded into one process)
    proc = subprocess.run([sys.executable, "-c", make_osim + recipe], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300, check=False)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    code, cap = cli(["convert", str(arm_path), "--out", str(tmp_path / "arm_hill.xml"),
                     "--params", str(tmp_path / "arm26_params.csv")])  # fmt: skip
    assert code == 0, cap.err
    flexor = HillMuscles(mujoco.MjModel.from_xml_path(str(tmp_path / "arm_hill.xml"))).muscle("flexor")
    assert flexor.ce.f_max == pytest.approx(750.0 * math.cos(0.2), rel=1e-12)
    assert flexor.ce.l_ce_opt == pytest.approx(0.05 * math.cos(0.2), rel=1e-12) and flexor.see.l_see0 == 0.24


def test_a_stated_springlength_is_the_tendon_slack_length_unless_it_is_just_the_current_length():
    spec = mujoco.MjSpec.from_string(ARM)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    data_len = float(data.ten_length[model.tendon("flexor_t").id])
    stated = ARM.replace('<spatial name="flexor_t">', '<spatial name="flexor_t" springlength="0.2">')
    conv = conversion(mujoco.MjSpec.from_string(stated))
    flexor = next(m for m in conv.muscles if m.actuator == "flexor")
    assert flexor.muscle.see.l_see0 == 0.2 and flexor.sources["l_see0"].startswith("the tendon's springlength")
    assert flexor.muscle.ce.l_ce_opt == pytest.approx((0.32 - 0.26) / (1.05 - 0.75), rel=1e-12)  # L0
    same = ARM.replace('<spatial name="flexor_t">', f'<spatial name="flexor_t" springlength="{data_len!r}">')
    conv = conversion(mujoco.MjSpec.from_string(same))
    flexor = next(m for m in conv.muscles if m.actuator == "flexor")
    assert any("equals the tendon's length at the reference pose" in w for w in flexor.warnings)
    assert not flexor.sources["l_see0"].startswith("the tendon's springlength")


def test_the_converted_hatze_activation_saturates_early_and_zajac_less():
    # docs/mujoco.md: q* = 0.98 at sigma = 0.5 (Hatze, mus01) against 0.80 (Zajac with MyoSuite's
    # time constants 0.01 / 0.04 s); MuJoCo's own activation equals sigma at steady state
    from hillmj import kernels as K

    native = {"range0": 0.75, "range1": 1.05, "force": 400.0, "lmin": 0.5, "lmax": 1.6, "vmax": 10.0,
              "fpmax": 1.3, "fvmax": 1.4, "lr0": 0.26, "lr1": 0.32, "tau_act": 0.01, "tau_deact": 0.04,
              "force_given": True}  # fmt: skip
    q = {}
    for kind in ("hatze", "zajac"):
        m = map_muscle("m", native, kind).muscle
        _, k, a = K.pack(m)
        q[kind] = K.steady_activation(0.5, m.ce.l_ce_opt, m.ce.l_ce_opt, k, a)[1]
    assert q["hatze"] == pytest.approx(0.979, abs=5e-4) and q["zajac"] == pytest.approx(0.801, abs=5e-4)


def test_the_written_model_is_the_converted_one_at_full_precision(tmp_path, arm_path):
    native = mujoco.MjModel.from_xml_path(str(arm_path))
    conv = conversion(arm_path)
    memory = conv.spec.compile()
    # the source's length ranges, the given one and the one MuJoCo computed for the extensor,
    # on actuators with the plugin's fixed gain and no bias
    np.testing.assert_array_equal(memory.actuator_lengthrange[1:3], native.actuator_lengthrange[1:3])
    assert native.actuator_lengthrange[1].tolist() == [0.26, 0.32]
    assert list(memory.actuator_gaintype[1:3]) == [mujoco.mjtGain.mjGAIN_FIXED] * 2
    assert list(memory.actuator_biastype[1:3]) == [mujoco.mjtBias.mjBIAS_NONE] * 2
    computed = float(native.actuator_lengthrange[2, 0])
    assert f"{computed:.6g}" != repr(computed)  # a number MuJoCo's writer would round
    out = tmp_path / "elsewhere" / "arm_hill.xml"
    out.parent.mkdir()
    text = conv.to_xml(out.parent)
    assert repr(computed) in text and 'class="hillmj_muscle"' in text
    # the writer's precision is MuJoCo's again afterwards
    assert f"{computed:.6g}" in conv.spec.to_xml() and repr(computed) not in conv.spec.to_xml()
    out.write_text(text)
    reloaded = mujoco.MjModel.from_xml_path(str(out))
    assert conv.differences(reloaded) == {}
    np.testing.assert_array_equal(reloaded.actuator_lengthrange, memory.actuator_lengthrange)


def test_the_cli_warns_where_the_written_file_is_not_the_conversion(tmp_path, arm_path, cli, monkeypatch):
    from hillmj.mujoco.converter import Conversion

    # MuJoCo's writer as it is: 6 significant digits, so the computed length range moves
    monkeypatch.setattr(Conversion, "to_xml", lambda self, directory=None: self.spec.to_xml())
    out = tmp_path / "arm_hill.xml"
    code, cap = cli(["convert", str(arm_path), "--out", str(out)])
    assert code == 0, cap.err
    warning = re.search(r"warning: .*arm_hill.xml compiles to another model than the conversion, in (.*): ", cap.out)
    assert warning and "actuator_lengthrange (by " in warning.group(1), cap.out
    monkeypatch.setattr(Conversion, "to_xml", lambda self, directory=None: "<mujoco><frog/></mujoco>")
    code, cap = cli(["convert", str(arm_path), "--out", str(out), "--force"])
    assert code == 0 and re.search(r"warning: .*arm_hill.xml does not load in MuJoCo \(.*frog", cap.out), cap.out


def test_the_cli_warns_for_the_muscles_whose_safe_timestep_the_model_exceeds(tmp_path, cli):
    # the arm at 20 ms under Euler: past the extensor's safe step (its 4 mm fibre on the forearm);
    # at its own 0.5 ms under RK4, past none
    slow = tmp_path / "arm_20ms.xml"
    slow.write_text(ARM.replace('timestep="5e-4" integrator="RK4"', 'timestep="0.02" integrator="Euler"'))
    code, cap = cli(["convert", str(slow), "--out", str(tmp_path / "slow_hill.xml"), "--tendon", "elastic"])
    assert code == 0, cap.err
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "slow_hill.xml"))
    checks = HillMuscles(model).safe_timesteps(mujoco.MjData(model))
    assert [c.muscle for c in checks if c.exceeded] == ["extensor"]
    for c in checks:
        line = re.search(rf"warning: muscle '{c.muscle}': its {c.mode} .* euler unstable beyond .* is "
                         rf"{0.02 / c.safe:.2f} times the safe step .*: expect chatter, or use a timestep of at "
                         rf"most (\S+) s", cap.out)  # fmt: skip
        assert bool(line) == c.exceeded, cap.out
        assert not line or float(line.group(1)) == float(f"{c.safe:.2g}")
    assert not any("chatter" in w for w in conversion(mujoco.MjSpec.from_string(ARM)).warnings)
