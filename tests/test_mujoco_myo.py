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
# tendon, muscles whose tendon is too stiff for the model's timestep)
MODELS = [
    ("elbow/myoelbow_1dof6muscles.xml", 6, 0, 0),
    ("elbow/myoelbow_1dof6muscles_1dofexo.xml", 6, 0, 0),
    ("elbow/myoelbow_1dof6muscles_1dofSoftexo_Ideal.xml", 6, 0, 0),
    ("elbow/myoelbow_1dof6muscles_1dofSoftexo_sim2.xml", 6, 0, 0),
    ("elbow/myoelbow_2dof6muscles.xml", 6, 0, 0),
    ("finger/myofinger_v0.xml", 5, 4, 5),
    ("osl/myolegs_osl.xml", 54, 0, 4),  # its tendons state their slack lengths (springlength)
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


@pytest.mark.parametrize("rel,n_muscles,n_fallback,n_stiff", MODELS, ids=[m[0].split("/")[1][:-4] for m in MODELS])
def test_a_converted_myosuite_model_runs_under_random_stimulation_with_resets(rel, n_muscles, n_fallback, n_stiff):
    conv = conversion(LEGACY / rel)
    assert len(conv.muscles) == n_muscles
    assert sum("imply a tendon" in w for w in conv.warnings) == n_fallback
    assert sum("oscillates at" in w for w in conv.warnings) == n_stiff
    model = conv.spec.compile()
    hill = HillMuscles(model)
    report = _episodes(model, hill, seed=0)
    assert report["nan"] == 0 and report["warnings"] == 0
    assert report["bad"] == [] and report["still"] == [], report
    # the CE no longer than its path but for what a step leaves: the finger chatters at its 2 ms
    # step (the warning above; test below), where a step's path motion is large
    assert report["too_long"] < (1.0 if n_stiff == n_muscles else 1e-3) and report["l_ce_min"] > 0.0


def test_the_stiff_tendon_warning_is_where_the_step_chatters():
    """The finger's kN muscles on mm tendons: the converter warns, and at the model's 2 ms the
    forces chatter (total variation 18-82x that of a 0.1 ms run); at 0.1 ms they do not."""
    conv = conversion(LEGACY / "finger/myofinger_v0.xml")
    assert sum("oscillates at" in w for w in conv.warnings) == 5
    variation = {}
    for timestep in (2e-3, 1e-4):
        model = conv.spec.compile()
        model.opt.timestep = timestep
        data = mujoco.MjData(model)
        hill = HillMuscles(model)
        f_max = np.array([hill.muscle(n).ce.f_max for n in hill.names])
        every = int(round(2e-3 / timestep))
        data.ctrl[:] = 0.5
        forces = []
        for k in range(int(round(0.5 / timestep))):
            mujoco.mj_step(model, data)
            if (k + 1) % every == 0:
                forces.append(-data.actuator_force[hill.actuator_ids] / f_max)
        variation[timestep] = np.abs(np.diff(np.array(forces), axis=0)).sum(axis=0)
    assert np.all(variation[2e-3] > 10 * variation[1e-4]), variation
    assert np.all(variation[1e-4] < 5.0)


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
