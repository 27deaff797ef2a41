"""The PPO baseline: a smoke training in the default suite (the real one is scripts/train_rl.py)."""

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from hillmj.cli import main  # noqa: E402
from hillmj.io import OutputDir, OutputExistsError  # noqa: E402
from hillmj.recordings import bundled_recordings, read_recording  # noqa: E402
from hillmj.rl import TrainConfig, evaluate, load_policy, policy_stimulation, train  # noqa: E402

SMALL = {"n_steps": 64, "batch_size": 32, "n_epochs": 2, "policy_kwargs": {"net_arch": [16]}}


@pytest.mark.smoke
def test_smoke_training_checkpoints_and_evaluation(tmp_path):
    cfg = TrainConfig(total_timesteps=256, n_envs=1, seed=1, checkpoint_every=128, hyperparameters=SMALL)
    out = OutputDir(tmp_path / "run")
    model, res = train(cfg, out, name="p")
    assert res.timesteps >= 256 and res.policy_path.is_file()
    assert [c.name for c in res.checkpoints] == ["p_checkpoint_128.zip", "p_checkpoint_256.zip"]
    with pytest.raises(OutputExistsError, match="p.zip"):
        train(cfg, OutputDir(tmp_path / "run"), name="p")  # never clobbers
    reloaded = load_policy(res.policy_path)
    obs = np.zeros(model.observation_space.shape, np.float32)
    np.testing.assert_allclose(model.predict(obs, deterministic=True)[0], reloaded.predict(obs, deterministic=True)[0])
    ev = evaluate(reloaded, cfg.env_id, n_episodes=2)
    assert len(ev.episodes) == 2 and ev.mean_sigma_rmse is not None and np.isfinite(ev.mean_output_rmse)
    rec = read_recording(next(p for p in bundled_recordings() if p.stem == "iso_clean_1.00"))
    t, sigma, force = policy_stimulation(reloaded, rec)
    assert t.shape == sigma.shape == force.shape == (160,)
    assert sigma.min() >= 0.0 and sigma.max() <= 1.0


@pytest.mark.smoke
def test_seeded_training_is_reproducible():
    cfg = TrainConfig(total_timesteps=128, n_envs=1, seed=3, hyperparameters=SMALL)
    a, _ = train(cfg)
    b, _ = train(cfg)
    obs = np.full(a.observation_space.shape, 0.1, np.float32)
    np.testing.assert_array_equal(a.predict(obs, deterministic=True)[0], b.predict(obs, deterministic=True)[0])


@pytest.mark.smoke
def test_cli_rl_train_and_evaluate(tmp_path, capsys):
    out = tmp_path / "cli"
    argv = ["rl", "train", "--timesteps", "128", "--n-envs", "1", "--no-progress", "--out", str(out), "--name", "x",
            "--env-kw", "activation=model5b"]  # fmt: skip
    assert main(argv) == 0
    assert (out / "x.zip").is_file() and (out / "x.json").is_file()
    assert main(argv) == 2  # refuses to overwrite
    assert "--force" in capsys.readouterr().err
    assert main(["rl", "evaluate", "--policy", str(out / "x.zip"), "--episodes", "1", "--out", str(tmp_path / "ev"),
                 "--env-kw", "activation=model5b"]) == 0  # fmt: skip
    assert (tmp_path / "ev" / "evaluation.csv").is_file()


def test_config_validation():
    with pytest.raises(ValueError, match="total_timesteps = 0 is invalid"):
        TrainConfig(total_timesteps=0)
    with pytest.raises(ValueError, match="n_envs = 0 is invalid"):
        TrainConfig(n_envs=0)


