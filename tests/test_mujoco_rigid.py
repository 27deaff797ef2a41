"""The rigid-tendon form in the plugin: its C force law, the config key, the damping state MuJoCo's
implicit integrators read, and a rigid muscle against the elastic one it replaces."""

import re
from dataclasses import replace

import mujoco
import numpy as np
import pytest
from test_mujoco_plugin import BASE, config_xml, model_of

import hillmj
import hillmj.mujoco
from hillmj import kernels as K
from hillmj.equilibrium import steady_activation
from hillmj.mujoco import HillMuscles, plugin_config
from hillmj.mujoco import plugin as P

# mus01 with a short tendon, l_SEE,0 = 0.1 l_CE,opt: where OpenSim would take a rigid one too
SHORT = hillmj.load_muscle("mus01", activation="haeufle").with_parameters(l_see0=0.0092)
RIGID = replace(SHORT, tendon="rigid")
# a rigid muscle's actuator: a third state for its damping (MJCF takes the affine gain "0 0 -1" through
# which MuJoCo reads it from a class, the spec API on the actuator: see _damping_gain)
RIGID_ACT = (
    '<plugin name="m" plugin="hillmj.muscle" tendon="t" actdim="3" dyntype="user" ctrllimited="true" '
    'ctrlrange="0 1">{config}</plugin>'
)


def _damping_gain(act) -> None:
    act.gaintype = mujoco.mjtGain.mjGAIN_AFFINE
    act.gainprm = [0.0, 0.0, -1.0] + [0.0] * 7


def slider(muscle, *, integrator="implicitfast", timestep=1e-4, mass=5.0, gravity=0.0, damping_state=True, sigma=None):
    """``BASE``'s slider with ``muscle`` on its tendon, the body ``mass`` kg at l_MTC = l_SEE(F_max) + l_CE,opt,
    pulled by ``gravity`` along the tendon (m/s², lengthening it); a rigid muscle with its damping state.
    ``sigma``: the stimulation of the rest start, and gravity then what holds the rigid muscle there."""
    act = RIGID_ACT if damping_state else RIGID_ACT.replace('actdim="3"', 'actdim="2"')
    cfg = plugin_config(muscle, initial_sigma=sigma)
    if sigma is not None:
        q = steady_activation(muscle, sigma, muscle.ce.l_ce_opt)[1]
        rest = hillmj.rigid_tendon_forces(
            replace(muscle, tendon="rigid"), muscle.l_see_loaded + muscle.ce.l_ce_opt, 0.0, q
        )
        gravity = float(rest.F_MTC) / mass
    spec = mujoco.MjSpec.from_string(BASE.format(instances="", actuators=act.format(config=config_xml(cfg))))
    if damping_state:
        _damping_gain(spec.actuators[0])
    spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
    spec.option.timestep = timestep
    spec.option.gravity = [gravity, 0.0, 0.0]
    body = spec.body("b")
    body.pos = [muscle.l_see_loaded + muscle.ce.l_ce_opt, 0.0, 0.0]
    body.geoms[0].mass = mass
    return spec.compile()


def test_the_c_rigid_force_law_is_the_kernels_and_its_slope_the_damping():
    p, _, _ = K.pack(RIGID, rigid=True)
    rng = np.random.default_rng(5)
    l_opt, l_see = RIGID.ce.l_ce_opt, RIGID.l_see_loaded
    n_clamped = 0
    for _ in range(3000):
        l_mtc = l_see + rng.uniform(0.4, 1.6) * l_opt
        v, q = rng.uniform(-3.0, 3.0) * l_opt, rng.uniform(0.005, 1.0)
        c = P.force_law_rigid(l_mtc, v, q, p)
        ref = np.array(K.rigid_force_law(l_mtc, v, q, l_see, p), dtype=float)
        np.testing.assert_array_equal(c[:8], ref)  # bit for bit, branch included
        n_clamped += c[5] == 0.0
        # dF_MTC/dv_MTC against central differences of the C law itself
        dv = 1e-6 * l_opt
        # (of F_CE: F_PEE, which does not depend on v, would drown the difference in rounding)
        fd = (P.force_law_rigid(l_mtc, v + dv, q, p)[5] - P.force_law_rigid(l_mtc, v - dv, q, p)[5]) / (2 * dv)
        if c[5] > 0.0 and abs(v) > 2 * dv and P.force_law_rigid(l_mtc, v - dv, q, p)[5] > 0.0:
            assert c[8] == pytest.approx(fd, rel=1e-5), (l_mtc, v, q)
        elif c[5] == 0.0:
            assert c[8] == 0.0
    assert n_clamped > 100  # the states reach past the unloaded shortening speed


