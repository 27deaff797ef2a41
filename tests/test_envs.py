"""The Gymnasium environments: API conformance, determinism, pickling, rewards, errors."""

import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

import hillmj  # noqa: F401  (registers the environments)
from hillmj.envs.registration import ENV_IDS
from hillmj.recordings import bundled_recordings

SINGLE = sorted(e for e in ENV_IDS if e != "HillAntagonist-v0")
BACKENDS = ("reference", "mujoco")


def _rollout(env, seed, policy):
    obs, info = env.reset(seed=seed)
    out = [obs]
    rewards = []
    done = False
    while not done:
        obs, r, term, trunc, inf = env.step(policy(obs, info))
        out.append(obs)
        rewards.append(r)
        done = term or trunc
    return np.array(out), np.array(rewards)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("env_id", SINGLE)
def test_gymnasium_and_sb3_check_env(env_id, backend):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(env_id, backend=backend).unwrapped
    gym_check_env(env, skip_render_check=True)
    sb3_check_env(env, warn=True)


@pytest.mark.parametrize("env_id", SINGLE)
def test_registered_under_both_names(env_id):
    assert gym.make(env_id).spec.id == env_id
    assert gym.make(f"hillmj:{env_id}").unwrapped.__class__.__name__.startswith("Hill")


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("env_id", SINGLE)
def test_seeded_resets_give_identical_episodes(env_id, backend):
    rng = np.random.default_rng(0)
    actions = rng.uniform(0, 1, (200, 1))
    k = iter(range(1000))

    def policy(obs, info, it=None):
        return actions[next(k) % 200].astype(np.float32)

    e1 = gym.make(env_id, backend=backend, target_noise=0.01, observation_noise=0.001)
    e2 = gym.make(env_id, backend=backend, target_noise=0.01, observation_noise=0.001)
    k = iter(range(1000))
    o1, r1 = _rollout(e1, 123, policy)
    k = iter(range(1000))
    o2, r2 = _rollout(e2, 123, policy)
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(r1, r2)
    k = iter(range(1000))
    o3, _ = _rollout(e1, 124, policy)
    assert not np.array_equal(o1[:, 1], o3[:, 1])  # another seed, another target


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("env_id", SINGLE)
def test_reward_is_the_sum_of_its_terms(env_id, backend):
    env = gym.make(env_id, backend=backend, w_effort=0.3, w_smoothness=0.2)
    env.reset(seed=1)
    rng = np.random.default_rng(1)
    for _ in range(20):
        _, r, _, _, info = env.step(rng.uniform(0, 1, 1).astype(np.float32))
        assert r == pytest.approx(
            info["reward_tracking"] + info["reward_effort"] + info["reward_smoothness"], abs=1e-12
        )
        assert info["reward_effort"] < 0 or np.all(info["sigma"] == 0)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("env_id", SINGLE)
def test_env_pickles_mid_episode(env_id, backend):
    env = gym.make(env_id, backend=backend)
    env.reset(seed=3)
    for _ in range(7):
        env.step(np.array([0.6], np.float32))
    clone = pickle.loads(pickle.dumps(env))
    a = env.step(np.array([0.4], np.float32))
    b = clone.step(np.array([0.4], np.float32))
    np.testing.assert_array_equal(a[0], b[0])
    assert a[1] == b[1]


@pytest.mark.parametrize("env_id,proto", [
    ("HillIsometric-v0", hillmj.Isometric(l_mtc_rel=0.97)),
    ("HillConcentric-v0", hillmj.Concentric(mass=0.2, t_span=(0.0, 1.0))),
])  # fmt: skip
def test_replaying_the_true_stimulation_reproduces_the_target(env_id, proto):
    """A target made with stimulation switching on the control grid is reproduced exactly by
    replaying that stimulation, i.e. environment, backend and target generation agree."""
    import dataclasses

    from hillmj.targets import synthesize

    times = np.round(np.arange(0.05, 0.9, 0.1), 3)
    levels = np.random.default_rng(2).uniform(0.2, 1.0, times.size - 1)
    stim = hillmj.Stimulation.piecewise_constant(times, [0.0, *levels, 0.0])
    muscle = hillmj.load_muscle(activation="start")
    rec = synthesize(
        muscle,
        dataclasses.replace(proto, stimulation=stim),
        np.random.default_rng(0),
        force_noise=0.0,
        length_noise=0.0,
    )
    env = gym.make(env_id, backend="reference", target=rec, control_dt=0.002).unwrapped
    _, info = env.reset(seed=0)
    errs = []
    for k in range(env.n_steps):
        _, _, _, _, inf = env.step(np.array([stim(env.times[k])], np.float32))
        errs.append(inf["measured"] - inf["target"])
    assert np.max(np.abs(errs)) / env.scale < 1e-5


