"""hillmj.warp: every world of a Batch against the C plugin stepped by C MuJoCo, on Warp's CPU device.

Needs the optional ``hillmj[warp]`` (in the dev extra). Warp compiles its kernels on first use into
~/.cache/warp; a cold cache costs most of this file's time (docs/warp.md gives the figures).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import mujoco
import numpy as np
import pytest

wp = pytest.importorskip("warp")
pytest.importorskip("mujoco_warp")
myo_sim = pytest.importorskip("myo_sim")

from hillmj.mujoco import AntagonistRig, HillMuscles, configure, conversion  # noqa: E402
from hillmj.warp import Batch  # noqa: E402
from hillmj.warp import kernels as K  # noqa: E402

wp.config.quiet = True
LEGACY = Path(myo_sim.__file__).parent / "models" / "legacy"
NWORLD = 3
SECONDS = 0.5
HOLD = 0.05  # s between the piecewise-constant random stimulations


def _stimulation(model: mujoco.MjModel, seed: int) -> np.ndarray:
    """(steps, nworld, nu) seeded random sigma, held for HOLD, one sequence per world."""
    steps = int(round(SECONDS / model.opt.timestep))
    every = int(round(HOLD / model.opt.timestep))
    held = np.random.default_rng(seed).uniform(0.0, 1.0, (steps // every + 1, NWORLD, model.nu))
    return np.repeat(held, every, axis=0)[:steps]


def _c_reference(model: mujoco.MjModel, u: np.ndarray, perturbation: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """qpos and actuator_force per step and world, from the C plugin in C MuJoCo; with a
    perturbation [m], every Hill muscle's l_CE moved by that much (seeded noise) after each step."""
    ce = HillMuscles(model).act_adr + 1 if perturbation else np.zeros(0, dtype=int)
    rng = np.random.default_rng(0)
    qpos = np.empty((len(u), NWORLD, model.nq))
    force = np.empty((len(u), NWORLD, model.nu))
    for w in range(NWORLD):
        data = mujoco.MjData(model)
        for s in range(len(u)):
            data.ctrl[:] = u[s, w]
            mujoco.mj_step(model, data)
            data.act[ce] += perturbation * rng.standard_normal(len(ce))
            qpos[s, w], force[s, w] = data.qpos, data.actuator_force
    return qpos, force


# Float32's reach. One step from C MuJoCo's state, the Batch's forces are within 3e-4 of the largest
# and its tendon lengths within 1e-7 m of C MuJoCo's (the engine's float32 path geometry:
# test_one_step_from_the_plugins_state_differs_by_float32s_rounding). Over 0.5 s the converted
# Hatze models amplify that: C MuJoCo itself, its l_CE states moved by 1e-7 m at every step, leaves
# its own run by as much (the elbow's forces by 1e-3 of the largest, the exo elbow's by 0.2). So a
# trajectory is held to issue 29's 1e-3 (rad; of the largest force) or, where C's own spread at that
# perturbation is larger, to SPREAD times that spread.
JOINT_TOL = 1e-3
FORCE_TOL = 1e-3
PERTURBATION = 1e-7  # m, on each Hill muscle's l_CE at every step of the C run
SPREAD = 3.0


def _deviation(batch_or_runs, qpos, force) -> tuple[float, float]:
    """The largest joint difference [rad] and force difference relative to the largest force of the
    world's run, over all steps, worlds and actuators, of runs (steps, worlds, n) from the reference."""
    q, f = batch_or_runs
    scale = np.abs(force).max(axis=(0, 2))  # per world
    return float(np.abs(q - qpos).max()), float((np.abs(f - force).max(axis=2) / scale).max())


def _batch_deviation(model: mujoco.MjModel, u: np.ndarray, qpos: np.ndarray, force: np.ndarray):
    """(joint, force) deviation of every world of a Batch from the C runs (qpos, force) under u."""
    batch = Batch(model, NWORLD, device="cpu")
    runs = (np.empty_like(qpos), np.empty_like(force))
    for s in range(len(u)):
        batch.ctrl = u[s]
        batch.step()
        runs[0][s], runs[1][s] = batch.qpos, batch.actuator_force
    if batch.hill is not None:
        assert (batch.status == K.ST_OK).all()
    return _deviation(runs, qpos, force)


