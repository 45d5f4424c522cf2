"""The fault-free calibration episodes: disjoint from every split's seeds, drawn like the
splits' fault-free episodes (they replay in the plain env), reproducible."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import fdi_gym
from fdi_gym.benchmark.calibration import calibration_observations, calibration_seeds, main
from fdi_gym.benchmark.splits import plan_split


@pytest.mark.parametrize("env_id", list(fdi_gym.SPECS))
def test_calibration_seeds_are_disjoint_from_the_splits(env_id, monkeypatch):
    monkeypatch.delenv("FDI_LEADERBOARD_SECRET", raising=False)
    monkeypatch.delenv("FDI_LEADERBOARD_SECRET_FILE", raising=False)
    catalogue = gym.make(env_id).unwrapped.catalogue
    seeds = set(calibration_seeds(env_id, 2000))
    for split in ("dev", "test"):
        plan = plan_split(env_id, catalogue, split, public_test=True)
        assert not seeds & set(plan.seeds)
    assert len(seeds) == 2000


def test_calibration_episodes_replay_in_the_plain_env_and_are_fault_free(tmp_path):
    env_id = "TwoTanks-Fault-v1"
    observations, seeds = calibration_observations(env_id, 2, steps=300)
    env = gym.make(env_id)
    for row, seed in enumerate(seeds):
        obs, info = env.reset(seed=seed, options={"scenario": "nominal"})
        stream = [obs] + [env.step(0)[0] for _ in range(299)]
        np.testing.assert_array_equal(np.array(stream), observations[row])
        assert info["fault_class"] == 0
    again, _ = calibration_observations(env_id, 2, steps=300)
    np.testing.assert_array_equal(again, observations)
    out = tmp_path / "cal.npz"
    assert main(["--env", "DCMotor-Fault-v1", "--episodes", "1", "--out", str(out)]) == 0
    data = np.load(out)
    assert data["observations"].shape == (1, 5000, 5)
    with pytest.raises(ValueError, match="n_episodes must be an int >= 1"):
        calibration_seeds(env_id, 0)