def test_generated_target_knows_its_stimulation():
    env = gym.make("HillIsometric-v0", pattern="ramp").unwrapped
    _, info = env.reset(seed=9)
    sigma = info["target_sigma"]
    assert sigma.shape == env.times.shape and sigma.max() > 0.2 and sigma[0] == 0.0
    assert "ramp" in info["target_description"]


@pytest.mark.parametrize("env_id,noise", [("HillIsometric-v0", 0.05), ("HillConcentric-v0", 5e-6)])
def test_error_history_observes_the_last_tracking_errors_newest_first(env_id, noise):
    plain = gym.make(env_id, backend="reference", activation="model5b", target_noise=noise).unwrapped
    env = gym.make(env_id, backend="reference", activation="model5b", target_noise=noise, error_history=3).unwrapped
    assert env.observation_space.shape == (plain.observation_space.shape[0] + 3,)
    obs, _ = env.reset(seed=4)
    ref, _ = plain.reset(seed=4)
    assert np.array_equal(obs[-3:], np.zeros(3)) and np.array_equal(obs[:-3], ref)
    errors = []
    for sigma in (0.0, 1.0, 1.0, 0.5):
        obs, _, _, _, info = env.step(np.array([sigma], np.float32))
        ref, *_ = plain.step(np.array([sigma], np.float32))
        errors.insert(0, 100.0 * (info["target"] - info["measured"]) / env.scale)
        np.testing.assert_allclose(obs[-3:], (errors + [0.0, 0.0])[:3], rtol=1e-5, atol=1e-6)
        assert np.array_equal(obs[:-3], ref)  # the rest of the observation is unchanged
    assert abs(obs[-1]) > 0.01  # the oldest of the three is a real error by now, not the start's zero


def test_recording_target_and_metadata():
    files = {p.stem: p for p in bundled_recordings()}
    env = gym.make("HillIsometric-v0", target=str(files["iso_clean_0.94"])).unwrapped
    obs, info = env.reset(seed=0)
    assert env.protocol.initial_length(env.muscle) == pytest.approx(0.94 * env.muscle.l_mtc_ref)
    assert env.n_steps == 160 and info["target_sigma"] is not None
    conc = gym.make("HillConcentric-v0", target=str(files["conc_100g"]), activation="model5b").unwrapped
    assert conc.protocol.mass == pytest.approx(0.1) and conc.n_steps == 50


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(lookahead=-0.1), "lookahead = -0.1 is invalid"),
        (dict(control_dt=0.0), "control_dt = 0.0 is invalid"),
        (dict(backend="bullet"), "backend = 'bullet' is invalid"),
        (dict(pattern="sine"), "pattern = 'sine' is invalid"),
        (dict(w_effort=-1.0), "w_effort = -1.0 is invalid"),
        (dict(error_history=-1), "error_history = -1 is invalid"),
        (dict(error_history=2.5), "error_history = 2.5 is invalid"),
        (dict(target=3), "target = 3 is invalid"),
        (dict(activation="model9"), "unknown activation 'model9'"),
        (dict(protocol_options={"mass": 1.0}), "unexpected keyword|mass"),
    ],
)
def test_bad_keywords_raise_named_errors(kwargs, match):
    with pytest.raises((ValueError, TypeError), match=match):
        gym.make("HillIsometric-v0", **kwargs)


def test_target_file_with_wrong_columns(tmp_path):
    p = tmp_path / "lengths.csv"
    p.write_text("time_s,l_mtc_m\n" + "".join(f"{i / 500},{0.06}\n" for i in range(100)))
    with pytest.raises(ValueError, match="has no force_N column, which HillIsometricEnv tracks"):
        gym.make("HillIsometric-v0", target=str(p))
    with pytest.raises(ValueError, match="missing column time_s"):
        q = tmp_path / "bad.csv"
        q.write_text("t,force_N\n0,1\n")
        gym.make("HillIsometric-v0", target=str(q))


def test_render_mode_validated_by_the_class():
    from hillmj.envs.tasks import HillIsometricEnv

    with pytest.raises(ValueError, match="render_mode = 'human' is invalid"):
        HillIsometricEnv(render_mode="human")


def test_invalid_actions_are_refused():
    env = gym.make("HillIsometric-v0").unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action \[1.5\] is invalid"):
        env.step(np.array([1.5], np.float32))
    with pytest.raises(ValueError, match="expected \\(1,\\)"):
        env.step(np.array([0.5, 0.5], np.float32))


