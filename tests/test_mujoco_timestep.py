"""The timestep check held against MuJoCo's integrators, not against itself.

A converted muscle on a slider whose mass the test sets is stepped by MuJoCo from a perturbed rest
state just inside and just beyond the stability limit the check predicts, under euler and rk4; and
MyoSuite's finger and elbow run at their own step and at the safe one under seeded random
stimulation, their force's total variation against a run at a twentieth of the step.
"""

import re
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from hillmj.equilibrium import find_equilibrium
from hillmj.forces import mtc_forces
from hillmj.mujoco import HillMuscles, conversion
from hillmj.mujoco.actuator import SAFETY, safe_timesteps

# the measurement docs/mujoco.md quotes: benchmarks/bench_safe_timestep.py re-computes its numbers
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from bench_safe_timestep import variation_ratio  # noqa: E402

# a muscle on a tendon from the world to a body on a slide joint along it: J = 1, so the tendon
# moves exactly the body's mass; nothing else acts on the body but gravity along the slide
SLIDER = """
<mujoco model="slider">
  <option timestep="{timestep}" integrator="{integrator}" gravity="0 0 0"/>
  <worldbody>
    <site name="origin"/>
    <body name="load" pos="0.3 0 0">
      <joint name="slide" type="slide" axis="1 0 0"/>
      <geom type="sphere" size="0.01" mass="{mass}" contype="0" conaffinity="0"/>
      <site name="insertion"/>
    </body>
  </worldbody>
  <tendon><spatial name="mtc"><site site="origin"/><site site="insertion"/></spatial></tendon>
  <actuator>
    <muscle name="m" tendon="mtc" force="{force}" lengthrange="0.27 0.33" ctrllimited="true" ctrlrange="0 1"/>
  </actuator>
</mujoco>
"""


def _slider(mass, force=1000.0, integrator="Euler", timestep=2e-3):
    text = SLIDER.format(mass=mass, force=force, integrator=integrator, timestep=timestep)
    conv = conversion(mujoco.MjSpec.from_string(text), tendon="elastic")  # the elastic tendon's check
    model = conv.spec.compile()
    return conv, model, HillMuscles(model)


def _perturbed_run(model, hill, timestep, steps, kick=1e-6):
    """|l_CE - l_CE*| over a run from the rest state at full stimulation with l_CE moved by
    ``kick`` l_CE*, and the MTC force: gravity along the slide carries the rest force, so the rest
    state is an equilibrium of the whole rig and only the integrator can move it far."""
    muscle = hill.muscle()
    rest = find_equilibrium(muscle, 0.3, 1.0)
    model.opt.timestep = timestep
    model.opt.gravity[:] = [rest.f_mtc / float(model.body_mass[1]), 0.0, 0.0]
    data = mujoco.MjData(model)
    data.ctrl[:] = 1.0
    hill.set_state(data, None, rest.q, rest.l_ce * (1.0 + kick))
    deviation, force = np.empty(steps), np.empty(steps)
    for k in range(steps):
        mujoco.mj_step(model, data)
        deviation[k] = abs(data.act[hill.act_adr[0] + 1] - rest.l_ce)
        force[k] = -data.actuator_force[hill.actuator_ids[0]]
    return deviation / (kick * rest.l_ce), force


def _chatter(model, hill, timestep, steps=300):
    """The total variation of the force of :func:`_perturbed_run` at ``timestep`` over that of the same
    run at a twentieth of it, sampled at the same instants."""
    _, coarse = _perturbed_run(model, hill, timestep, steps)
    _, fine = _perturbed_run(model, hill, timestep / 20, steps * 20)
    return np.abs(np.diff(coarse)).sum() / np.abs(np.diff(fine[::20])).sum()


