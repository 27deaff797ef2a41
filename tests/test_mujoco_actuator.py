"""The Hill actuator inside MuJoCo: declarations, callbacks, dispatch, instability detection."""

import ctypes
import re
from pathlib import Path

import mujoco
import numpy as np
import pytest

import hillmj
import hillmj.models
from hillmj.mujoco import (
    HillDeclarationError,
    HillMuscles,
    HillStateError,
    IsometricRig,
    callbacks_installed,
    declarations,
    run,
)
from hillmj.mujoco import _callbacks as C

MODELS = sorted(Path(hillmj.models.__file__).parent.glob("*.xml"))

# a minimal valid Hill model: one muscle between a fixed site and a sliding body
BASE = """
<mujoco>
  <option timestep="1e-4" integrator="RK4"/>
  <custom>{texts}</custom>
  <worldbody>
    <site name="a"/>
    <body name="b" pos="0.0615 0 0">
      <joint name="x" type="slide" axis="1 0 0"/>
      <geom size="0.005" mass="0.5"/>
      <site name="s"/>
    </body>
  </worldbody>
  <tendon><spatial name="t"><site site="a"/><site site="s"/></spatial></tendon>
  <actuator>{actuators}</actuator>
</mujoco>
"""
HILL = '<general name="m" tendon="t" dyntype="user" gaintype="user" biastype="user" actdim="2" ctrllimited="true" ctrlrange="0 1"/>'
DECL = '<text name="hillmj:m" data="preset=piglet_soleus; activation=start"/>'


def model_of(texts=DECL, actuators=HILL):
    return mujoco.MjModel.from_xml_string(BASE.format(texts=texts, actuators=actuators))


@pytest.mark.parametrize("path", MODELS, ids=lambda p: p.stem)
def test_every_mjcf_compiles_and_steps_under_random_stimulation(path):
    """Each shipped rig, as the MJCF file stands, steps 1 s without warnings or NaN."""
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    hill = HillMuscles(model)
    rng = np.random.default_rng(7)
    n = int(round(1.0 / model.opt.timestep))
    switch = max(1, int(round(0.05 / model.opt.timestep)))
    with hill.activate():
        hill.set_equilibrium(data, sigma=0.0)
        for k in range(n):
            if k % switch == 0:
                for adr in hill.ctrl_adr:
                    data.ctrl[adr] = rng.uniform(0.0, 1.0)
            mujoco.mj_step(model, data)
        hill.check()
    assert np.all(data.warning.number == 0), [
        (mujoco.mjtWarning(i).name, c) for i, c in enumerate(data.warning.number) if c
    ]
    for arr in (data.qpos, data.qvel, data.act, data.actuator_force):
        assert np.all(np.isfinite(arr))
    # the muscles did something: an activity well above rest and a non-zero force
    assert max(hill.state(data, n).q for n in hill.names) > 0.05
    assert hill.counters()["evaluations"] >= n


def test_declarations_are_read_from_custom_text():
    model = model_of(texts='<text name="hillmj:m" data=" preset = piglet_soleus ; activation=ch7_zajac; f_max=35 "/>')
    decl = declarations(model)
    assert list(decl) == ["m"]
    d = decl["m"]
    assert (d.preset, d.activation, dict(d.parameters)) == ("piglet_soleus", "ch7_zajac", {"f_max": 35.0})
    muscle = HillMuscles(model).muscle("m")
    assert muscle.ce.f_max == 35.0 and muscle.activation_kind == "zajac"


