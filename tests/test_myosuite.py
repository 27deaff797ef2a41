"""MyoSuite's own environments with Hill muscles (hillmj.myosuite): same ctrl for the same action,
observations and rewards that read the activity q, the conditions, pickling, and the sweep."""

from __future__ import annotations

import copy
import json
import pickle
import warnings
from importlib import resources
from pathlib import Path

import mujoco
import numpy as np
import pytest

pytest.importorskip("myosuite")
gym = pytest.importorskip("gymnasium")

import hillmj.myosuite as hm  # noqa: E402
from hillmj.mujoco import ConversionError  # noqa: E402

ELBOW = "myoElbowPose1D6MRandom-v0"


@pytest.fixture(autouse=True)
def _quiet():
    # MyoSuite's observation space is unbounded float32 while Gymnasium's checker compares
    # float64 reset observations; its warning is the same for both muscle models
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        yield


def _episode(env, actions, seed=0):
    """ctrl, observations, rewards and info of an episode under the given actions."""
    obs, _ = env.reset(seed=seed)
    ctrls, observations, rewards, infos = [], [obs], [], []
    for a in actions:
        obs, reward, _, _, info = env.step(a)
        ctrls.append(np.array(env.unwrapped.data.ctrl))
        observations.append(obs)
        rewards.append(reward)
        infos.append(info)
    return np.array(ctrls), observations, np.array(rewards), infos


def _actions(env, n, seed=1):
    env.action_space.seed(seed)
    return [env.action_space.sample() for _ in range(n)]


def _q(env):
    """Each Hill muscle's activity as HillMuscles reads it, in actuator order."""
    u = env.unwrapped
    return np.array([u.hill_muscles.state(u.data, name).q for name in u.hill_muscles.names])


# PoseEnvV0 keeps the spec it compiled; the TaskConfig env (ModularTaskEnv) builds it again
@pytest.mark.parametrize(("env_id", "act_key"), [(ELBOW, "act"), ("myoElbowPoseTaskRandom-v0", "muscle_act")])
def test_elbow_same_ctrl_spaces_and_timestep_as_native(env_id, act_key):
    native, hill = gym.make(env_id), hm.make(env_id)
    assert hill.action_space == native.action_space
    assert hill.observation_space.shape == native.observation_space.shape == (9,)
    assert hill.unwrapped.model.opt.timestep == native.unwrapped.model.opt.timestep
    actions = _actions(native, 20)
    ctrl_native, _, _, _ = _episode(native, actions)
    ctrl_hill, obs, _, infos = _episode(hill, actions)
    # MyoSuite's sigmoid maps [-1, 1] into (0, 1): no ctrl clipped to 0, every one as natively
    np.testing.assert_array_equal(ctrl_hill, ctrl_native)
    assert ctrl_hill.min() > 0.0
    assert all(o.shape == (9,) for o in obs)
    np.testing.assert_allclose(infos[-1]["obs_dict"][act_key], _q(hill), rtol=1e-12)
    # the model is the converted one: six plugin muscles, two states each
    assert hill.unwrapped.model.na == 12 and len(hill.unwrapped.hill_muscles.names) == 6


def test_elbow_act_observation_and_reward_read_the_activity():
    hill = hm.make(ELBOW)
    actions = [np.full(6, 0.8, dtype=np.float32)] * 15
    _, obs, rewards, infos = _episode(hill, actions)
    q = _q(hill)
    assert 0.05 < q.min() and q.max() <= 1.0
    # obs: qpos (1), qvel (1), pose_err (1), act (6): MyoSuite appends act last
    np.testing.assert_allclose(obs[-1][-6:], q, rtol=1e-6)
    np.testing.assert_allclose(infos[-1]["obs_dict"]["act"], q, rtol=1e-12)
    # MyoSuite's act_reg is -|act| / na with na the native 6 activations
    assert infos[-1]["rwd_dict"]["act_reg"] == pytest.approx(-np.linalg.norm(q) / 6, rel=1e-12)
    rwd = infos[-1]["rwd_dict"]
    weights = hill.unwrapped.rwd_keys_wt
    assert rewards[-1] == pytest.approx(sum(w * rwd[k] for k, w in weights.items()), rel=1e-12)