def test_vectorised_envs_start_in_worker_processes():
    """SubprocVecEnv's forkserver workers re-import only __main__; the factory must still find
    hillmj's ids (this failed from `python -c` and notebooks) and not force rgb_array rendering
    on the reference backend."""
    from hillmj.rl import make_vec_env

    venv = make_vec_env("HillIsometric-v0", n_envs=2, seed=5, env_kwargs={"backend": "reference"}, vec_env="subproc")
    try:
        obs = venv.reset()
        assert obs.shape == (2, venv.observation_space.shape[0])
        assert type(venv).__name__ == "SubprocVecEnv"
        obs, reward, done, _ = venv.step(np.full((2, 1), 0.5, dtype=np.float32))
        assert np.all(np.isfinite(reward))
    finally:
        venv.close()
    with pytest.raises(ValueError, match="n_envs = 0 is invalid"):
        make_vec_env("HillIsometric-v0", n_envs=0)
    with pytest.raises(ValueError, match="vec_env = 'threads' is invalid: expected one of subproc, dummy"):
        make_vec_env("HillIsometric-v0", vec_env="threads")


def test_in_process_and_worker_environments_give_the_same_episodes():
    """DummyVecEnv (the training default) and SubprocVecEnv seed each environment alike, so the
    choice changes speed, not what the agent sees."""
    from hillmj.rl import make_vec_env

    actions = np.random.default_rng(2).uniform(0, 1, (30, 2, 1)).astype(np.float32)
    runs = []
    for vec_env in ("dummy", "subproc"):
        venv = make_vec_env("HillIsometric-v0", n_envs=2, seed=11, env_kwargs={"backend": "reference"}, vec_env=vec_env)
        try:
            obs = [venv.reset()] + [venv.step(a)[0] for a in actions]
        finally:
            venv.close()
        runs.append(np.array(obs))
    assert np.array_equal(runs[0], runs[1])
    with pytest.raises(ValueError, match="vec_env = 'x' is invalid"):
        TrainConfig(vec_env="x")


@pytest.mark.smoke
def test_a_longer_lookahead_policy_reconstructs_and_fine_tunes():
    from hillmj.reconstruction.job import prepare_jobs
    from hillmj.reconstruction.methods.rl import reconstruct_rl

    cfg = TrainConfig(total_timesteps=128, n_envs=1, seed=2, hyperparameters=SMALL,
                      env_kwargs={"activation": "model5b", "backend": "reference", "lookahead": 0.2})  # fmt: skip
    model, _ = train(cfg)
    assert model.observation_space.shape == (5 + 20,)
    path = next(p for p in bundled_recordings() if p.stem == "iso_clean_1.00")
    rec = read_recording(path)
    # the recording's episode keeps the policy's look-ahead, else the observation would not fit
    t, sigma, _ = policy_stimulation(model, rec)
    assert sigma.shape == (160,)
    job = prepare_jobs([path])[0]
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        model.save(f"{d}/p.zip")
        plain = reconstruct_rl(job.setup.muscle, job.setup.protocol, rec, policy=f"{d}/p.zip")
        tuned = reconstruct_rl(job.setup.muscle, job.setup.protocol, rec, policy=f"{d}/p.zip", fine_tune_steps=64,
                               fine_tune_method="ppo")  # fmt: skip
        with pytest.raises(
            ValueError, match="timesteps = 64 is invalid: one ARS iteration on this recording takes 2720"
        ):
            reconstruct_rl(job.setup.muscle, job.setup.protocol, rec, policy=f"{d}/p.zip", fine_tune_steps=64)
    assert "fine-tuned" not in plain.message and "fine-tuned by PPO 64 steps" in tuned.message
    assert tuned.n_model_evaluations == plain.n_model_evaluations + 64
    with pytest.raises(ValueError, match="fine_tune_steps = -1 is invalid"):
        reconstruct_rl(job.setup.muscle, job.setup.protocol, rec, fine_tune_steps=-1)
    with pytest.raises(ValueError, match="fine_tune_method = 'sgd' is invalid: expected one of ars, ppo"):
        reconstruct_rl(job.setup.muscle, job.setup.protocol, rec, fine_tune_steps=1, fine_tune_method="sgd")