@pytest.mark.parametrize(
    "actuator, texts, message",
    [
        (
            HILL.replace('dyntype="user"', 'dyntype="filter"').replace('actdim="2"', 'actdim="1"'),
            DECL,
            r"'m' .* dyntype=\"filter\"",
        ),
        (HILL.replace('gaintype="user"', 'gaintype="fixed"'), DECL, r"'m' .* gaintype=\"fixed\""),
        (HILL.replace('biastype="user"', 'biastype="none"'), DECL, r"'m' .* biastype=\"none\""),
        (HILL.replace('actdim="2"', 'actdim="1"'), DECL, r"'m' .* actdim=\"1\""),
        (HILL.replace('tendon="t"', 'joint="x"'), DECL, r"'m' .* acts on a joint instead of a tendon"),
        (HILL.replace('ctrlrange="0 1"', 'ctrlrange="0 2"'), DECL, r"'m' .* ctrlrange=\[0.0, 2.0\]"),
        (HILL.replace("/>", ' gear="2"/>'), DECL, r"'m' .* gear"),
        (HILL.replace("/>", ' actlimited="true" actrange="0 1"/>'), DECL, r"'m' .* actlimited"),
        (HILL, DECL.replace("piglet_soleus", "frog"), r"Hill muscle 'm': unknown muscle preset 'frog'"),
        (HILL, DECL.replace("start", "nonsense"), r"Hill muscle 'm': unknown activation 'nonsense'"),
        (HILL, DECL.replace("activation=start", "f_maximum=3"), r"Hill muscle 'm': unknown parameter name 'f_maximum'"),
        (HILL, DECL.replace("activation=start", "f_max=abc"), r"Hill muscle 'm': parameter f_max = 'abc'"),
        (HILL, DECL.replace("activation=start", "junk"), r"Hill muscle 'm': declaration item 'junk'"),
        (HILL, DECL.replace("activation=start", "f_max=-3"), r"Hill muscle 'm': ContractileElement.f_max = -3"),
        (HILL, DECL.replace("hillmj:m", "hillmj:soleus"), r"declares actuator 'soleus' .* no actuator of that name"),
    ],
)
def test_bad_declarations_name_the_actuator(actuator, texts, message):
    model = model_of(texts=texts, actuators=actuator)
    with pytest.raises(HillDeclarationError, match=message):
        HillMuscles(model)


def test_python_overrides_and_replacements_name_declared_muscles():
    model = model_of()
    with pytest.raises(HillDeclarationError, match="'flexor', which is not a declared Hill muscle"):
        HillMuscles(model, overrides={"flexor": {"f_max": 3.0}})
    with pytest.raises(HillDeclarationError, match="Hill muscle 'm': unknown parameter name 'nope'"):
        HillMuscles(model, overrides={"m": {"nope": 3.0}})
    zajac = hillmj.load_muscle("piglet_soleus", activation="ch7_zajac")
    hill = HillMuscles(model, muscles={"m": zajac}, overrides={"m": {"f_max": 40.0}})
    assert hill.muscle().activation == zajac.activation and hill.muscle().ce.f_max == 40.0


def test_a_model_without_declarations_is_rejected():
    with pytest.raises(HillDeclarationError, match="declares no Hill muscles"):
        HillMuscles(model_of(texts=""))


def _sentinel():
    proto = ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int)
    return proto(lambda m, d, i: 0.0)


@pytest.mark.parametrize("previous", ["none", "ctypes", "python"])
def test_callbacks_are_restored_after_exit_even_on_exceptions(previous):
    before = {"none": None, "ctypes": _sentinel(), "python": lambda m, d, i: 0.0}[previous]
    hill = HillMuscles(model_of())  # compile first: MuJoCo's compiler runs the callbacks
    for setter in (mujoco.set_mjcb_act_dyn, mujoco.set_mjcb_act_gain, mujoco.set_mjcb_act_bias):
        setter(before)
    try:
        with pytest.raises(ZeroDivisionError):
            with hill.activate():
                assert callbacks_installed()
                1 / 0
        assert not callbacks_installed()
        assert not hill.active
        for getter in (mujoco.get_mjcb_act_dyn, mujoco.get_mjcb_act_gain, mujoco.get_mjcb_act_bias):
            assert getter() is before
        # and the registry forgot the model
        assert not np.any(C._REGISTRY[1:, C.R_MODEL] == hill.model._address)
    finally:
        for setter in (mujoco.set_mjcb_act_dyn, mujoco.set_mjcb_act_gain, mujoco.set_mjcb_act_bias):
            setter(None)


def test_nested_activations_keep_callbacks_until_the_outermost_exit():
    a, b = HillMuscles(model_of()), HillMuscles(model_of())
    with a.activate():
        with b.activate():
            assert callbacks_installed()
        assert callbacks_installed() and a.active and not b.active
        with pytest.raises(RuntimeError, match="already active"):
            with a.activate():
                pass
    assert not callbacks_installed()
    assert mujoco.get_mjcb_act_dyn() is None


def _trajectory(model, data, hill, steps, sigma):
    out = []
    for k in range(steps):
        data.ctrl[hill.ctrl_adr] = sigma(k)
        mujoco.mj_step(model, data)
        out.append(np.concatenate([data.act, data.qpos, data.actuator_force]))
    return np.array(out)