# the hand's 39 muscles take 15-20 s to convert, the legs' 80 more: behind the marker
@pytest.mark.slow
@pytest.mark.parametrize(("env_id", "size", "steps"), [("myoHandPoseRandom-v0", 108, 5), ("myoLegWalk-v0", 403, 3)])
def test_observation_size_ctrl_and_activity_as_native(env_id, size, steps):
    native, hill = gym.make(env_id), hm.make(env_id)
    assert hill.observation_space.shape == native.observation_space.shape == (size,)
    actions = _actions(native, steps)
    ctrl_native, _, _, _ = _episode(native, actions)
    ctrl_hill, obs, _, infos = _episode(hill, actions)
    np.testing.assert_array_equal(ctrl_hill, ctrl_native)
    assert obs[-1].shape == native.observation_space.shape
    np.testing.assert_allclose(infos[-1]["obs_dict"]["act"], _q(hill), rtol=1e-12)
    # the integrator the conversion chose for its rigid tendons (the hand's: implicitfast) is kept
    assert hill.unwrapped.model.opt.integrator == hill.unwrapped.hill_conversion.spec.option.integrator


@pytest.mark.slow
def test_reafferentation_transfers_eip_to_epl_as_natively():
    env_id = "myoReafHandPoseFixed-v0"
    native, hill = gym.make(env_id), hm.make(env_id)
    actions = _actions(native, 5)
    ctrl_native, _, _, _ = _episode(native, actions)
    ctrl_hill, _, _, _ = _episode(hill, actions)
    np.testing.assert_array_equal(ctrl_hill, ctrl_native)
    model = hill.unwrapped.model
    sfx = hill.unwrapped._stage_actuator_suffix()  # "_r" on MyoSuite's recipe-built hands
    epl, eip = model.actuator("EPL" + sfx).id, model.actuator("EIP" + sfx).id
    assert np.all(ctrl_hill[:, eip] == 0.0)
    # EPL carries EIP's command: the sigmoid of EIP's action
    np.testing.assert_allclose(ctrl_hill[:, epl], 1 / (1 + np.exp(-5 * (np.array(actions)[:, eip] - 0.5))), rtol=1e-6)


def _force_ratio(make, condition_id, base_id, steps):
    action = np.ones(6, dtype=np.float32)
    forces = []
    for env_id in (condition_id, base_id):
        env = make(env_id)
        _episode(env, [action] * steps)
        forces.append(np.abs(env.unwrapped.data.actuator_force).sum())
    return forces[0] / forces[1]


def test_sarcopenia_halves_hill_forces_as_it_does_mujocos():
    native = _force_ratio(gym.make, "myoSarc" + ELBOW[3:], ELBOW, 50)
    hill = _force_ratio(hm.make, "myoSarc" + ELBOW[3:], ELBOW, 50)
    assert 0.5 < native < 0.6  # MuJoCo's: 0.56 after 1 s at full action
    assert hill == pytest.approx(native, abs=0.08)
    assert hill < 0.6
    env = hm.make("myoSarc" + ELBOW[3:])
    base = hm.make(ELBOW)
    f_sarc = [m.muscle.ce.f_max for m in env.unwrapped.hill_conversion.muscles]
    f_base = [m.muscle.ce.f_max for m in base.unwrapped.hill_conversion.muscles]
    np.testing.assert_allclose(np.array(f_sarc) / f_base, 0.5, rtol=1e-12)


@pytest.mark.slow
def test_sarcopenia_leaves_the_plugins_gains_of_rigid_hill_muscles_as_they_are():
    """MyoSuite scales gainprm[2] of every actuator; on a rigid Hill muscle that is the plugin's
    damping gain, which the plugin checks whenever an MjData is made (the object tasks make one
    at every reset)."""
    import mujoco

    env, base = hm.make("myoSarcHandPoseFixed-v0"), hm.make("myoHandPoseFixed-v0")
    model = env.unwrapped.model
    rigid = [m.actuator for m in env.unwrapped.hill_conversion.muscles if m.muscle.tendon == "rigid"]
    assert rigid  # the hand converts some short tendons as rigid
    # the gains as converted (halved forces may choose another tendon form for a muscle than the
    # healthy conversion, so the sarcopenic conversion is the reference)
    converted = env.unwrapped.hill_conversion.spec.compile()
    np.testing.assert_array_equal(model.actuator_gainprm, converted.actuator_gainprm)
    mujoco.MjData(model)  # the plugin's check of its config (FatalError if a gain was scaled)
    f_sarc = [m.muscle.ce.f_max for m in env.unwrapped.hill_conversion.muscles]
    f_base = [m.muscle.ce.f_max for m in base.unwrapped.hill_conversion.muscles]
    np.testing.assert_allclose(np.array(f_sarc) / f_base, 0.5, rtol=1e-12)


