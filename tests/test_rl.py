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
        tuned = reconstruct_rl(job.setup.muscle, job.setup.protocol, rec, policy=f"{d}/p.zip", fine_tune_steps=64)
    assert "fine-tuned" not in plain.message and "fine-tuned 64 steps" in tuned.message
    assert tuned.n_model_evaluations == plain.n_model_evaluations + 64
    with pytest.raises(ValueError, match="fine_tune_steps = -1 is invalid"):
        reconstruct_rl(job.setup.muscle, job.setup.protocol, rec, fine_tune_steps=-1)