def test_two_models_stepped_alternately_stay_independent_and_deterministic():
    """Dispatch per model: interleaving two different models changes neither trajectory."""
    m1 = model_of()
    zajac_decl = DECL.replace("activation=start", "activation=ch7_zajac; f_max=45")
    m2 = model_of(texts=zajac_decl)
    steps = 3000

    def sig1(k):
        return 1.0 if k >= 200 else 0.0

    def sig2(k):
        return 0.6 if 500 <= k < 2000 else 0.1

    def fresh(model):
        data = mujoco.MjData(model)
        hill = HillMuscles(model)
        return data, hill

    d1, h1 = fresh(m1)
    with h1.activate():
        h1.set_equilibrium(d1, 0.0)
        alone1 = _trajectory(m1, d1, h1, steps, sig1)
    d2, h2 = fresh(m2)
    with h2.activate():
        h2.set_equilibrium(d2, 0.1)
        alone2 = _trajectory(m2, d2, h2, steps, sig2)
    d1, h1 = fresh(m1)
    d2, h2 = fresh(m2)
    with h1.activate(), h2.activate():
        h1.set_equilibrium(d1, 0.0)
        h2.set_equilibrium(d2, 0.1)
        inter1, inter2 = [], []
        for k in range(steps):
            inter1.append(_trajectory(m1, d1, h1, 1, lambda _, k=k: sig1(k))[0])
            inter2.append(_trajectory(m2, d2, h2, 1, lambda _, k=k: sig2(k))[0])
    np.testing.assert_array_equal(np.array(inter1), alone1)
    np.testing.assert_array_equal(np.array(inter2), alone2)
    # the two muscles really differ (different parameters and stimulation)
    assert np.abs(alone1[-1] - alone2[-1]).max() > 1e-3


def test_unregistered_models_get_mujoco_defaults_and_are_counted():
    registered, other = model_of(), model_of()
    hill = HillMuscles(registered)
    d = mujoco.MjData(other)
    d.act[:] = [0.3, 0.012]
    d.ctrl[:] = 1.0
    before = C.unknown_model_calls()
    with pytest.warns(RuntimeWarning, match="model without registered Hill muscles"):
        with hill.activate():
            mujoco.mj_forward(other, d)
    # no callback work for a model that is not registered: gain 1 x act[last], no act_dot
    assert d.actuator_force[0] == pytest.approx(0.012)
    assert np.all(d.act_dot == 0.0)
    assert C.unknown_model_calls() > before


def test_force_along_the_tendon_is_minus_f_mtc():
    model = model_of()
    data = mujoco.MjData(model)
    hill = HillMuscles(model)
    with hill.activate():
        hill.set_state(data, "m", q=0.7, l_ce=0.013)
        data.ctrl[0] = 0.7
        data.qvel[0] = -0.01
        mujoco.mj_forward(model, data)
        f = hill.forces(data, "m")
        st = hill.state(data, "m")
    assert st.l_mtc == pytest.approx(0.0615) and st.v_mtc == pytest.approx(-0.01)
    assert data.actuator_force[0] == pytest.approx(-float(f.F_MTC), rel=1e-12)
    assert float(f.F_MTC) > 5.0
    # act_dot = (activation rate, v_CE) of the core kernels
    assert data.act_dot[1] == pytest.approx(float(f.v_CE), rel=1e-12)


def test_unstable_timestep_is_reported_with_muscle_name_and_time():
    rig = IsometricRig(hillmj.load_muscle("piglet_soleus"), timestep=0.02, integrator="euler")
    with pytest.raises(hillmj.SimulationError) as info:
        run(rig, hillmj.Isometric(), dt=0.02)
    msg = str(info.value)
    assert re.search(r"Hill muscle 'mtc' became invalid at t = 0\.1[0-9]* s", msg), msg
    assert "timestep 0.02 s" in msg
    cause = info.value.__cause__
    assert isinstance(cause, HillStateError) and cause.muscle == "mtc" and 0.1 <= cause.time <= 0.2
    # the muscle was frozen at its first invalid state instead of handing NaN to MuJoCo
    assert np.all(np.isfinite(rig.data.act)) and np.all(np.isfinite(rig.data.qacc))
    # and the truncated result ends before the failure
    assert info.value.result.t[-1] < cause.time + 1e-12


def test_invalid_state_in_raw_stepping_raises_on_check():
    model = model_of()
    data = mujoco.MjData(model)
    hill = HillMuscles(model)
    with hill.activate():
        hill.set_equilibrium(data, 0.0)
        data.act[1] = 0.07  # a CE longer than the MTC
        data.time = 0.25
        mujoco.mj_step(model, data)
        assert np.all(np.isfinite(data.act)) and data.actuator_force[0] == 0.0
        with pytest.raises(HillStateError, match=r"'m' became invalid at t = 0.25 s: the CE length left"):
            hill.check()
        hill.reset_status()
        hill.check()