def test_sarcopenia_survives_pickling():
    env = pickle.loads(pickle.dumps(hm.make("myoSarc" + ELBOW[3:])))
    base = hm.make(ELBOW)
    f_sarc = [env.unwrapped.hill_muscles.muscle(n).ce.f_max for n in env.unwrapped.hill_muscles.names]
    f_base = [base.unwrapped.hill_muscles.muscle(n).ce.f_max for n in base.unwrapped.hill_muscles.names]
    np.testing.assert_allclose(np.array(f_sarc) / f_base, 0.5, rtol=1e-12)


def test_sarcopenia_twice_is_refused():
    env = hm.make("myoSarc" + ELBOW[3:])
    with pytest.raises(ValueError, match="already applied"):
        hm.HillSarcopeniaWrapper(env)


def test_fatigue_variant_is_refused_with_the_reason():
    with pytest.raises(ValueError, match=r"myoFatiElbowPose1D6MRandom-v0: not made with Hill muscles: .*0\.94x"):
        hm.make("myoFati" + ELBOW[3:])
    with pytest.raises(ValueError, match="saturating activation"):
        gym.make("HillMyo/myoFati" + ELBOW[3:])


def test_gym_make_route_is_make():
    a = gym.make("HillMyo/" + ELBOW, activation="zajac")
    b = hm.make(ELBOW, activation="zajac")
    actions = _actions(a, 10)
    ea, eb = _episode(a, actions), _episode(b, actions)
    np.testing.assert_array_equal(ea[0], eb[0])
    np.testing.assert_array_equal(ea[1][-1], eb[1][-1])
    assert a.unwrapped.hill_activation == "zajac"
    assert a.spec.max_episode_steps == gym.spec(ELBOW).max_episode_steps == 100


def test_pickle_and_deepcopy_rebuild_the_hill_env_like_the_native_one():
    env = hm.make(ELBOW)
    actions = _actions(env, 5)
    first = _episode(env, actions)
    native = gym.make(ELBOW)
    for clone, native_clone in ((pickle.loads(pickle.dumps(env)), pickle.loads(pickle.dumps(native))),
                                (copy.deepcopy(env), copy.deepcopy(native))):  # fmt: skip
        assert type(clone.unwrapped).__name__ == "HillPoseEnvV0"
        assert type(native_clone.unwrapped).__name__ == "PoseEnvV0"
        assert clone.unwrapped.model.na == 12
        again = _episode(clone, actions)
        np.testing.assert_array_equal(again[0], first[0])
        np.testing.assert_array_equal(again[1][-1], first[1][-1])


def test_errors_name_the_value():
    with pytest.raises(ValueError, match="activation = 'hill' is invalid: expected one of hatze, zajac"):
        hm.make(ELBOW, activation="hill")
    with pytest.raises(gym.error.Error, match="'myoNope-v0' is not a registered MyoSuite environment"):
        hm.make("myoNope-v0")
    with pytest.raises(ConversionError, match="motorFingerPoseFixed-v0: .*no MuJoCo muscles"):
        hm.make("motorFingerPoseFixed-v0")


def _makes_and_steps(make, env_id):
    env = make(env_id)
    try:
        env.reset(seed=0)
        for a in _actions(env, 3):
            obs, *_ = env.step(a)
        return env.observation_space.shape, obs.shape
    finally:
        env.close()