def test_a_light_load_goes_unstable_under_euler_where_the_check_says():
    # 50 g on a 1 kN muscle: the SDE drags the mass along, an overdamped mode at 1.8e4 1/s
    conv, model, hill = _slider(mass=0.05)
    (check,) = hill.safe_timesteps(mujoco.MjData(model))
    assert check.inverse_mass == pytest.approx(1.0 / 0.05, rel=1e-6)  # J = 1: the body's mass
    assert check.mode == "tendon-mass oscillation" and check.sigma == 1.0 and check.integrator == "euler"
    assert check.safe == SAFETY * check.stable and check.exceeded
    assert check.factor == pytest.approx(2e-3 / check.safe)
    # MuJoCo's own Euler step: bounded just inside the limit, growing a hundredfold just beyond it
    inside, _ = _perturbed_run(model, hill, 0.95 * check.stable, 400)
    beyond, _ = _perturbed_run(model, hill, 1.05 * check.stable, 400)
    assert inside.max() < 1.01 and beyond[-20:].max() > 100.0
    # at 0.8 of the safe step the force varies as in a run at a twentieth of it; at 1.9 of it (0.95 of
    # the limit) it chatters, its total variation many times the fine run's
    assert _chatter(model, hill, 0.8 * check.safe) == pytest.approx(1.0, abs=0.01)
    assert _chatter(model, hill, 1.9 * check.safe) > 10.0
    # the converter's warning is the same check, in words
    (warning,) = conv.warnings
    assert re.search(r"muscle 'm': its tendon-mass oscillation \(linearised at full stimulation", warning), warning
    assert f"at most {check.safe:.2g} s" in warning and f"{check.factor:.2f} times the safe step" in warning


def test_an_oscillating_load_goes_unstable_under_semi_implicit_euler_where_the_check_says():
    # 20 kg on a 300 N muscle: an underdamped tendon-mass oscillation (damping ratio 0.24), where
    # MuJoCo's semi-implicit step and an explicit one part ways (an explicit one: unstable beyond 0.23 of it)
    conv, model, hill = _slider(mass=20.0, force=300.0, timestep=0.05)
    (check,) = hill.safe_timesteps(mujoco.MjData(model))
    assert check.mode == "tendon-mass oscillation" and check.exceeded
    inside, _ = _perturbed_run(model, hill, 0.95 * check.stable, 400)
    beyond, _ = _perturbed_run(model, hill, 1.05 * check.stable, 400)
    assert inside.max() < 1.01 and beyond[-20:].max() > 100.0
    # a weakly damped oscillation is resolved, not chattering, at the safe step: its variation within
    # 15 % of the fine run's at 0.8 of it, 3 times it at 1.9
    assert _chatter(model, hill, 0.8 * check.safe) < 1.15
    assert _chatter(model, hill, 1.9 * check.safe) > 2.5


def test_rk4_goes_unstable_where_its_stability_function_says():
    _, model, hill = _slider(mass=20.0, force=300.0, integrator="RK4")
    (check,) = hill.safe_timesteps(mujoco.MjData(model))
    assert check.integrator == "rk4" and check.mode == "tendon-mass oscillation"
    # RK4's stability interval reaches further than Euler's on the same muscle
    euler = hill.safe_timesteps(mujoco.MjData(model), "euler")[0]
    assert check.stable > 1.2 * euler.stable
    inside, _ = _perturbed_run(model, hill, 0.95 * check.stable, 400)
    beyond, _ = _perturbed_run(model, hill, 1.05 * check.stable, 400)
    assert inside.max() < 1.01 and beyond[-20:].max() > 100.0


def test_a_heavy_load_leaves_the_ce_relaxation_to_limit_the_step():
    _, model, hill = _slider(mass=1e6, force=300.0)
    (check,) = hill.safe_timesteps(mujoco.MjData(model))
    assert check.mode == "CE relaxation" and not check.exceeded
    # with the path held, the CE relaxes at λ = ∂v_CE/∂l_CE (concentric side, by finite differences
    # of the force law), and explicit Euler's limit is 2/|λ|
    muscle = hill.muscle()
    rest = find_equilibrium(muscle, 0.3, 1.0)
    d = 1e-7 * muscle.ce.l_ce_opt
    v = [float(mtc_forces(muscle, rest.l_ce + k * d, 0.3, 0.0, rest.q).v_CE) for k in (1, 2)]
    slope = (v[1] - v[0]) / d
    assert check.stable == pytest.approx(2.0 / abs(slope), rel=0.02)
    assert _chatter(model, hill, 0.8 * check.safe) == pytest.approx(1.0, abs=0.02)
    # beyond the limit the CE alternates about its rest length, half of the time on the eccentric side
    # of the force-velocity kink, whose larger damping holds the growth off a little longer: the
    # concentric side's limit is the conservative one
    beyond, _ = _perturbed_run(model, hill, 2.5 * check.safe, 200)
    assert beyond[-20:].max() > 1e3