def test_parameters_can_change_while_active():
    model = model_of()
    data = mujoco.MjData(model)
    hill = HillMuscles(model)
    with hill.activate():
        hill.set_state(data, "m", q=1.0 - 1e-9, l_ce=0.015)
        mujoco.mj_forward(model, data)
        f1 = -data.actuator_force[0]
        assert f1 == pytest.approx(float(hill.forces(data, "m").F_MTC), rel=1e-12)
        hill.set_muscle("m", hill.muscle().with_parameters(delta_f_see0=120.0))
        mujoco.mj_forward(model, data)
        f2 = -data.actuator_force[0]
        assert f2 == pytest.approx(float(hill.forces(data, "m").F_MTC), rel=1e-12)
    assert abs(f2 - f1) > 0.5


def test_many_muscles_with_their_own_parameters_each_match_the_reference():
    """Per-actuator dispatch: six clamped muscles of one model, each with other parameters."""
    setups = [
        (0.88, "preset=piglet_soleus; activation=start"),
        (0.94, "preset=piglet_soleus; activation=ch7_zajac"),
        (1.00, "preset=piglet_soleus; activation=model5b"),
        (1.03, "preset=piglet_soleus; activation=start; f_max=45; l_see0=0.046"),
        (1.06, "preset=piglet_soleus; activation=model1"),
        (1.00, "preset=mus01; activation=haeufle"),
    ]
    texts, sites, tendons, acts = [], [], [], []
    for k, (rel, decl) in enumerate(setups):
        name = f"m{k}"
        texts.append(f'<text name="hillmj:{name}" data="{decl}"/>')
        sites.append(f'<site name="o{k}" pos="0 {0.05 * k} 0"/>')
        tendons.append(f'<spatial name="t{k}"><site site="o{k}"/><site site="e{k}"/></spatial>')
        acts.append(HILL.replace('name="m"', f'name="{name}"').replace('tendon="t"', f'tendon="t{k}"'))
    xml = (
        '<mujoco><option timestep="1e-4" integrator="RK4"/>'
        f"<custom>{''.join(texts)}</custom><worldbody>{''.join(sites)}{{ends}}</worldbody>"
        f"<tendon>{''.join(tendons)}</tendon><actuator>{''.join(acts)}</actuator></mujoco>"
    )
    # the muscles' reference lengths, from a first compile of the declarations
    probe_ends = "".join(f'<site name="e{k}" pos="0.1 {0.05 * k} 0"/>' for k in range(len(setups)))
    probe = HillMuscles(mujoco.MjModel.from_xml_string(xml.replace("{ends}", probe_ends)))
    lengths = [rel * probe.muscle(f"m{k}").l_mtc_ref for k, (rel, _) in enumerate(setups)]
    ends = "".join(f'<site name="e{k}" pos="{l} {0.05 * k} 0"/>' for k, l in enumerate(lengths))
    model = mujoco.MjModel.from_xml_string(xml.replace("{ends}", ends))
    data = mujoco.MjData(model)
    hill = HillMuscles(model)
    forces = []
    with hill.activate():
        hill.set_equilibrium(data, 0.0)
        for n in range(1601):
            t = n * 1e-3
            data.ctrl[hill.ctrl_adr] = 1.0 if 0.1 <= t + 1e-9 < 1.1 else 0.0
            mujoco.mj_forward(model, data)
            forces.append(-data.actuator_force[hill.actuator_ids].copy())
            mujoco.mj_step(model, data, nstep=10)
        hill.check()
    forces = np.array(forces)
    for k, name in enumerate(hill.names):
        muscle = hill.muscle(name)
        ref = hillmj.simulate(muscle, hillmj.Isometric(l_mtc=lengths[k]))
        rms = np.sqrt(np.mean((forces[:, k] - ref.F_MTC) ** 2)) / muscle.ce.f_max
        assert rms < 1e-4, (name, rms)
    assert len({round(float(f), 3) for f in forces[1000]}) == len(setups)  # all different


def test_mujoco_warnings_fail_the_run_without_writing_a_log(tmp_path, monkeypatch):
    """An explicitly integrated stiff servo diverges; MuJoCo's own warning texts are captured."""
    from hillmj.mujoco import LeverRig

    monkeypatch.chdir(tmp_path)
    rig = LeverRig(hillmj.load_muscle("piglet_soleus"), integrator="rk4")
    with pytest.raises(hillmj.SimulationError, match="isotonic on the lever rig failed.*t = 1.1"):
        run(rig, hillmj.Isotonic(load=8.0))
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    assert mujoco.get_mju_user_warning() is None