def _assert_within_reach(model: mujoco.MjModel, seed: int = 0, engine: tuple[float, float] = (0.0, 0.0)) -> None:
    """Every world of a Batch against C MuJoCo under the same seeded stimulation (see FORCE_TOL);
    engine: the deviation the engine shows on the model with native muscles, where that is larger."""
    u = _stimulation(model, seed)
    qpos, force = _c_reference(model, u)
    dq, df = _batch_deviation(model, u, qpos, force)
    cq, cf = _deviation(_c_reference(model, u, PERTURBATION), qpos, force)
    assert dq <= max(JOINT_TOL, SPREAD * cq, engine[0]) and df <= max(FORCE_TOL, SPREAD * cf, engine[1]), (
        dq,
        df,
        cq,
        cf,
    )


@pytest.fixture(scope="module")
def elbow() -> mujoco.MjModel:
    return conversion(LEGACY / "elbow/myoelbow_1dof6muscles.xml").spec.compile()


def test_the_converted_elbow_agrees_with_the_plugin_in_every_world(elbow):
    """Six elastic Hill muscles, Hatze activation, Euler at 2 ms."""
    _assert_within_reach(elbow)


def test_the_converted_finger_with_rigid_tendons_agrees_with_the_plugin():
    """Five rigid tendons (actdim 3, the damping read by implicitfast through the affine gain)."""
    model = conversion(LEGACY / "finger/myofinger_v0.xml").spec.compile()
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert (model.actuator_actnum == 3).all()
    _assert_within_reach(model, seed=1)


def test_the_converted_elbow_with_zajac_activation_agrees_with_the_plugin():
    """The elbow's structure again (its engine kernels are loaded already), Zajac's dynamics."""
    model = conversion(LEGACY / "elbow/myoelbow_1dof6muscles.xml", activation="zajac").spec.compile()
    _assert_within_reach(model, seed=4)


def test_the_converted_elbow_with_hatzes_gamma_form_agrees_with_the_plugin():
    """Hatze's algebraic form (state gamma), written into the converted elbow's config."""
    conv = conversion(LEGACY / "elbow/myoelbow_1dof6muscles.xml")
    gamma = {
        m.actuator: dataclasses.replace(m.muscle, activation=dataclasses.replace(m.muscle.activation, form="gamma"))
        for m in conv.muscles
    }
    configure(conv.spec, gamma)
    model = conv.spec.compile()
    assert (HillMuscles(model).parameter_table()[1] == K.HATZE_GAMMA).all()
    _assert_within_reach(model, seed=6)


# the other converted models and the rigs: each model loads a set of engine kernels of its own
# (minutes on a cold cache), so these run with -m slow
SLOW_MODELS = [
    "elbow/myoelbow_2dof6muscles.xml",
    "elbow/myoelbow_1dof6muscles_1dofexo.xml",
]


@pytest.mark.slow
@pytest.mark.parametrize("rel", SLOW_MODELS, ids=[Path(r).stem for r in SLOW_MODELS])
def test_more_converted_models_agree_with_the_plugin(rel):
    _assert_within_reach(conversion(LEGACY / rel).spec.compile(), seed=5)


@pytest.mark.slow
def test_the_converted_osl_legs_agree_with_the_plugin_as_well_as_the_native_legs_with_mujoco():
    """MyoSuite's legs with the OSL prosthesis, 54 muscles: mujoco_warp itself leaves C MuJoCo on the
    native model by 7e-2 rad (its coupled knee joints), more than the Hill muscles add."""
    rel = LEGACY / "osl/myolegs_osl.xml"
    native = mujoco.MjModel.from_xml_path(str(rel))
    u = _stimulation(native, 5)
    engine = _batch_deviation(native, u, *_c_reference(native, u))
    assert engine[0] > 1e-2  # what makes this model a case of its own; if it fails, join SLOW_MODELS
    _assert_within_reach(conversion(rel).spec.compile(), seed=5, engine=engine)