# the tendon ends on a light "kneecap" whose slide joint an equality constraint ties to the load's
KNEECAP = """
<mujoco model="kneecap">
  <option timestep="2e-3" gravity="0 0 0"/>
  <worldbody>
    <site name="origin"/>
    <body name="load" pos="0.3 0 0">
      <joint name="slide" type="slide" axis="1 0 0"/>
      <geom type="sphere" size="0.01" mass="1" contype="0" conaffinity="0"/>
    </body>
    <body name="cap" pos="0.3 0 0">
      <joint name="cap" type="slide" axis="1 0 0"/>
      <geom type="sphere" size="0.005" mass="0.05" contype="0" conaffinity="0"/>
      <site name="insertion"/>
    </body>
  </worldbody>
  <equality><joint joint1="cap" joint2="slide"/></equality>
  <tendon><spatial name="mtc"><site site="origin"/><site site="insertion"/></spatial></tendon>
  <actuator>
    <muscle name="m" tendon="mtc" force="1000" lengthrange="0.27 0.33" ctrllimited="true" ctrlrange="0 1"/>
  </actuator>
</mujoco>
"""


def test_an_equality_constraint_lends_the_tendon_the_mass_it_ties_on():
    model = conversion(mujoco.MjSpec.from_string(KNEECAP), tendon="elastic").spec.compile()
    hill = HillMuscles(model)
    (check,) = hill.safe_timesteps(mujoco.MjData(model))
    # the cap's inverse inertia once MuJoCo's solver has imposed the constraint with its regularisation
    # R: 1/m_c - m_c^-2 / (1/m_c + 1/m_l + R), between the cap's alone (20 1/kg) and the pair's (0.95)
    data = mujoco.MjData(model)
    mujoco.mj_fwdPosition(model, data)
    r = float(data.efc_R[0])
    assert check.inverse_mass == pytest.approx(20.0 - 400.0 / (21.0 + r), rel=1e-6)
    assert 1.0 / 1.05 < check.inverse_mass < 20.0 / 2
    # MuJoCo settles just inside the limit and grows by half as much again beyond it: the constraint's
    # own spring stiffens it over the steps, so the instantaneous give makes the limit conservative
    rest = find_equilibrium(hill.muscle(), 0.3, 1.0)
    growth = {}
    for factor in (0.95, 1.5):
        model.opt.timestep = factor * check.stable
        model.opt.gravity[:] = [rest.f_mtc / 1.05, 0.0, 0.0]  # on load and cap, held by the muscle
        data = mujoco.MjData(model)
        data.ctrl[:] = 1.0
        hill.set_state(data, None, rest.q, rest.l_ce * (1.0 + 1e-6))
        deviation = []
        for _ in range(600):
            mujoco.mj_step(model, data)
            deviation.append(abs(data.act[hill.act_adr[0] + 1] - rest.l_ce))
        growth[factor] = max(deviation[-50:]) / max(deviation[:100])
    assert growth[0.95] < 0.5 and growth[1.5] > 5.0, growth


def test_the_check_reads_the_pose_and_leaves_the_data_alone():
    _, model, hill = _slider(mass=0.05)
    data = mujoco.MjData(model)
    data.qpos[0] = 0.01  # 1 cm longer path: the rest states move, the mass does not
    mujoco.mj_step(model, data)
    before = (data.qpos.copy(), data.act.copy(), data.plugin_state.copy(), data.actuator_force.copy())
    (check,) = hill.safe_timesteps(data)
    after = (data.qpos, data.act, data.plugin_state, data.actuator_force)
    assert all(np.array_equal(a, b) for a, b in zip(before, after))
    (direct,) = safe_timesteps({"m": hill.muscle()}, [0.3 + float(data.qpos[0])], [[1.0 / 0.05]], 2e-3)
    assert check.stable == pytest.approx(direct.stable, rel=1e-6)
    assert check.stable != pytest.approx(hill.safe_timesteps(mujoco.MjData(model))[0].stable, rel=1e-3)