def test_ars_fine_tuning_raises_the_return_within_its_budget_and_is_seeded():
    """ARS on the action layer: each iteration costs 2 directions + 1 deterministic episodes, the
    best policy seen is kept (its return is the best of the recorded ones and the returned
    model's own episode reproduces it), and the same seed gives the same policy."""
    import gymnasium as gym

    from hillmj.rl import ARSConfig, fine_tune_ars, recording_env_kwargs

    cfg = TrainConfig(total_timesteps=128, n_envs=1, seed=4, hyperparameters=SMALL,
                      env_kwargs={"activation": "model5b", "backend": "reference", "w_smoothness": 1e-5})  # fmt: skip
    rec = read_recording(next(p for p in bundled_recordings() if p.stem == "iso_plateau_0.94"))
    ars = ARSConfig(directions=2, top=1, step_size=0.05, exploration=0.05)
    runs = []
    for _ in range(2):
        model, _ = train(cfg)
        kwargs = {"activation": "model5b", "backend": "reference", "protocol_options": {"l_mtc_rel": 0.94}}
        model, res = fine_tune_ars(model, rec, 4 * 5 * 160 + 100, env_kwargs=kwargs, config=ars, seed=7)
        runs.append((model, res))
    (model, res), (other, res2) = runs
    assert res.iterations == 4 and res.episodes == 1 + 4 * 5 and res.timesteps == res.episodes * 160
    assert len(res.returns) == 5 and res.returns == res2.returns
    assert max(res.returns) > res.returns[0] and res.returns[res.best_iteration] == max(res.returns)
    env = gym.make("HillIsometric-v0", **{**recording_env_kwargs(model, kwargs), "target": rec}).unwrapped
    obs, _ = env.reset(seed=0)
    total, done = 0.0, False
    while not done:
        obs, r, term, _, _ = env.step(np.clip(model.predict(obs, deterministic=True)[0], 0.0, 1.0))
        total, done = total + r, term
    assert total == pytest.approx(max(res.returns), rel=1e-6)
    obs = np.full(model.observation_space.shape, 0.2, np.float32)
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], other.predict(obs, deterministic=True)[0])
    for bad, match in ((dict(directions=0), "directions = 0 is invalid"), (dict(directions=2, top=3), "top = 3 is invalid"),
                       (dict(step_size=0.0), "step_size = 0.0 is invalid"),
                       (dict(exploration=float("nan")), "exploration = nan is invalid")):  # fmt: skip
        with pytest.raises(ValueError, match=match):
            ARSConfig(**bad)


def test_held_sigma_on_the_recording_grid_keeps_switch_times_and_area():
    """A switch on a sample becomes a ramp centred on it, one between samples a ramp between
    them; the area under σ (and so the mean stimulation) is that of the held σ."""
    from hillmj.reconstruction.methods.rl import held_on_grid

    t = np.arange(0.0, 0.1001, 0.002)
    on_sample = held_on_grid(np.arange(0.0, 0.1, 0.01), np.r_[np.zeros(3), np.ones(7)], t)
    np.testing.assert_allclose(on_sample[13:17], [0.0, 0.0, 0.5, 1.0])  # t = 0.026 ... 0.032; switch at 0.030
    between = held_on_grid(np.arange(0.0, 0.1, 0.005), np.r_[np.zeros(7), 0.6 * np.ones(13)], t)
    np.testing.assert_allclose(between[16:19], [0.0, 0.0, 0.6])  # the switch at 0.035 lies between 0.034 and 0.036
    levels = np.random.default_rng(0).uniform(0, 1, 10)
    grid = held_on_grid(np.arange(0.0, 0.1, 0.01), levels, t)
    area = np.sum(0.5 * (grid[1:] + grid[:-1]) * np.diff(t))  # what the engines' linear interpolation integrates
    assert area == pytest.approx(0.01 * levels.sum(), abs=0.002 * 0.5 * abs(levels[0] - levels[-1]) + 1e-12)


def _bundled_policy_names():
    from hillmj.rl import bundled_policy_names

    return bundled_policy_names()


