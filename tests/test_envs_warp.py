"""HillMyoElbowVec-v0: HillMyoElbow-v0 in MuJoCo Warp worlds, checked as check_env checks an Env.

Needs ``hillmj[warp]`` and ``hillmj[myo]`` (both in the dev extra); Warp's CPU device.
"""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

pytest.importorskip("mujoco_warp")
pytest.importorskip("myo_sim")
wp = pytest.importorskip("warp")
wp.config.quiet = True

from hillmj.envs.myo import HillMyoElbowEnv  # noqa: E402
from hillmj.envs.myo_vec import SB3VecEnv  # noqa: E402

N = 3
# short episodes keep the file's time down: MuJoCo Warp on the CPU device costs about 10 ms per step
# of a few worlds, whatever the model
TASK = {"duration": 0.4}
STEPS = 20  # duration / control_dt


@pytest.fixture(scope="module")
def envs():
    return gymnasium.make_vec("HillMyoElbowVec-v0", num_envs=N, device="cpu", max_episode_steps=STEPS, **TASK)


def test_spaces_rewards_and_the_autoreset_are_those_of_a_vector_env(envs):
    assert envs.num_envs == N and envs.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.SAME_STEP
    single = HillMyoElbowEnv(**TASK)
    assert envs.single_observation_space == single.observation_space
    assert envs.single_action_space == single.action_space
    obs, info = envs.reset(seed=0)
    assert obs in envs.observation_space and info["target"].shape == (N, single.n_steps + 1)
    rng = np.random.default_rng(0)
    for k in range(single.n_steps):
        obs, reward, terminated, truncated, info = envs.step(rng.uniform(0, 1, (N, 6)))
        assert obs in envs.observation_space and reward.shape == (N,) and not terminated.any()
        terms = info["final_info"] if truncated.all() else info
        np.testing.assert_allclose(
            reward, terms["reward_tracking"] + terms["reward_effort"] + terms["reward_smoothness"]
        )
        assert truncated.all() == (k == single.n_steps - 1) and truncated.all() == truncated.any()
    # the step that ends the episodes starts new ones: their first observation, the old last one kept
    assert obs[:, -(6 + 1)] == pytest.approx(0.0) and info["final_obs"][:, -(6 + 1)] == pytest.approx(1.0)
    with pytest.raises(ValueError, match=r"actions of shape \(6,\)"):
        envs.step(np.zeros(6))


def test_world_i_runs_the_single_environment_seeded_with_seed_plus_i(envs):
    """The targets exactly, the physics to float32's reach over a whole episode."""
    obs, info = envs.reset(seed=10)
    singles = [HillMyoElbowEnv(**TASK) for _ in range(N)]
    first = [s.reset(seed=10 + i) for i, s in enumerate(singles)]
    for i, (o, inf) in enumerate(first):
        np.testing.assert_array_equal(info["target"][i], inf["target"])
        np.testing.assert_allclose(obs[i], o, atol=1e-5)
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(singles[0].n_steps - 1):
        a = rng.uniform(0, 1, (N, 6)).astype(np.float32)
        obs, reward, *_ = envs.step(a)
        for i, s in enumerate(singles):
            o, r, *_ = s.step(a[i])
            worst = max(worst, float(np.abs(obs[i] - o).max()))
            assert reward[i] == pytest.approx(r, abs=1e-4)
    assert worst <= 1e-3, worst


def test_seeded_runs_repeat(envs):
    a = np.full((N, 6), 0.4)
    runs = []
    for _ in range(2):
        obs, _ = envs.reset(seed=3)
        runs.append([obs, *(envs.step(a)[0] for _ in range(5))])
    np.testing.assert_array_equal(np.array(runs[0]), np.array(runs[1]))


def test_stable_baselines3_ppo_trains_on_it_through_the_adapter(envs):
    sb3 = pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import VecMonitor

    vec = VecMonitor(SB3VecEnv(envs))  # as SB3 users wrap a VecEnv, to log episodes
    model = sb3.PPO("MlpPolicy", vec, n_steps=16, batch_size=24, n_epochs=1, seed=0, device="cpu")
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(total_timesteps=2 * 16 * N)  # two rollouts of 16 steps: the episodes (20) end in the second
    # every world's episode ended through the adapter's dones, and the update moved the policy
    episodes = list(model.ep_info_buffer)
    assert len(episodes) >= N and all(e["l"] == STEPS and np.isfinite(e["r"]) for e in episodes), episodes
    assert any(not np.array_equal(a.numpy(), b.detach().numpy()) for a, b in zip(before, model.policy.parameters()))
    obs = vec.reset()
    assert obs.shape == (N, *envs.single_observation_space.shape)
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (N, 6)