def test_invalid_arguments_name_the_value():
    muscles = {"m": _slider(mass=0.05)[2].muscle()}
    with pytest.raises(ValueError, match=r"timestep = 0 is invalid: expected a positive time in s"):
        safe_timesteps(muscles, [0.3], [[20.0]], 0)
    with pytest.raises(ValueError, match=r"integrator 'leapfrog' is invalid: expected one of euler, implicit"):
        safe_timesteps(muscles, [0.3], [[20.0]], 1e-3, integrator="leapfrog")
    with pytest.raises(ValueError, match=r"inverse_mass = \[\[-1.0\]\] is invalid: expected J M\^-1 J\^T"):
        safe_timesteps(muscles, [0.3], [[-1.0]], 1e-3)
    with pytest.raises(ValueError, match=r"inverse_mass of shape \(2,\) are invalid for 1 muscles"):
        safe_timesteps(muscles, [0.3], [20.0, 1.0], 1e-3)
    with pytest.raises(ValueError, match=r"sigma = 2.0 is invalid"):
        safe_timesteps(muscles, [0.3], [[20.0]], 1e-3, sigmas=(2.0,))


# ------------------------------------------------------------------------------------------
# MyoSuite's models (myo-sim)


def _legacy() -> Path:
    myo_sim = pytest.importorskip("myo_sim")
    return Path(myo_sim.__file__).parent / "models" / "legacy"


def test_the_finger_is_flagged_and_its_safe_step_ends_the_chatter():
    conv = conversion(_legacy() / "finger/myofinger_v0.xml", tendon="elastic")  # auto makes them rigid
    model = conv.spec.compile()
    hill = HillMuscles(model)
    checks = hill.safe_timesteps(mujoco.MjData(model))
    assert all(c.exceeded and c.mode == "tendon-mass oscillation" and c.sigma == 1.0 for c in checks)
    assert sum("expect chatter" in w for w in conv.warnings) == 5
    safe = min(c.safe for c in checks)
    pair = [c for c in checks if c.safe == safe]
    assert [c.muscle for c in pair] == ["adabR", "adabL"] and pair[0].partners == ("adabL",)
    # either of the antagonists alone on the mass it moves would be stable further out: the pair
    # adds its stiffnesses on the one joint
    data = mujoco.MjData(model)
    mujoco.mj_fwdPosition(model, data)
    l_mtc = data.ten_length[hill.tendon_ids[hill.index("adabR")]]
    (alone,) = safe_timesteps({"adabR": hill.muscle("adabR")}, [l_mtc], [[pair[0].inverse_mass]], 2e-3)
    assert alone.stable > 1.5 * pair[0].stable
    at_model, at_safe = variation_ratio(model, 2e-3), variation_ratio(model, 0.8 * safe)
    assert np.all(at_model > 30.0) and np.median(at_safe) < 1.1 and np.all(at_safe < 2.2), (at_model, at_safe)
    # just past the pair's stability limit (2.1 safe steps, a step either alone takes stably) they chatter
    beyond = variation_ratio(model, 2.1 * safe)
    assert 2.1 * safe < alone.stable and np.all(beyond[1:3] > 20.0), beyond


@pytest.mark.parametrize("rel", ["elbow/myoelbow_1dof6muscles.xml", "elbow/myoelbow_2dof6muscles.xml"])
def test_the_elbow_is_not_flagged_and_runs_smooth_at_its_step(rel):
    conv = conversion(_legacy() / rel)
    model = conv.spec.compile()
    checks = HillMuscles(model).safe_timesteps(mujoco.MjData(model))
    assert not any("expect chatter" in w for w in conv.warnings)
    # compliant tendons on a heavy forearm: the triceps' CE relaxation limits it, at 2.7 times the step
    (tri,) = [c for c in checks if c.muscle == "TRIlat"]
    assert tri.mode == "CE relaxation" and tri.safe == min(c.safe for c in checks) > 2.5 * model.opt.timestep
    assert np.all(variation_ratio(model, model.opt.timestep) < 1.5)
