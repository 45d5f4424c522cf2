"""TwoTanks-Fault-v1 specifics: spaces, scenarios, faults (contract: test_env_contract.py)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from helpers import rollout

import fdi_gym  # noqa: F401  (registers the envs)
from fdi_gym.faults.two_tanks import PAPER_SCENARIOS

ENV_ID = "TwoTanks-Fault-v1"


# -- spaces --------------------------------------------------------------------------------------
def test_spaces_and_observation_bounds():
    env = gym.make(ENV_ID)
    assert env.action_space == gym.spaces.Discrete(16)
    space = env.observation_space
    assert space.dtype == np.float32 and space.shape == (8,)
    assert np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high))
    observations, _, _ = rollout(
        env, seed=3, n_steps=600, options={"scenario": "level1_bias_3sigma_t1000"}
    )
    assert all(space.contains(o) for o in observations)
    np.testing.assert_array_equal(np.unique(observations[:, 2:]), [0.0, 1.0])


# -- scenarios and options -----------------------------------------------------------------------
def test_named_scenario_and_unknown_name():
    env = gym.make(ENV_ID)
    _, info = env.reset(seed=0, options={"scenario": "level2_bias_0.8sigma_t2000"})
    assert info["scenario"] == "level2_bias_0.8sigma_t2000"
    assert info["fault_name"] == "level2_bias" and info["onset_step"] == 2000
    assert info["magnitude"] == 0.8 and info["active_fault_class"] == 0
    with pytest.raises(
        ValueError,
        match=r"unknown scenario 'no_such'.*valid scenarios are:.*"
        r"level1_bias_0\.5sigma_t1000.*nominal",
    ):
        env.reset(options={"scenario": "no_such"})


def test_every_paper_cell_is_a_named_scenario():
    env = gym.make(ENV_ID).unwrapped
    assert len(PAPER_SCENARIOS) == 40
    for name in PAPER_SCENARIOS:
        scenario = env.catalogue.scenario(name)
        assert scenario.fault_class in range(1, 11)
        assert scenario.onset_step in (300, 500, 1000, 2000, 3000)


# -- faults act as documented --------------------------------------------------------------------
def test_sensor_bias_shifts_the_reading_by_its_size_at_the_onset():
    env = gym.make(ENV_ID)
    clean, _, _ = rollout(env, seed=9, n_steps=1000, options={"scenario": "nominal"})
    biased, _, _ = rollout(
        env, seed=9, n_steps=1000, options={"scenario": "level1_bias_3sigma_t1000"}
    )
    np.testing.assert_array_equal(clean[:1000], biased[:1000])
    assert biased[1000, 0] - clean[1000, 0] == pytest.approx(0.03, abs=1e-6)
    assert biased[1000, 1] == clean[1000, 1]


def test_frozen_sensor_repeats_its_last_reading():
    observations, _, _ = rollout(
        gym.make(ENV_ID), seed=2, n_steps=1200, options={"scenario": "level2_frozen_t1000"}
    )
    assert len(set(observations[999:, 1].tolist())) == 1
    assert len(set(observations[900:999, 1].tolist())) > 50


def test_stuck_actuator_changes_the_levels_not_the_commands_before_the_onset():
    clean, _, _ = rollout(gym.make(ENV_ID), seed=4, n_steps=800, options={"scenario": "nominal"})
    stuck, _, _ = rollout(
        gym.make(ENV_ID), seed=4, n_steps=800, options={"scenario": "V3_stuck_at_0_t300"}
    )
    np.testing.assert_array_equal(clean[:301], stuck[:301])
    assert np.abs(clean[301:, :2] - stuck[301:, :2]).max() > 0.05


def test_leak_drains_tank1_faster():
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=0, options={"scenario": "tank1_leak_0.3A_t1000"})
    for _ in range(1000):
        env.step(0)
    physical = env._sim.faults.parameters(env.plant.nominal_parameter_values, 1000)
    leak = env.plant.parameter_names.index("leak_section_tank1_m2")
    assert physical[0, leak] == pytest.approx(0.3 * env.plant.parameters.pipe_section_m2)


# -- bad input -----------------------------------------------------------------------------------


def test_bad_kwargs_name_the_problem():
    with pytest.raises(
        TypeError,
        match=r"unknown keyword argument\(s\) \['pipe_area'\].*"
        r"pipe_section_m2",
    ):
        gym.make(ENV_ID, pipe_area=1.0)
    with pytest.raises(ValueError, match="history must be an int >= 1"):
        gym.make(ENV_ID, history=0)
    with pytest.raises(ValueError, match="nominal_probability must be in"):
        gym.make(ENV_ID, nominal_probability=1.5)
    with pytest.raises(ValueError, match="pipe_section_m2 must be a finite number > 0"):
        gym.make(ENV_ID, pipe_section_m2=0.0)
    with pytest.raises(ValueError, match="initial_level_m"):
        gym.make(ENV_ID).reset(options={"initial_level_m": (2.0, 0.0)})


def test_pipe_section_is_a_parameter():
    env = gym.make(ENV_ID, pipe_section_m2=1.8e-5)
    assert env.unwrapped.plant.parameters.pipe_section_m2 == 1.8e-5
    a, _, _ = rollout(env, seed=0, n_steps=200)
    b, _, _ = rollout(gym.make(ENV_ID), seed=0, n_steps=200)
    assert not np.array_equal(a, b)
