"""Every registered environment pickles and deep-copies, as Gymnasium's own environments do: the
copy continues the original's episode, and reset with the same seed it runs the same episode."""

import copy
import importlib.util
import os
import pickle
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import hillmj  # noqa: F401  (registers the environments)
from hillmj.envs.registration import ENV_IDS, MODEL_ENV_IDS

NEEDS_MYO = pytest.mark.skipif(importlib.util.find_spec("myo_sim") is None, reason="needs myo-sim (hillmj[myo])")
ALL_IDS = [*ENV_IDS, *(pytest.param(e, marks=NEEDS_MYO) for e in MODEL_ENV_IDS)]
COPIES = {"pickle": lambda env: pickle.loads(pickle.dumps(env)), "deepcopy": copy.deepcopy}


def actions_for(env, n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(0.0, 1.0, (n, *env.action_space.shape)).astype(np.float32)


def run(env, actions) -> tuple[np.ndarray, np.ndarray]:
    steps = [env.step(a) for a in actions]
    return np.array([s[0] for s in steps]), np.array([s[1] for s in steps])


@pytest.mark.parametrize("how", COPIES)
@pytest.mark.parametrize("env_id", ALL_IDS)
def test_a_copy_continues_the_episode_and_repeats_a_seeded_one(env_id, how):
    env = gym.make(env_id)  # with Gymnasium's wrappers, as a user gets it
    env.reset(seed=3)
    actions = actions_for(env, 12)
    run(env, actions[:4])
    clone = COPIES[how](env)
    # the original first: a copy sharing its physics would start its steps from where they left it
    obs, rewards = run(env, actions[4:8])
    obs_copy, rewards_copy = run(clone, actions[4:8])
    np.testing.assert_array_equal(obs_copy, obs)
    np.testing.assert_array_equal(rewards_copy, rewards)
    first, first_copy = env.reset(seed=11)[0], clone.reset(seed=11)[0]
    np.testing.assert_array_equal(first_copy, first)
    obs, rewards = run(env, actions[8:])
    obs_copy, rewards_copy = run(clone, actions[8:])
    np.testing.assert_array_equal(obs_copy, obs)
    np.testing.assert_array_equal(rewards_copy, rewards)
    assert not np.array_equal(obs[0], first)  # the steps moved something: the comparison compares
    clone.close()
    env.close()


@pytest.mark.parametrize(
    "env_id", ["HillIsometric-v0", "HillAntagonist-v0", pytest.param("HillMyoElbow-v0", marks=NEEDS_MYO)]
)
def test_a_rendered_environment_copies_and_its_copy_renders_the_same_frame(env_id):
    """A renderer owns a GL context, which cannot be copied: the copy makes its own."""
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    for how, make_copy in COPIES.items():
        clone = make_copy(env)
        np.testing.assert_array_equal(clone.render(), frame, err_msg=how)
        clone.close()
    assert frame.shape == (480, 640, 3) and frame.std() > 5.0
    env.close()


CHILD = """
import gc, pickle, sys
import numpy as np
with open(sys.argv[1], "rb") as f:
    envs, actions = pickle.load(f)
out = {}
for env_id, env in envs.items():
    out[env_id] = np.array([env.step(a)[0] for a in actions[env_id]])
    env.close()
np.savez(sys.argv[2], **out)
del envs, env
gc.collect()
"""


def test_pickled_episodes_continue_in_a_fresh_process(tmp_path):
    """Unpickled where nothing of the original exists: a copy holding pointers of the original's
    process (MjData's pickle copies the Hill plugin's per-instance pointers) crashes there."""
    ids = [*ENV_IDS, *(MODEL_ENV_IDS if importlib.util.find_spec("myo_sim") else ())]
    envs, actions, expected = {}, {}, {}
    for env_id in ids:
        env = gym.make(env_id)
        env.reset(seed=5)
        a = actions_for(env, 7, seed=1)
        run(env, a[:3])
        envs[env_id], actions[env_id] = env, a[3:]
    (tmp_path / "envs.pkl").write_bytes(pickle.dumps((envs, actions)))
    for env_id, env in envs.items():
        expected[env_id] = run(env, actions[env_id])[0]
    proc = subprocess.run(
        [sys.executable, "-c", CHILD, str(tmp_path / "envs.pkl"), str(tmp_path / "obs.npz")],
        capture_output=True, text=True, timeout=300, env={**os.environ, "PYTHONWARNINGS": "ignore"},
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    got = np.load(tmp_path / "obs.npz")
    assert sorted(got.files) == sorted(ids)
    for env_id in ids:
        np.testing.assert_array_equal(got[env_id], expected[env_id], err_msg=env_id)