@pytest.mark.parametrize("env_id", SINGLE)
def test_mujoco_backend_agrees_with_the_reference_backend(env_id):
    """The same actions on the MuJoCo rig and on the reference model give the same outputs."""
    rng = np.random.default_rng(4)
    envs = {b: gym.make(env_id, backend=b, rtol=1e-8).unwrapped for b in BACKENDS}
    for e in envs.values():
        e.reset(seed=4)
    errs = []
    switch = envs["reference"].protocol.switch_times()
    for k in range(envs["reference"].n_steps):
        a = rng.uniform(0, 1, 1).astype(np.float32)
        out = {b: e.step(a)[4] for b, e in envs.items()}
        # at a scheduled switch (the isotonic ramp) the reference's v_MTC jumps within the sample
        if not any(abs(out["reference"]["time"] - s) < 1e-9 for s in switch):
            errs.append(out["mujoco"]["measured"] - out["reference"]["measured"])
    rms = np.sqrt(np.mean(np.square(errs))) / envs["reference"].scale
    assert rms < 2e-3, rms
    for e in envs.values():
        e.close()


@pytest.mark.parametrize("env_id", SINGLE + ["HillAntagonist-v0"])
def test_rendering_gives_non_blank_frames(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.full(env.action_space.shape, 0.8, np.float32))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 5.0  # a scene, not a blank buffer
    env.close()
    with pytest.raises(ValueError, match="needs backend = 'mujoco'"):
        gym.make(
            env_id if env_id != "HillAntagonist-v0" else "HillIsometric-v0",
            backend="reference",
            render_mode="rgb_array",
        )


def test_antagonist_env():
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make("HillAntagonist-v0").unwrapped
    gym_check_env(env, skip_render_check=True)
    sb3_check_env(env)
    obs, info = env.reset(seed=2)
    assert env.action_space.shape == (2,) and info["target_sigma"].shape == (env.n_steps + 1, 2)
    # the target was made on the rig itself, stepped as an episode is: replaying its stimulation
    # reproduces it exactly; rounded to float32 actions, within 1e-6 rad (measured: 1.2e-8 rad)
    for dtype, tol in ((np.float64, 0.0), (np.float32, 1e-6)):
        obs, info = env.reset(seed=2)
        errs = []
        for k in range(env.n_steps):
            _, r, _, _, inf = env.step(info["target_sigma"][k].astype(dtype))
            errs.append(inf["measured"] - inf["target"])
            assert r == pytest.approx(
                inf["reward_tracking"] + inf["reward_effort"] + inf["reward_smoothness"], abs=1e-12
            )
        assert np.max(np.abs(errs)) <= tol, dtype
    clone = pickle.loads(pickle.dumps(env))
    with pytest.raises(ValueError, match="reference model has no hinge"):
        gym.make("HillAntagonist-v0", backend="reference")
    clone.close()
    env.close()


def test_antagonist_survives_bang_bang_stimulation_at_its_default_timestep():
    # sigma 0 -> 1 -> 0 every step: RK4 at 1 ms used to step Hatze's activation past q = 1
    env = gym.make("HillAntagonist-v0")
    env.reset(seed=0)
    high, low = np.ones(env.action_space.shape, np.float32), np.zeros(env.action_space.shape, np.float32)
    for k in range(300):
        obs, reward, terminated, truncated, info = env.step(high if k % 2 else low)
        assert np.all(np.isfinite(obs)) and np.isfinite(reward)
        if terminated or truncated:
            env.reset()
    env.close()


@pytest.mark.parametrize("env_id", list(ENV_IDS))
def test_the_registered_time_limit_is_the_default_episode_and_a_cut_is_reported(env_id):
    from hillmj.envs.registration import TIME_LIMITS

    env = gym.make(env_id)
    assert env.spec.max_episode_steps == TIME_LIMITS[env_id] == env.unwrapped.n_steps
    longer = gym.make(env_id, duration=1.5 * env.unwrapped.n_steps * 0.01)
    longer.reset(seed=0)
    steps, done = 0, False
    while not done:
        _, _, terminated, truncated, _ = longer.step(np.zeros(longer.action_space.shape, np.float32))
        steps, done = steps + 1, terminated or truncated
    assert steps == TIME_LIMITS[env_id] and truncated and not terminated
    with pytest.warns(UserWarning, match=f"after {steps} of its {longer.unwrapped.n_steps} steps"):
        longer.reset(seed=1)


def test_antagonist_default_timestep_agrees_with_a_five_times_finer_one():
    """The docstring's figure: RK4 at 1 ms against 0.2 ms, the target of seed 2 replayed."""
    angles = []
    for ts in (1e-3, 2e-4):
        env = gym.make("HillAntagonist-v0", mujoco_timestep=ts).unwrapped
        _, info = env.reset(seed=2)
        angles.append([env.step(info["target_sigma"][k])[4]["measured"] for k in range(env.n_steps)])
        env.close()
    assert np.max(np.abs(np.subtract(*angles))) < 3e-4  # rad