@pytest.mark.parametrize(
    "cfg,actuator,expected",
    [
        ({"tendon": "stiff"}, None, r"config key 'tendon' = 'stiff' is invalid: expected 'elastic' or 'rigid'"),
        ({"tendon": "rigid", "eccentric": "false"}, None, r"config key 'tendon' = 'rigid' is invalid with eccentric = 'false'"),
        ({}, RIGID_ACT, r"actuator 'm' has actdim=\"3\", which is for a rigid tendon \(config key tendon = 'rigid'\)"),
        ({"tendon": "rigid"}, RIGID_ACT,
         r"has actdim=\"3\" \(a rigid tendon's damping in act\[2\]\) but not gaintype=\"affine\" gainprm=\"0 0 -1\""),
        ({"tendon": "rigid"}, RIGID_ACT.replace('actdim="3"', 'actdim="4"'), r"has actdim=\"4\", expected 2"),
    ],
    ids=["word", "model1", "elastic-3", "gain", "actdim4"],
)  # fmt: skip
def test_the_tendon_key_and_the_damping_state_are_checked_at_compile_time(cfg, actuator, expected):
    with pytest.raises(ValueError, match=expected):
        model_of(config_xml(cfg), actuators=None if actuator is None else actuator.format(config=config_xml(cfg)))


def test_a_rigid_muscle_reads_back_and_starts_at_rest_on_its_path():
    model = slider(RIGID, gravity=100.0)
    hill = HillMuscles(model, muscles={"m": RIGID})  # the model's config is the muscle's (tendon included)
    assert hill.muscle().tendon == "rigid" and P.instance_tendon(model, 0) == "rigid"
    data = mujoco.MjData(model)
    data.qpos[0] = 0.003  # a path 3 mm longer than the reference
    mujoco.mj_forward(model, data)
    st = hill.state(data)
    l_ce = st.l_mtc - RIGID.l_see_loaded
    assert st.l_ce == l_ce and data.act[1] == l_ce  # the rest start put act[1] on the path
    q0 = RIGID.activation.q0
    assert st.q == pytest.approx(q0, abs=1e-12)  # at rest: initial_sigma 0
    f = hill.forces(data)
    p, _, _ = K.pack(RIGID, rigid=True)
    c = P.force_law_rigid(st.l_mtc, st.v_mtc, st.q, p)
    assert -data.actuator_force[0] == c[0] == float(f.F_MTC)
    assert data.act[2] == c[8] > 0.0  # the damping state, written at the evaluation
    # act[1] follows the path as the body moves (within a step's difference of velocities)
    data.ctrl[0] = 1.0
    for _ in range(2000):
        mujoco.mj_step(model, data)
    st = hill.state(data)
    assert abs(data.act[1] - st.l_ce) < 1e-4 * abs(st.v_mtc) + 1e-12
    assert hill.status(data).ok and hill.status(data).evaluations == 2001 and st.q > 0.9
    # its equilibrium is its steady activation on the path
    hill.set_equilibrium(data, 0.3)
    l_ce = hill.state(data).l_mtc - RIGID.l_see_loaded  # at the pose set_equilibrium computed
    assert data.act[0] == steady_activation(RIGID, 0.3, l_ce)[0] and data.act[1] == l_ce


def test_implicit_integrators_take_the_rigid_muscle_s_damping_from_its_third_state():
    model = slider(RIGID, integrator="implicitfast", timestep=2e-3, mass=0.05, sigma=0.5)
    data = mujoco.MjData(model)
    data.ctrl[0] = 0.5
    data.qvel[0] = -0.01  # shortening
    mujoco.mj_step(model, data)
    # the slide's J = 1: MuJoCo's velocity derivative of the actuator force is -dF_MTC/dv_MTC
    assert data.qDeriv[0] == pytest.approx(-data.act[2], rel=1e-12) and data.act[2] > 0.0
    # the gain adds nothing to the force, which is the plugin's alone
    p, _, _ = K.pack(RIGID, rigid=True)
    mujoco.mj_forward(model, data)
    st = HillMuscles(model).state(data)
    assert -data.actuator_force[0] == P.force_law_rigid(st.l_mtc, st.v_mtc, st.q, p)[0]


