"""Smoke tests of the SB3 training pipeline: tiny budgets, save, safe load, equal predictions."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import DQN, PPO

import fdi_gym  # noqa: F401
from baselines.sb3.features import ScaledWindowVecEnv, WindowScaling, fold_scaling
from baselines.sb3.submission import WindowedDetector, load_windowed
from baselines.sb3.train import Args, parse_args, train
from baselines.sb3.vec_env import FaultDetectionSB3VecEnv

HISTORY = 4


def _tiny_args(algo: str, env_id: str, out_dir: Path) -> Args:
    return Args(
        algo=algo,
        env_id=env_id,
        seed=3,
        total_timesteps=256,
        history=HISTORY,
        num_envs=4,
        net_arch=[16, 16],
        n_steps=32,
        batch_size=32,
        n_epochs=1,
        buffer_size=1000,
        learning_starts=64,
        eval_every=0,
        eval_episodes=2,
        progress_bar=False,
        out_dir=str(out_dir),
    )


def _windows(env_id: str, n_steps: int = 300) -> np.ndarray:
    """Raw windows (history HISTORY) of a seeded rollout, (n_steps * 4, HISTORY * n)."""
    env = gym.make_vec(env_id, 4, vectorization_mode="vector_entry_point", history=HISTORY)
    observation, _ = env.reset(seed=11)
    rows = [observation]
    for _ in range(n_steps - 1):
        rows.append(env.step(np.zeros(4, dtype=np.int64))[0])
    return np.concatenate(rows)


@pytest.mark.parametrize(
    ("algo", "env_id"), [("ppo", "TwoTanks-Fault-v1"), ("dqn", "DCMotor-Fault-v1")]
)
def test_train_save_safe_load(tmp_path: Path, algo: str, env_id: str) -> None:
    args = dataclasses.replace(_tiny_args(algo, env_id, tmp_path), eval_every=128)
    log = train(args, command="pytest")
    zip_path = Path(log["model"])
    assert zip_path.exists() and zip_path.stat().st_size < 2_000_000
    saved = json.loads((tmp_path / "logs" / f"{log['name']}.json").read_text())
    assert saved["args"]["seed"] == 3 and saved["train_wall_s"] > 0
    record = saved["dev_history"][-1]
    assert set(record) >= {
        "isolation_score",
        "detection_score",
        "r_td",
        "r_fd",
        "t_dt_median",
        "isolation_accuracy",
    }
    assert (tmp_path / "results" / f"{log['name']}_learning_curve.png").stat().st_size > 0
    # Selection on dev: the saved weights are those of the best evaluation, and the saved zip
    # was scored on dev through the leaderboard's loader.
    scores = [h["isolation_score"] for h in saved["dev_history"]]
    assert len(scores) == 2
    assert (
        saved["selected"]["timesteps"] == saved["dev_history"][int(np.argmax(scores))]["timesteps"]
    )
    assert set(saved["committed_dev"]) >= {"isolation_score", "detection_score", "r_fd"}

    windows = _windows(env_id)
    single = gym.make(env_id).unwrapped
    detector = load_windowed(zip_path.read_bytes(), single.observation_space, single.action_space)
    model = (PPO if algo == "ppo" else DQN).load(zip_path, device="cpu")
    safe_actions = detector.policy.predict(windows, deterministic=True)[0]
    sb3_actions = model.predict(windows, deterministic=True)[0]
    np.testing.assert_array_equal(safe_actions, sb3_actions)


@pytest.mark.parametrize("algo", ["ppo", "dqn"])
def test_folding_equals_scaled_policy(algo: str) -> None:
    """The folded policy on raw windows computes what the trained one does on features."""
    env_id = "TwoTanks-Fault-v1"
    windows = _windows(env_id, 100)
    rng = np.random.default_rng(0)
    n = 8
    scaling = WindowScaling(
        HISTORY,
        tuple(rng.uniform(0, 1, n)),
        tuple(rng.uniform(0.1, 1, n)),
        tuple(rng.uniform(0.005, 0.05, n)),
    )
    raw_env = FaultDetectionSB3VecEnv.make(env_id, 2, history=HISTORY)
    scaled_env = ScaledWindowVecEnv(raw_env, scaling)
    cls = PPO if algo == "ppo" else DQN
    kwargs = {"policy_kwargs": {"net_arch": [32, 32]}, "seed": 0, "device": "cpu"}
    if algo == "dqn":
        kwargs["buffer_size"] = 10
    trained = cls("MlpPolicy", scaled_env, **kwargs)
    folded = cls("MlpPolicy", raw_env, **kwargs)
    folded.policy.load_state_dict(fold_scaling(trained.policy.state_dict(), algo, scaling))
    with torch.no_grad():
        features = torch.as_tensor(scaled_env.transform(windows))
        raw = torch.as_tensor(windows)
        if algo == "ppo":
            expected = trained.policy.get_distribution(features).distribution.logits
            got = folded.policy.get_distribution(raw).distribution.logits
        else:
            expected, got = trained.policy.q_net(features), folded.policy.q_net(raw)
    np.testing.assert_allclose(got.numpy(), expected.numpy(), rtol=1e-4, atol=1e-4)


def test_windowed_detector_stacks_like_the_env() -> None:
    """One sample per call (the leaderboard) gives the windows the env's history kwarg gives."""
    env_id = "DCMotor-Fault-v1"
    stacked = gym.make_vec(
        env_id, 3, vectorization_mode="vector_entry_point", history=HISTORY, max_episode_steps=30
    )
    single = gym.make_vec(env_id, 3, vectorization_mode="vector_entry_point", max_episode_steps=30)

    class Recorder:
        def predict(self, observation, state, episode_start, deterministic=True):
            self.last = observation.copy()
            return np.zeros(len(observation), dtype=np.int64), None

    recorder = Recorder()
    detector = WindowedDetector(recorder, HISTORY, single.single_observation_space.shape[0])
    window, _ = stacked.reset(seed=5)
    sample, _ = single.reset(seed=5)
    start = np.ones(3, dtype=bool)
    previous_truncated = np.zeros(3, dtype=bool)
    for k in range(70):  # crosses two episode ends: the window must restart
        detector.predict(sample, None, start)
        np.testing.assert_array_equal(recorder.last, window, err_msg=f"step {k}")
        zeros = np.zeros(3, dtype=np.int64)
        window, _, _, truncated, _ = stacked.step(zeros)
        sample = single.step(zeros)[0]
        # NEXT_STEP autoreset: the step after a truncation returns the new episode's sample 0.
        start, previous_truncated = previous_truncated, truncated