@pytest.mark.slow
def test_the_antagonist_rig_with_zajac_activation_agrees_with_the_plugin():
    import hillmj

    rig = AntagonistRig(hillmj.load_muscle("piglet_soleus", activation="zajac"), integrator="euler")
    _assert_within_reach(rig.model, seed=2)


def test_one_step_from_the_plugins_state_differs_by_float32s_rounding(elbow):
    """From C MuJoCo's state at every step, one step of the Batch: the forces within 3e-4 of the
    largest and the tendon lengths within float32's rounding of them."""
    u = _stimulation(elbow, 3)[:100]
    batch = Batch(elbow, 1, device="cpu")
    data = mujoco.MjData(elbow)
    worst_force = worst_length = 0.0
    for s in range(len(u)):
        data.ctrl[:] = batch.ctrl = u[s, 0]
        if s:
            batch.qpos, batch.qvel, batch.act = data.qpos, data.qvel, data.act
        mujoco.mj_step(elbow, data)
        batch.step()
        worst_force = max(
            worst_force, np.abs(batch.actuator_force[0] - data.actuator_force).max() / np.abs(data.actuator_force).max()
        )
        worst_length = max(worst_length, np.abs(batch.actuator_length[0] - data.actuator_length).max())
    assert worst_force <= 3e-4 and worst_length <= 4e-7, (worst_force, worst_length)


def test_a_reset_world_takes_the_rest_start_again_and_the_others_run_on(elbow):
    batch = Batch(elbow, 2, device="cpu")
    batch.ctrl = np.full(elbow.nu, 0.7)
    batch.step(20)
    moved = batch.qpos.copy()
    batch.reset([])  # no world: nothing changes
    assert np.array_equal(batch.qpos, moved)
    batch.reset([0])
    assert np.array_equal(batch.act[0], np.zeros(elbow.na)) and np.array_equal(batch.ctrl[0], np.zeros(elbow.nu))
    assert np.array_equal(batch.qpos[1], moved[1]) and (batch.ctrl[1] == np.float32(0.7)).all()
    batch.ctrl = np.zeros(elbow.nu)
    batch.step()
    # the rest start: the passive isometric equilibrium at qpos0, as the plugin's
    data = mujoco.MjData(elbow)
    mujoco.mj_step(elbow, data)
    np.testing.assert_allclose(batch.actuator_force[0], data.actuator_force, rtol=1e-4, atol=1e-6)


def test_an_invalid_state_freezes_that_muscle_of_that_world_as_the_plugin_does(elbow):
    batch = Batch(elbow, 2, device="cpu")
    batch.step()
    act = batch.act
    act[1, 3] = -0.01  # muscle 1's l_CE
    batch.act = act
    batch.step()
    data = mujoco.MjData(elbow)
    mujoco.mj_step(elbow, data)
    data.act[3] = -0.01
    mujoco.mj_step(elbow, data)
    c_code = HillMuscles(elbow).status(data, HillMuscles(elbow).names[1]).code
    assert batch.status[1, 1] == c_code == K.ST_CE_LENGTH
    assert batch.actuator_force[1, 1] == 0.0 and np.isfinite(batch.qpos).all()
    assert (batch.status[0] == K.ST_OK).all() and (np.delete(batch.status[1], 1) == K.ST_OK).all()


def test_a_model_the_port_cannot_run_is_refused_with_the_reason(elbow):
    rk4 = mujoco.MjModel.from_xml_string("<mujoco/>")  # a size check first, no Hill muscle needed
    with pytest.raises(ValueError, match="nworld = 0"):
        Batch(rk4, 0, device="cpu")
    m = conversion(LEGACY / "elbow/myoelbow_1dof6muscles.xml")
    m.spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    with pytest.raises(ValueError, match="mjINT_RK4.*expected mjINT_EULER or mjINT_IMPLICITFAST"):
        Batch(m.spec.compile(), 2, device="cpu")
    batch = Batch(elbow, 2, device="cpu")
    with pytest.raises(ValueError, match=r"ctrl of shape \(5,\)"):
        batch.ctrl = np.zeros(5)