def test_the_damping_state_keeps_a_light_load_smooth_at_a_large_step():
    """50 g held by a 1.4 kN muscle at rest at σ = 0.5, then σ 0.8 for 0.2 s: at 2 ms the muscle's
    force-velocity damping d on the load is h d/m = 1.4e3 at the rest state. Explicit (Euler) the load
    chatters; implicitfast with the damping state moves as a run at a twentieth of the step does."""

    def run(integrator, timestep, steps):
        model = slider(RIGID, integrator=integrator, timestep=timestep, mass=0.05, sigma=0.5)
        data = mujoco.MjData(model)
        x = np.empty(steps)
        for k in range(steps):
            data.ctrl[0] = 0.5 if k * timestep < 0.05 else 0.8
            mujoco.mj_step(model, data)
            x[k] = data.qpos[0]
        return x

    fine = run("implicitfast", 1e-4, 5000)[19::20]
    for integrator, limit in (("implicitfast", 1.2), ("euler", None)):
        coarse = run(integrator, 2e-3, 250)
        ratio = np.abs(np.diff(coarse)).sum() / np.abs(np.diff(fine)).sum()
        if limit is None:
            assert ratio > 10.0, ratio
        else:
            assert ratio < limit, ratio
            assert np.abs(coarse[-50:] - fine[-50:]).max() < 1e-3 * RIGID.ce.l_ce_opt


def test_at_a_fine_step_the_rigid_muscle_is_the_elastic_one_but_for_the_tendon_s_compliance():
    """The short-tendon muscle on a 5 kg slider under gravity and a slow stimulation, both forms at
    0.1 ms. At every sample of the elastic run the rigid form's force at the same MTC state parts from
    the elastic one by at most what the compliance explains: the CE lengths differ by the tendon's
    stretch l_SEE - l_SEE(F_max) and the CE velocities by its rate, so by the mean value theorem
    |ΔF| <= max|∂F/∂l_CE| |Δl_CE| + max|∂F/∂v_CE| |Δv_CE| (slopes of the rigid law along the way);
    and the rigid run's path stays within the tendon's stretch at F_max of the elastic run's."""
    runs = {}
    for muscle in (SHORT, RIGID):
        model = slider(muscle, integrator="implicitfast", damping_state=muscle.tendon == "rigid", gravity=100.0)
        hill = HillMuscles(model)
        data = mujoco.MjData(model)
        rows = []
        for k in range(10000):
            data.ctrl[0] = 0.5 + 0.4 * np.sin(2 * np.pi * k * 1e-4)
            mujoco.mj_step(model, data)
            if k % 50 == 49:
                st = hill.state(data)
                f = hill.forces(data)
                rows.append((st.l_mtc, st.v_mtc, st.q, st.l_ce, float(f.v_CE), -data.actuator_force[0]))
        runs[muscle.tendon] = np.array(rows)
    e, r = runs["elastic"], runs["rigid"]
    l_opt, l_see = RIGID.ce.l_ce_opt, RIGID.l_see_loaded
    l_r, v_r = e[:, 0] - l_see, e[:, 1]
    worst = 0.0
    for (l_mtc, v_mtc, q, l_e, v_e, f_e), lr, vr in zip(e, l_r, v_r):
        f_r = float(hillmj.rigid_tendon_forces(RIGID, l_mtc, v_mtc, q).F_MTC)
        path = np.linspace(0.0, 1.0, 41)
        ls, vs = lr + path * (l_e - lr), vr + path * (v_e - vr)
        dl, dv = 1e-6 * l_opt, 1e-6 * l_opt
        fl = (
            hillmj.rigid_tendon_forces(RIGID, ls + l_see + dl, vs, q).F_MTC
            - hillmj.rigid_tendon_forces(RIGID, ls + l_see - dl, vs, q).F_MTC
        )
        fv = (
            hillmj.rigid_tendon_forces(RIGID, ls + l_see, vs + dv, q).F_MTC
            - hillmj.rigid_tendon_forces(RIGID, ls + l_see, vs - dv, q).F_MTC
        )
        bound = np.abs(fl).max() / (2 * dl) * abs(l_e - lr) + np.abs(fv).max() / (2 * dv) * abs(v_e - vr)
        assert abs(f_r - f_e) <= 1.05 * bound + 1e-6 * RIGID.ce.f_max, (l_mtc, v_mtc, q, f_r, f_e, bound)
        worst = max(worst, abs(f_r - f_e) / RIGID.ce.f_max)
    assert worst > 1e-4  # the compliance shows
    assert np.abs(r[:, 0] - e[:, 0]).max() < l_see - RIGID.see.l_see0