def _clones_like_native(env_id):
    """Whether the Hill env pickles and deep-copies as the native one does: each clone the same
    class with the converted model, resetting to the observation of the original (None where the
    native env does not pickle, so there is nothing to match)."""
    native = gym.make(env_id)
    try:
        pickle.loads(pickle.dumps(native)), copy.deepcopy(native)
    except Exception:
        return None
    finally:
        native.close()
    env = hm.make(env_id)
    first, _ = env.reset(seed=0)
    for clone in (pickle.loads(pickle.dumps(env)), copy.deepcopy(env)):
        assert type(clone.unwrapped) is type(env.unwrapped)
        assert clone.unwrapped.model.na == env.unwrapped.model.na
        again, _ = clone.reset(seed=0)
        np.testing.assert_array_equal(again, first)
        clone.close()
    env.close()
    return True


# pickling and copying rebuild the env from its constructor arguments: checked on the first
# id of each environment class this worker sweeps, not on all 226 (each rebuild costs a make)
_CLONED_CLASSES: set[str] = set()


@pytest.mark.slow
@pytest.mark.parametrize("env_id", hm.myosuite_ids())
def test_sweep_every_id_that_runs_natively_runs_with_hill_muscles(env_id):
    try:
        native = _makes_and_steps(gym.make, env_id)
    except Exception as exc:  # an id that does not run natively here is not ours to run
        pytest.skip(f"does not make and step natively: {type(exc).__name__}: {exc}")
    try:
        hill = _makes_and_steps(hm.make, env_id)
    except ValueError as exc:  # a ConversionError is one
        refused = "not made with Hill muscles" in str(exc)
        if refused or (isinstance(exc, ConversionError) and "no MuJoCo muscles" in str(exc)):
            pytest.skip(str(exc))
        raise
    assert hill == native
    entry_point = gym.spec(env_id).entry_point
    if entry_point not in _CLONED_CLASSES:
        _CLONED_CLASSES.add(entry_point)
        _clones_like_native(env_id)


def test_the_models_timestep_is_kept_and_the_conversion_warns_where_it_is_too_large():
    env_id = "myoFingerPoseRandom-v0"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        hill = hm.make(env_id)
    assert hill.unwrapped.model.opt.timestep == gym.make(env_id).unwrapped.model.opt.timestep == 0.002
    said = [str(w.message) for w in caught if "timestep is too large" in str(w.message)]
    assert len(said) == 1 and "for 5 of its 5 Hill muscles" in said[0]
    flagged = [w for w in hill.unwrapped.hill_conversion.warnings if "timestep" in w]
    assert len(flagged) == 5  # all five finger muscles (docs/mujoco.md: safe below 0.28 ms)


def test_why_fatigue_is_refused_the_same_ctrl_costs_hill_muscles_less_force():
    """The numbers of the refusal: MyoSuite's fatigue stage run on the Hill env's ctrl by hand."""
    from myosuite.core.muscle_conditions import CumulativeFatigue
    from myosuite.envs import muscle_stages

    action = [np.ones(6, dtype=np.float32)] * 100  # 2 s at full action

    def force(env, fatigue_model):
        host = env.unwrapped
        if fatigue_model is not None:
            fatigue = CumulativeFatigue(fatigue_model, host.frame_skip)
            # a fresh vector per reset: MyoSuite's model keeps it as its state and updates it in place
            apply, reset = muscle_stages.fatigue_stage(fatigue, lambda: (np.full(6, 0.6), False))
            host.add_ctrl_stage("fatigue", apply, reset)
        ctrl, *_ = _episode(env, action)
        return np.abs(host.data.actuator_force).sum(), ctrl

    ratios, ctrls = {}, {}
    for kind, make in (("native", gym.make), ("hill", hm.make)):
        healthy, _ = force(make(ELBOW), None)
        env = make(ELBOW)
        # the fatigue model reads the native muscles' time constants, as MyoSuite's wrapper does
        native_model = getattr(env.unwrapped, "_hill_native", env.unwrapped.model)
        tired, ctrls[kind] = force(env, native_model)
        ratios[kind] = tired / healthy
    np.testing.assert_array_equal(ctrls["hill"], ctrls["native"])
    assert ratios["native"] == pytest.approx(0.49, abs=0.02)
    assert ratios["hill"] == pytest.approx(0.94, abs=0.02)


def test_an_env_that_counts_muscles_by_activation_states_is_refused():
    with pytest.raises(ValueError, match="myoChallengeOslRunFixed-v0: not made with Hill muscles: .*model.na"):
        hm.make("myoChallengeOslRunFixed-v0")
    assert all(i.startswith(("myo", "motor")) for i in hm.myosuite_ids())


