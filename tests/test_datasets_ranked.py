"""The ranked envs' training recipes (``*_ranked``): drawn like the splits, on their own seeds."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from fdi_gym.benchmark.calibration import calibration_seeds
from fdi_gym.benchmark.splits import draw_scenario, plan_split
from fdi_gym.datasets import RECIPES, generate, plan

RANKED = {
    "two_tanks_ranked": "TwoTanks-Fault-v1",
    "dc_motor_ranked": "DCMotor-Fault-v1",
    "three_tanks_ranked": "ThreeTanks-Fault-v0",
}


@pytest.mark.parametrize("name", sorted(RANKED))
def test_ranked_recipe_draws_every_class_like_the_splits(name: str) -> None:
    env_id = RANKED[name]
    assert RECIPES[name].variation == "realistic" and RECIPES[name].drawn
    episodes = plan(name, 3, episodes_per_scenario=2)
    catalogue = gym.make(env_id).unwrapped.catalogue
    classes = [s.fault_class for s in episodes.scenarios]
    assert classes == [c for c in range(catalogue.n_classes + 1) for _ in range(2)]
    for seed, scenario in zip(episodes.seeds, episodes.scenarios, strict=True):
        assert scenario == draw_scenario(catalogue, int(seed), scenario.fault_class)
    onsets = [s.onset_step for s in episodes.scenarios if s.fault_class]
    assert len(set(onsets)) > len(onsets) // 2  # drawn, not one fixed onset
    assert min(onsets) >= catalogue.onset_range[0] and max(onsets) <= catalogue.onset_range[1]
    # Disjoint from the scored and the calibration episodes.
    dev = set(plan_split(env_id, catalogue, "dev").seeds)
    cal = set(calibration_seeds(env_id, 1000))
    training = {int(s) for s in plan(name, 0, episodes_per_scenario=64).seeds}
    assert not training & dev and not training & cal


def test_ranked_dataset_replays_in_the_ranked_env() -> None:
    data = generate("three_tanks_ranked", 5, episodes_per_scenario=1, n_steps=30, progress=False)
    assert data.metadata["env_id"] == "ThreeTanks-Fault-v0"
    e = 4
    env = gym.make("ThreeTanks-Fault-v0")
    episodes = plan("three_tanks_ranked", 5, episodes_per_scenario=1)
    obs, info = env.reset(
        seed=int(data.arrays["episode_seed"][e]), options=episodes.reset_options(e)
    )
    assert info["fault_class"] == data.arrays["fault_class"][e] == 4
    assert info["onset_step"] == data.arrays["onset_step"][e]
    np.testing.assert_array_equal(obs, data.arrays["observations"][e, 0].astype(np.float32))
    assert data.metadata["scenario"][e] == info["scenario"]