# ------------------------------------------------------------------------------------------
# the converter's choice


@pytest.fixture()
def slow_arm(tmp_path):
    """test_mujoco_convert's two-muscle arm at 20 ms under Euler: the flexor (l_SEE,0 = 0.51 l_CE,opt)
    and the extensor (a 4 mm fibre on a 65 times longer tendon) are both beyond their safe steps."""
    from test_mujoco_convert import ARM

    path = tmp_path / "arm_20ms.xml"
    path.write_text(ARM.replace('timestep="5e-4" integrator="RK4"', 'timestep="0.02" integrator="Euler"'))
    return path


def _rows(csv_path):
    import csv

    with open(csv_path, newline="") as fh:
        return {r["actuator"]: r for r in csv.DictReader(fh) if r["parameter"] == "tendon"}


def test_convert_makes_a_short_tendon_beyond_the_step_rigid_and_says_why(slow_arm, tmp_path, cli):
    out = tmp_path / "arm_hill.xml"
    code, cap = cli(["convert", slow_arm, "--out", out])
    assert code == 0, cap.err
    assert "converted 2 muscles (hatze activation, 1 rigid tendons)" in cap.out
    rows = _rows(tmp_path / "arm_hill.muscles.csv")
    assert rows["flexor"]["value"] == "rigid" and rows["extensor"]["value"] == "elastic"
    assert re.search(r"auto: rigid: its safe step \S+ s \(tendon-mass oscillation\) with an elastic tendon is "
                     r"0\.\d\d times the model's timestep 0.02 s, below 1.11, and the tendon short, l_SEE,0 = 0.51 "
                     r"l_CE,opt: the rigid form leaves out its stretch up to F_max, 3.50% of l_CE,opt",
                     rows["flexor"]["source"]), rows["flexor"]["source"]  # fmt: skip
    assert "but the tendon is long, l_SEE,0 = 64.6 l_CE,opt" in rows["extensor"]["source"]
    assert "warning: muscle 'flexor': rigid tendon (auto: rigid" in cap.out
    assert "warning: muscle 'extensor': its tendon-mass oscillation" in cap.out  # the long one: the warning
    assert "the converted model uses implicitfast" in cap.out
    model = mujoco.MjModel.from_xml_path(str(out))
    hill = HillMuscles(model)
    assert hill.muscle("flexor").tendon == "rigid" and hill.muscle("extensor").tendon == "elastic"
    flexor = model.actuator("flexor").id
    assert model.actuator_actnum[flexor] == 3 and model.actuator_gaintype[flexor] == mujoco.mjtGain.mjGAIN_AFFINE
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST and model.opt.timestep == 0.02
    # the written table reads back as --params: the same choice, now given
    code, cap = cli(
        ["convert", slow_arm, "--out", tmp_path / "again.xml", "--params", tmp_path / "arm_hill.muscles.csv"]
    )
    assert code == 0, cap.err
    again = _rows(tmp_path / "again.muscles.csv")
    assert again["flexor"]["value"] == "rigid" and again["flexor"]["source"] == "--params arm_hill.muscles.csv"


def test_the_user_chooses_the_form_per_model_or_per_muscle(slow_arm, tmp_path, cli):
    code, cap = cli(["convert", slow_arm, "--out", tmp_path / "e.xml", "--tendon", "elastic"])
    assert code == 0, cap.err
    assert {r["value"] for r in _rows(tmp_path / "e.muscles.csv").values()} == {"elastic"}
    assert mujoco.MjModel.from_xml_path(str(tmp_path / "e.xml")).opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    code, cap = cli(["convert", slow_arm, "--out", tmp_path / "k.xml", "--integrator", "keep"])
    assert code == 0, cap.err
    assert "expect chatter; the implicitfast integrator integrates it implicitly" in cap.out
    assert mujoco.MjModel.from_xml_path(str(tmp_path / "k.xml")).opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    params = tmp_path / "p.json"
    params.write_text('{"flexor": {"tendon": "elastic"}, "extensor": {"tendon": "rigid"}}')
    code, cap = cli(["convert", slow_arm, "--out", tmp_path / "p.xml", "--params", params])
    assert code == 0, cap.err
    rows = _rows(tmp_path / "p.muscles.csv")
    assert rows["flexor"]["value"] == "elastic" and rows["extensor"]["value"] == "rigid"
    assert rows["extensor"]["source"] == "--params p.json"
    params.write_text('{"flexor": {"tendon": "stiff"}}')
    code, cap = cli(["convert", slow_arm, "--out", tmp_path / "q.xml", "--params", params])
    assert (
        code == 2 and "muscle 'flexor': override tendon = 'stiff' is invalid: expected 'elastic' or 'rigid'" in cap.err
    )
    with pytest.raises(
        hillmj.mujoco.ConversionError, match=r"tendon 'frog' is invalid: expected one of auto, elastic, rigid"
    ):
        hillmj.mujoco.conversion(slow_arm, tendon="frog")