def test_taskconfig_act_reg_term_reads_the_activity():
    """MyoSuite's act_reg term is -mean(act**2) over accessor.muscle_act(): the activity, unscaled."""
    hill = hm.make("myoElbowPoseTaskRandom-v0")
    _, _, _, infos = _episode(hill, [np.full(6, 0.7, dtype=np.float32)] * 5)
    q = _q(hill)
    assert infos[-1]["rwd_dict"]["act_reg/act_reg"] == pytest.approx(-np.mean(q**2), rel=1e-12)
    assert -np.mean(q**2) < -0.5  # the plugin states (u and l_CE in m, two per muscle) average to about half


# -- the shipped PPO baseline (scripts/train_myosuite.py) ----------------------------------------

POLICIES = resources.files("hillmj") / "data" / "policies"


def _shipped_records():
    from hillmj.rl import MYOSUITE_ELBOW_POLICIES

    records = {}
    for name in MYOSUITE_ELBOW_POLICIES:
        path = POLICIES / f"ppo_myosuite_elbow_{name}.json"
        if path.is_file():
            records[name] = json.loads(path.read_text(encoding="utf-8"))
    return records


def test_the_shipped_elbow_table_is_what_the_policies_json_say_and_docs_show_it():
    from hillmj.rl import MYOSUITE_ELBOW_POLICIES, myosuite_table

    records = _shipped_records()
    assert set(records) == set(MYOSUITE_ELBOW_POLICIES)  # every one shipped
    table = (POLICIES / "myosuite_elbow_pose.md").read_text(encoding="utf-8")
    assert table == myosuite_table(records)
    docs = (Path(__file__).parents[1] / "docs" / "environments.md").read_text(encoding="utf-8")
    begin = "<!-- results: hillmj/data/policies/myosuite_elbow_pose.md -->\n"
    assert docs.split(begin, 1)[1].split("<!-- /results -->", 1)[0] == table
    # the same budget and seeds for both muscle models
    for name, r in records.items():
        if name.startswith("ppo_myosuite_elbow_hill_"):
            twin = records[name.replace("_hill_", "_native_")]
            for key in ("total_timesteps", "seed"):
                assert r["config"][key] == twin["config"][key], (name, key)


@pytest.mark.parametrize("name", ["hill_s0", "native_s0"])
def test_a_shipped_elbow_policy_holds_the_pose_far_more_than_random_actions(name):
    """The shipped scores (recomputed by tests/test_rl.py, as for every bundled policy) against
    random actions on the same held-out episodes."""
    from hillmj.rl import evaluate_myosuite

    record = _shipped_records()[name]
    env_id = record["config"]["env_id"]
    assert env_id == ("HillMyo/" if name.startswith("hill") else "") + ELBOW
    first, last = record["held_out"]["seeds"]
    rng = np.random.default_rng(0)
    random = evaluate_myosuite(lambda obs: rng.uniform(-1, 1, 6), env_id, n_episodes=last - first + 1, seed=first)
    assert record["held_out"]["solved_fraction"] > random.solved_fraction + 0.2, random.scores()


def test_hillmj_rl_evaluate_refuses_options_on_a_myosuite_policy(cli, tmp_path):
    pytest.importorskip("stable_baselines3")
    code, captured = cli(["rl", "evaluate", "--policy", "bundled:ppo_myosuite_elbow_native_s0", "--env-kw",
                          "frame_skip=5", "--out", tmp_path / "kw"])  # fmt: skip
    assert code != 0 and "frame_skip" in captured.err and "registered task" in captured.err


def test_the_conversion_s_integrator_is_kept_unless_the_environment_set_its_own():
    from hillmj.myosuite import _copy_edits

    spec = mujoco.MjSpec.from_string("<mujoco><worldbody><body><joint/><geom size='0.1'/></body></worldbody></mujoco>")
    native = spec.compile()
    hill = spec.compile()
    hill.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST  # what the converter chose
    native.opt.timestep = 0.004  # an environment's edit after compiling
    _copy_edits(native, hill, spec)
    assert hill.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST and hill.opt.timestep == 0.004
    native.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4  # the environment's own choice wins
    _copy_edits(native, hill, spec)
    assert hill.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
