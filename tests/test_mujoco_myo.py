"""Real musculoskeletal models: MyoSuite's legacy models converted to Hill muscles and run under MuJoCo.

Needs the optional ``myo-sim`` models (``pip install hillmj[myo]``; in the dev extra).
"""

from pathlib import Path

import mujoco
import numpy as np
import pytest

from hillmj.mujoco import HillMuscles, conversion

myo_sim = pytest.importorskip("myo_sim")
LEGACY = Path(myo_sim.__file__).parent / "models" / "legacy"

# every standalone legacy model with muscles: (path, muscles, muscles whose native data imply no
# tendon, muscles the converter gives a rigid tendon at the model's timestep)
MODELS = [
    ("elbow/myoelbow_1dof6muscles.xml", 6, 0, 0),
    ("elbow/myoelbow_1dof6muscles_1dofexo.xml", 6, 0, 0),
    ("elbow/myoelbow_1dof6muscles_1dofSoftexo_Ideal.xml", 6, 0, 0),
    ("elbow/myoelbow_1dof6muscles_1dofSoftexo_sim2.xml", 6, 0, 0),
    ("elbow/myoelbow_2dof6muscles.xml", 6, 0, 0),
    ("finger/myofinger_v0.xml", 5, 4, 5),
    ("osl/myolegs_osl.xml", 54, 0, 0),  # its tendons state their slack lengths (springlength)
]


def _episodes(model, hill, seed, episodes=2, seconds=2.0, hold=0.1):
    """Random piecewise-constant σ per muscle, an environment-style mj_resetData before each episode."""
    data = mujoco.MjData(model)
    rng = np.random.default_rng(seed)
    steps, every = int(round(seconds / model.opt.timestep)), int(round(hold / model.opt.timestep))
    ce = np.array([a + 1 for a in hill.act_adr])
    report = {"nan": 0, "warnings": 0, "bad": [], "still": [], "too_long": 0, "slack": 0, "l_ce_min": np.inf}
    for _ in range(episodes):
        mujoco.mj_resetData(model, data)
        trace = np.empty((steps, len(ce)))
        for k in range(steps):
            if k % every == 0:
                data.ctrl[:] = rng.uniform(0.0, 1.0, model.nu)
            mujoco.mj_step(model, data)
            trace[k] = data.act[ce]
            # the CE stays no longer than the path, but for what one step of a shortening path leaves
            over = trace[k] - data.actuator_length[hill.actuator_ids]
            report["too_long"] = max(report["too_long"], float(np.max(over / data.actuator_length[hill.actuator_ids])))
        report["nan"] += int(not (np.isfinite(data.qpos).all() and np.isfinite(data.act).all()))
        report["warnings"] += int(sum(w.number for w in data.warning))
        report["l_ce_min"] = min(report["l_ce_min"], float(trace.min()))
        for j, name in enumerate(hill.names):
            st = hill.status(data, name)
            if not st.ok:
                report["bad"].append((name, st.reason, st.time))
            if np.ptp(trace[steps // 2 :, j]) == 0.0:
                report["still"].append(name)
            report["slack"] += st.slack
    return report


@pytest.mark.parametrize("rel,n_muscles,n_fallback,n_rigid", MODELS, ids=[m[0].split("/")[1][:-4] for m in MODELS])
def test_a_converted_myosuite_model_runs_under_random_stimulation_with_resets(rel, n_muscles, n_fallback, n_rigid):
    conv = conversion(LEGACY / rel)
    assert len(conv.muscles) == n_muscles
    assert sum("imply a tendon" in w for w in conv.warnings) == n_fallback
    assert sum(m.muscle.tendon == "rigid" for m in conv.muscles) == n_rigid
    assert sum("rigid tendon (auto: rigid" in w for w in conv.warnings) == n_rigid
    model = conv.spec.compile()
    hill = HillMuscles(model)
    report = _episodes(model, hill, seed=0)
    assert report["nan"] == 0 and report["warnings"] == 0
    assert report["bad"] == [] and report["still"] == [], report
    # the CE no longer than its path but for what a step leaves (a rigid tendon's CE is on the path)
    assert report["too_long"] < 1e-3 and report["l_ce_min"] > 0.0


def test_the_finger_at_its_own_step_varies_as_at_a_twentieth_of_it():
    """The finger's kN muscles on mm tendons at its 2 ms: elastic, the tendons chatter (the force varies
    tens of times as much as at 0.1 ms); with the rigid tendons and implicitfast the converter gives
    them, within 1.5 times (median) and 3 times (largest), finite, without MuJoCo warnings."""
    from hillmj.mujoco import compare_timesteps

    conv = conversion(LEGACY / "finger/myofinger_v0.xml")
    assert all(m.muscle.tendon == "rigid" for m in conv.muscles)
    assert any("the converted model uses implicitfast" in w for w in conv.model_warnings)
    model = conv.spec.compile()
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST and model.opt.timestep == 2e-3
    rigid = compare_timesteps(model, seconds=0.6)
    assert rigid.median_ratio <= 1.5 and rigid.worst_ratio <= 3.0, rigid.ratio
    assert rigid.finite and rigid.warnings == 0 and rigid.invalid == ()
    elastic = compare_timesteps(
        conversion(LEGACY / "finger/myofinger_v0.xml", tendon="elastic").spec.compile(), seconds=0.6
    )
    assert elastic.median_ratio > 10.0 and elastic.angle_difference > 5 * rigid.angle_difference


def test_compare_timesteps_sees_mujocos_own_finger_chatter_under_euler_and_not_under_implicitfast():
    """MuJoCo's own muscles on the finger at its 2 ms: their force-velocity damping on the light
    segments is beyond explicit Euler (the force varies tens of times more than at 0.1 ms) and
    within implicitfast's reach, which takes its derivative (1.2 at most over 1 s: docs/benchmarks.md)."""
    from hillmj.mujoco import compare_timesteps

    model = mujoco.MjModel.from_xml_path(str(LEGACY / "finger/myofinger_v0.xml"))
    euler = compare_timesteps(model, seconds=0.4)
    assert euler.names == tuple(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(model.nu))
    assert euler.timestep == 2e-3 and euler.fine_timestep == 1e-4 and euler.median_ratio > 10.0
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    implicit = compare_timesteps(model, seconds=0.4)
    assert implicit.worst_ratio < 1.5 and implicit.finite and implicit.warnings == 0
    assert implicit.angle_difference < euler.angle_difference
    # the same run twice is the same run
    same = compare_timesteps(model, seconds=0.2, factor=1)
    assert np.all(same.ratio == 1.0) and same.angle_difference == 0.0
    with pytest.raises(
        ValueError, match=r"hold = 0.003 s is invalid: expected a positive multiple of the timestep 0.002 s"
    ):
        compare_timesteps(model, hold=0.003)
    with pytest.raises(ValueError, match=r"factor = 0 is invalid: expected an integer >= 1"):
        compare_timesteps(model, factor=0)