@pytest.mark.parametrize("name", _bundled_policy_names())
def test_rl_evaluate_scores_every_bundled_policy_as_its_record_says(name, tmp_path, cli):
    """``hillmj rl evaluate --policy bundled:NAME`` on the policy's own held-out targets (seeds from
    10 000, the default --seed) reproduces the scores its JSON records: per episode for the
    tracking policies (the first episode here), the 20-episode mean of HillMyoElbow-v0's."""
    import json
    from importlib import resources

    record = json.loads((resources.files("hillmj") / "data" / "policies" / f"{name}.json").read_text())
    if record["config"]["env_id"] == "HillMyoElbow-v0":
        pytest.importorskip("myo_sim")
    if record["config"]["env_id"].removeprefix("HillMyo/").startswith("myo"):
        pytest.importorskip("myosuite")
        # MyoSuite's tasks (scripts/train_myosuite.py): the held-out scores by MyoSuite's solved flag
        held_out = record["held_out"]
        first, last = held_out["seeds"]
        code, captured = cli(["rl", "evaluate", "--policy", f"bundled:{name}", "--episodes", last - first + 1,
                              "--seed", first, "--out", tmp_path])  # fmt: skip
        assert code == 0, captured.err
        result = json.loads((tmp_path / "evaluation.json").read_text())
        assert result["env"] == record["config"]["env_id"]
        for key in ("episodes", "success_percent", "solved_fraction", "solved_at_end"):
            assert result[key] == pytest.approx(held_out[key], abs=1e-9), key
        assert result["mean_return"] == pytest.approx(held_out["mean_return"], rel=1e-6)
        assert f"success {held_out['success_percent']:.0f} %" in captured.out
        return
    held_out = record.get("held_out", {}).get("PPO")
    episodes = 20 if held_out else 1
    code, captured = cli(["rl", "evaluate", "--policy", f"bundled:{name}", "--episodes", episodes, "--out", tmp_path])
    assert code == 0, captured.err
    result = json.loads((tmp_path / "evaluation.json").read_text())
    rmse = result["mean_output_rmse"]
    assert np.isfinite(rmse) and rmse > 0 and result["episodes"] == episodes
    assert f"mean output RMSE {rmse:.4f}" in captured.out
    if held_out:  # the angle error in rad (HillMyoElbow-v0's scale is 1 rad)
        # measured: 3.4e-4 relative for the Hill muscles (plugin builds since training), 0 for native
        assert np.degrees(rmse) == pytest.approx(held_out["angle_rmse_deg"], rel=0.01)
        assert result["mean_sigma_rmse"] is None  # waypoint targets have no true stimulation
        assert "mean sigma RMSE n/a (the target has no stimulation)" in captured.out
    else:
        # measured: 5e-7 relative (the numba and torch builds since the policies were scored)
        first = record["episodes"][0]
        assert rmse == pytest.approx(first["output_rmse"], rel=1e-4)
        assert result["mean_sigma_rmse"] == pytest.approx(first["sigma_rmse"], rel=1e-4)
        assert f"mean sigma RMSE {result['mean_sigma_rmse']:.4f}" in captured.out


def test_evaluate_scores_sigma_over_every_muscle_of_a_two_muscle_environment():
    """HillAntagonist-v0 knows both muscles' true stimulation: σ RMSE is over both, as computed
    here from the episode itself (the first muscle's σ alone did not broadcast against them)."""
    import gymnasium as gym

    cfg = TrainConfig(env_id="HillAntagonist-v0", total_timesteps=64, n_envs=1, seed=5, hyperparameters=SMALL)
    model, _ = train(cfg)
    ev = evaluate(model, "HillAntagonist-v0", n_episodes=1, seed=3)
    env = gym.make("HillAntagonist-v0").unwrapped
    obs, info = env.reset(seed=3)
    sigma, errors, done = [], [], False
    while not done:
        obs, _, done, _, step = env.step(np.clip(model.predict(obs, deterministic=True)[0], 0.0, 1.0))
        sigma.append(step["sigma"])
        errors.append(step["measured"] - step["target"])
    sigma = np.array(sigma)
    assert sigma.shape == (env.n_steps, 2) and np.ptp(sigma, axis=0).min() > 0  # both muscles vary
    (score,) = ev.episodes
    assert score.sigma_rmse == pytest.approx(np.sqrt(np.mean((sigma - info["target_sigma"][:-1]) ** 2)), rel=1e-6)
    assert score.output_rmse == pytest.approx(np.sqrt(np.mean(np.square(errors))), rel=1e-6)  # scale 1 rad
