"""The SB3 VecEnv adapter of the native vector env against SB3's DummyVecEnv of single envs."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

import fdi_gym  # noqa: F401
from baselines.sb3.vec_env import FaultDetectionSB3VecEnv

EPISODE_STEPS = 40  # short episodes: several autoresets within a few hundred steps


def _pair(env_id: str, n: int, history: int, seed: int):
    native = FaultDetectionSB3VecEnv.make(
        env_id, n, history=history, max_episode_steps=EPISODE_STEPS
    )
    dummy = DummyVecEnv(
        [
            (lambda: gym.make(env_id, history=history, max_episode_steps=EPISODE_STEPS))
            for _ in range(n)
        ]
    )
    native.seed(seed)
    dummy.seed(seed)
    return native, dummy


@pytest.mark.parametrize(("env_id", "history"), [("TwoTanks-Fault-v1", 3), ("DCMotor-Fault-v1", 1)])
def test_adapter_matches_dummy_vec_env(env_id: str, history: int) -> None:
    n = 3
    native, dummy = _pair(env_id, n, history, seed=123)
    obs_native, obs_dummy = native.reset(), dummy.reset()
    np.testing.assert_array_equal(obs_native, obs_dummy)
    assert native.reset_infos == dummy.reset_infos
    action_rng = np.random.default_rng(0)
    n_done = 0
    for _ in range(3 * EPISODE_STEPS + 5):
        # Mostly "no alarm", some alarms of random classes: every reward case occurs.
        actions = np.where(
            action_rng.random(n) < 0.7, 0, action_rng.integers(1, native.action_space.n, n)
        )
        obs_native, rew_native, done_native, info_native = native.step(actions)
        obs_dummy, rew_dummy, done_dummy, info_dummy = dummy.step(actions)
        np.testing.assert_array_equal(obs_native, obs_dummy)
        np.testing.assert_array_equal(rew_native, rew_dummy)
        assert rew_native.dtype == rew_dummy.dtype
        np.testing.assert_array_equal(done_native, done_dummy)
        for row in range(n):
            a, b = dict(info_native[row]), dict(info_dummy[row])
            if "terminal_observation" in b:
                np.testing.assert_array_equal(
                    a.pop("terminal_observation"), b.pop("terminal_observation")
                )
            assert a == b
        n_done += int(done_native.all())
    assert n_done == 3  # three full episodes, each ending with an immediate reset


def test_adapter_refuses_other_vector_envs() -> None:
    with pytest.raises(TypeError, match="FaultDetectionVectorEnv"):
        FaultDetectionSB3VecEnv(gym.make_vec("CartPole-v1", 2, vectorization_mode="sync"))


def test_adapter_per_env_scenarios() -> None:
    native = FaultDetectionSB3VecEnv.make("TwoTanks-Fault-v1", 2)
    native.set_options([{"scenario": "nominal"}, {"scenario": "level2_frozen_t1000"}])
    native.reset()
    assert [info["scenario"] for info in native.reset_infos] == ["nominal", "level2_frozen_t1000"]