@pytest.mark.parametrize("integrator", ["RK4", "implicitfast"])
def test_one_instance_of_elastic_and_rigid_muscles_steps_bit_identically_to_one_instance_each(integrator):
    """The tendon key per actuator like every key: one instance whose pairs mix the forms (elastic with
    rigid, rigid with rigid, elastic with elastic, one alone), the rigid ones with their damping state,
    steps to the last bit as one instance per muscle; the two-lane law takes only the elastic pairs."""
    from test_mujoco_plugin import _bank_control, _bank_of, _bank_trajectory, _per_actuator_muscles

    base = _per_actuator_muscles(False, exponents=(3.0, 1.5))  # mus01's kinds: a compiled variant
    forms = ["elastic", "rigid", "rigid", "rigid", "elastic", "elastic", "rigid"]
    muscles = [replace(m, tendon=t) for m, t in zip(base, forms)]
    runs = []
    for shared in (True, False):
        spec = mujoco.MjSpec.from_string(_bank_of(muscles, shared))
        spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
        for act, form in zip(spec.actuators, forms):
            if form == "rigid":
                act.actdim = 3
                _damping_gain(act)
        model = spec.compile()
        assert model.nplugin == (1 if shared else model.nu)
        hill = HillMuscles(model)
        assert [hill.muscle(n).tendon for n in hill.names] == forms
        assert [P.actuator_tendon(model, i) for i in range(model.nu)] == forms
        data = mujoco.MjData(model)
        traj = _bank_trajectory(model, data, _bank_control(model.nu)[:3000])
        runs.append((traj, [hill.status(data, n) for n in hill.names], hill.parameter_table()))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    assert [s.code for s in runs[0][1]] == [s.code for s in runs[1][1]] == [0] * len(forms)
    assert all(s.evaluations > 0 for s in runs[0][1])
    np.testing.assert_array_equal(runs[0][2][0], runs[1][2][0])
    # a rigid muscle's damping state is written (the elastic ones have none)
    rigid_adr = [int(a) + 2 for a, f in zip(hill.act_adr, forms) if f == "rigid"]
    assert np.all(runs[0][0][-1, 2 * len(forms) + np.array(rigid_adr)] >= 0.0)
    with pytest.raises(ValueError, match=r"its tendon form is not that of the instance's first actuator"):
        P.instance_tendon(mujoco.MjSpec.from_string(_bank_of(muscles[:1] + muscles[1:2], True)).compile(), 0)


def test_the_converter_writes_one_instance_for_elastic_and_rigid_muscles_with_the_rigid_ones_class():
    """A rigid muscle among elastic ones (a --params tendon row): the one converted instance gives the
    tendon form per actuator, the rigid muscle its class (affine gain 0 0 -1) and actdim 3."""
    from pathlib import Path

    from hillmj.mujoco import conversion

    myo_sim = pytest.importorskip("myo_sim")
    path = Path(myo_sim.__file__).parent / "models" / "legacy" / "elbow/myoelbow_2dof6muscles.xml"
    conv = conversion(path, overrides={"TRIlong": {"tendon": "rigid"}})
    model = conv.spec.compile()
    forms = ["rigid" if m.actuator == "TRIlong" else "elastic" for m in conv.muscles]
    assert model.nplugin == 1 and "rigid" in forms
    assert [P.actuator_tendon(model, model.actuator(m.actuator).id) for m in conv.muscles] == forms
    for m, form in zip(conv.muscles, forms):
        i = model.actuator(m.actuator).id
        assert model.actuator_actnum[i] == (3 if form == "rigid" else 2)
        assert (model.actuator_gaintype[i] == mujoco.mjtGain.mjGAIN_AFFINE) == (form == "rigid")
    hill = HillMuscles(model)
    assert [hill.muscle(m.actuator).tendon for m in conv.muscles] == forms
    data = mujoco.MjData(model)
    data.ctrl[:] = 0.5
    for _ in range(500):
        mujoco.mj_step(model, data)
    assert all(hill.status(data, n).ok for n in hill.names) and np.isfinite(data.act).all()
