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

# every standalone legacy model with muscles: (path, muscles, muscles whose native data imply no tendon)
MODELS = [
    ("elbow/myoelbow_1dof6muscles.xml", 6, 0),
    ("elbow/myoelbow_2dof6muscles.xml", 6, 0),
    ("finger/myofinger_v0.xml", 5, 4),
    ("osl/myolegs_osl.xml", 54, 2),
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
            # the CE stays shorter than the path, but for one step's overshoot of a path that shortens
            over = trace[k] - data.actuator_length[hill.actuator_ids]
            report["too_long"] += int(np.sum(over > model.opt.timestep * np.abs(data.actuator_velocity[hill.actuator_ids]) + 1e-12))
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


@pytest.mark.parametrize("rel,n_muscles,n_fallback", MODELS, ids=[m[0].split("/")[1][:-4] for m in MODELS])
def test_a_converted_myosuite_model_runs_under_random_stimulation_with_resets(rel, n_muscles, n_fallback):
    conv = conversion(LEGACY / rel)
    assert len(conv.muscles) == n_muscles
    assert sum("imply a tendon" in w for w in conv.warnings) == n_fallback
    model = conv.spec.compile()
    hill = HillMuscles(model)
    report = _episodes(model, hill, seed=0)
    assert report["nan"] == 0 and report["warnings"] == 0
    assert report["bad"] == [] and report["still"] == [], report
    assert report["too_long"] == 0 and report["l_ce_min"] > 0.0


def test_the_finger_needs_the_linearly_implicit_ce_update_at_its_2_ms_step():
    conv = conversion(LEGACY / "finger/myofinger_v0.xml")
    for plugin in conv.spec.plugins:
        plugin.config = {**plugin.config, "implicit_ce": "false"}
    model = conv.spec.compile()
    assert model.opt.timestep == 0.002 and model.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    report = _episodes(model, HillMuscles(model), seed=0, episodes=1, seconds=0.5)
    assert report["bad"], "explicit Euler was expected to diverge on the finger's stiff CE-SEE mode"
