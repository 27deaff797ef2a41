"""HillMyoElbow-v0: the six-muscle elbow of MyoSuite with Hill (or native) muscles as a Gymnasium task."""

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

import hillmj  # noqa: F401  (registers the environments)
from hillmj.mujoco import HillMuscles
from hillmj.mujoco import plugin as P

pytest.importorskip("myo_sim")
ENV_ID = "HillMyoElbow-v0"


@pytest.mark.parametrize("muscles", ["hill", "native"])
def test_gymnasium_and_sb3_check_env(muscles):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(ENV_ID, muscles=muscles).unwrapped
    gym_check_env(env, skip_render_check=True)
    with pytest.warns(UserWarning, match="symmetric and normalized Box action space"):
        sb3_check_env(env)  # σ lives in [0, 1], as in every hillmj environment


def test_time_limit_and_seeded_episodes():
    env = gym.make(ENV_ID)
    assert env.spec.max_episode_steps == 100 == env.unwrapped.n_steps
    runs = []
    for _ in range(2):
        obs, info = env.reset(seed=3)
        rng = np.random.default_rng(0)
        trace, steps, truncated = [obs], 0, False
        while not truncated:
            obs, reward, terminated, truncated, step_info = env.step(rng.uniform(0, 1, 6).astype(np.float32))
            assert not terminated
            total = step_info["reward_tracking"] + step_info["reward_effort"] + step_info["reward_smoothness"]
            assert reward == pytest.approx(total, rel=1e-12, abs=1e-15)
            trace.append(obs)
            steps += 1
        runs.append(np.array(trace))
        assert steps == 100
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.array_equal(env.reset(seed=4)[0], runs[0][0])


def test_an_episode_starts_at_rest_on_the_target():
    env = gym.make(ENV_ID).unwrapped
    obs, info = env.reset(seed=5)
    assert env.angle() == info["target"][0] == pytest.approx(obs[0], rel=1e-7) and obs[1] == 0.0
    hill = HillMuscles(env.model)
    for name in hill.names:
        st = hill.status(env.data, name)
        assert st.ok and st.rest_starts == 1
    # the observed activities are the plugin's, read from the activation states
    m = hill.muscle(hill.names[0])
    p, kind, a = P.actuator_config(env.model, int(hill.actuator_ids[0]))[:3]
    u = env.data.act[hill.act_adr[0]]
    assert env.activities()[env.muscle_names.index(hill.names[0])] == pytest.approx(
        P.activity(u, env.data.act[hill.act_adr[0] + 1], m.ce.l_ce_opt, kind, a), rel=1e-12
    )
    # waypoints in the target range, reached smoothly
    target = info["target"]
    assert target.min() >= 0.3 and target.max() <= 2.0 and np.abs(np.diff(target)).max() < 0.2


@pytest.mark.parametrize("muscles", ["hill", "native"])
def test_flexors_flex_and_extensors_extend(muscles):
    env = gym.make(ENV_ID, muscles=muscles).unwrapped
    for drive, sign in ((~env.extensors, +1.0), (env.extensors, -1.0)):
        env.reset(seed=0)
        mujoco.mj_resetData(env.model, env.data)  # at rest at 1.1 rad: the plugin's rest start there
        env.data.qpos[env._qadr] = 1.1
        mujoco.mj_forward(env.model, env.data)
        start = env.angle()
        _, _, _, _, info = env.step(drive.astype(np.float32))
        assert np.all(info["force"][drive] > 0.05 * env.f_max[drive])  # mid-range, the stimulated muscles pull
        for _ in range(9):
            env.step(drive.astype(np.float32))
        assert sign * (env.angle() - start) > 0.3, (muscles, sign, env.angle() - start)


def test_bad_arguments_are_named_errors():
    for kwargs, match in [
        ({"muscles": "spring"}, "muscles = 'spring' is invalid"),
        ({"control_dt": 0.005}, "expected a multiple of the model's timestep 0.002 s"),
        ({"target_range": (0.0, 3.0)}, r"target_range = \(0.0, 3.0\) is invalid"),
        ({"duration": -1}, "duration = -1 is invalid"),
        ({"w_effort": -1}, "w_effort = -1 is invalid"),
    ]:
        with pytest.raises(ValueError, match=match):
            gym.make(ENV_ID, **kwargs)
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match="expected stimulations in"):
        env.step(np.full(6, 1.5, np.float32))


def test_rendering_shows_the_arm():
    env = gym.make(ENV_ID, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (480, 640, 3) and frame.std() > 10.0
    env.close()


def test_a_longer_episode_cut_by_the_registered_time_limit_is_reported():
    env = gym.make(ENV_ID, duration=3.0)  # 150 steps, the registered TimeLimit 100
    env.reset(seed=0)
    truncated, steps = False, 0
    while not truncated:
        _, _, _, truncated, _ = env.step(np.zeros(6, np.float32))
        steps += 1
    assert steps == 100
    with pytest.warns(UserWarning, match="after 100 of its 150 steps.*max_episode_steps=150"):
        env.reset(seed=1)
    env = gym.make(ENV_ID, duration=3.0, max_episode_steps=150)
    env.reset(seed=0)
    for _ in range(149):
        assert not env.step(np.zeros(6, np.float32))[3]
    assert env.step(np.zeros(6, np.float32))[3]


@pytest.mark.parametrize("muscles,name", [("hill", "ppo_myoelbow"), ("native", "ppo_myoelbow_native")])
def test_the_shipped_policies_beat_zero_and_random_stimulation_on_held_out_targets(muscles, name):
    pytest.importorskip("stable_baselines3")
    from hillmj.rl import bundled_policy

    policy = bundled_policy(name)
    env = gym.make(ENV_ID, muscles=muscles).unwrapped
    rng = np.random.default_rng(0)
    controllers = {
        "ppo": lambda obs: policy.predict(obs, deterministic=True)[0],
        "zero": lambda obs: np.zeros(6),
        "random": lambda obs: rng.uniform(0, 1, 6),
    }
    rmse = {}
    for who, act in controllers.items():
        errors = []
        for seed in (10_000, 10_001, 10_002):  # held out: training used seeds from 0
            obs, _ = env.reset(seed=seed)
            truncated = False
            while not truncated:
                obs, _, _, truncated, info = env.step(np.clip(act(obs), 0, 1).astype(np.float32))
                errors.append(info["angle"] - info["target"])
        rmse[who] = np.degrees(np.sqrt(np.mean(np.square(errors))))
    # the margin docs/environments.md states: at least 20x lower angle RMSE than either baseline
    assert rmse["ppo"] < 2.0 and 20 * rmse["ppo"] < min(rmse["zero"], rmse["random"]), rmse