def test_parse_args_dataclass() -> None:
    args = parse_args(
        ["--algo", "dqn", "--net-arch", "64", "64", "--no-progress-bar", "--eval-episodes", "16"]
    )
    assert dataclasses.asdict(args)["net_arch"] == [64, 64]
    assert args.algo == "dqn" and args.progress_bar is False and args.eval_episodes == 16
    with pytest.raises(SystemExit):
        parse_args(["--algo", "a2c"])


def test_scaled_env_transforms_terminal_observation() -> None:
    """Features equal the dense affine map, also for the 1-D terminal observations."""
    n_steps = 20
    raw = FaultDetectionSB3VecEnv.make(
        "TwoTanks-Fault-v1", 2, history=HISTORY, max_episode_steps=n_steps
    )
    reference = FaultDetectionSB3VecEnv.make(
        "TwoTanks-Fault-v1", 2, history=HISTORY, max_episode_steps=n_steps
    )
    rng = np.random.default_rng(1)
    scaling = WindowScaling(
        HISTORY,
        tuple(rng.uniform(0, 1, 8)),
        tuple(rng.uniform(0.1, 1, 8)),
        tuple(rng.uniform(0.005, 0.05, 8)),
    )
    matrix, offset = scaling.affine()
    scaled = ScaledWindowVecEnv(raw, scaling)
    scaled.seed(4)
    reference.seed(4)
    np.testing.assert_allclose(
        scaled.reset(), reference.reset() @ matrix.T + offset, rtol=1e-5, atol=1e-4
    )
    zeros = np.zeros(2, dtype=np.int64)
    for _ in range(n_steps):
        features, _, dones, infos = scaled.step(zeros)
        window, _, _, reference_infos = reference.step(zeros)
        np.testing.assert_allclose(features, window @ matrix.T + offset, rtol=1e-5, atol=1e-4)
    assert dones.all()
    for info, reference_info in zip(infos, reference_infos, strict=True):
        np.testing.assert_allclose(
            info["terminal_observation"],
            reference_info["terminal_observation"] @ matrix.T + offset,
            rtol=1e-5,
            atol=1e-4,
        )


def test_same_seed_same_model(tmp_path: Path) -> None:
    """Training is deterministic: the same args give the same weights, bit for bit."""
    weights = []
    for run in ("a", "b"):
        log = train(_tiny_args("dqn", "TwoTanks-Fault-v1", tmp_path / run), command="pytest")
        weights.append(DQN.load(log["model"], device="cpu").policy.state_dict())
    assert weights[0].keys() == weights[1].keys()
    for key in weights[0]:
        assert torch.equal(weights[0][key], weights[1][key]), key
