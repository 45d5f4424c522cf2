"""The TwoTanks-Fault-v0 env contract (Gymnasium's tests/envs/test_envs.py style)."""

from __future__ import annotations

import pickle
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import fdi_gym  # noqa: F401  (registers the envs)
from fdi_gym.envs.base import INFO_KEYS
from fdi_gym.envs.two_tanks import TwoTanksFaultEnv
from fdi_gym.faults import Scenario
from fdi_gym.faults.two_tanks import PAPER_SCENARIOS

ENV_ID = "TwoTanks-Fault-v0"


def rollout(env: gym.Env, seed: int | None, n_steps: int, options=None, policy=None):
    obs, info = env.reset(seed=seed, options=options)
    observations, infos, rewards = [obs], [info], []
    for k in range(n_steps):
        action = 0 if policy is None else policy(k, obs, info)
        obs, reward, terminated, truncated, info = env.step(action)
        observations.append(obs)
        infos.append(info)
        rewards.append(reward)
        if terminated or truncated:
            break
    return np.array(observations), infos, np.array(rewards)


# -- registration --------------------------------------------------------------------------------
def test_registered_with_time_limit_and_module_prefix():
    env = gym.make(f"fdi_gym:{ENV_ID}")
    assert env.spec.max_episode_steps == 5000
    assert isinstance(env.unwrapped, TwoTanksFaultEnv)


def test_importing_twice_does_not_warn():
    code = (
        "import warnings; warnings.simplefilter('error');"
        "import importlib, gymnasium as gym, fdi_gym; importlib.reload(fdi_gym);"
        f"gym.make('fdi_gym:{ENV_ID}')"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


# -- checkers ------------------------------------------------------------------------------------
@pytest.mark.parametrize("history", [1, 4])
def test_gymnasium_check_env_warnings_as_errors(history):
    env = gym.make(ENV_ID, history=history)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)


@pytest.mark.extras
def test_sb3_check_env():
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_checker.check_env(TwoTanksFaultEnv(history=3), warn=True)


# -- spaces --------------------------------------------------------------------------------------
def test_spaces_and_observation_bounds():
    env = gym.make(ENV_ID)
    assert env.action_space == gym.spaces.Discrete(16)
    space = env.observation_space
    assert space.dtype == np.float32 and space.shape == (8,)
    assert np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high))
    observations, _, _ = rollout(env, seed=3, n_steps=600,
                                 options={"scenario": "level1_bias_3sigma_t1000"})
    assert all(space.contains(o) for o in observations)
    np.testing.assert_array_equal(np.unique(observations[:, 2:]), [0.0, 1.0])


def test_history_stacks_the_last_samples_oldest_first():
    single = gym.make(ENV_ID)
    stacked = gym.make(ENV_ID, history=3)
    assert stacked.observation_space.shape == (24,)
    a, _, _ = rollout(single, seed=5, n_steps=10)
    b, _, _ = rollout(stacked, seed=5, n_steps=10)
    np.testing.assert_array_equal(b[0], np.tile(a[0], 3))  # padded with the first sample
    np.testing.assert_array_equal(b[1], np.concatenate([a[0], a[0], a[1]]))
    for k in range(2, 11):
        np.testing.assert_array_equal(b[k], np.concatenate(a[k - 2 : k + 1]))
    names = stacked.unwrapped.observation_names
    assert names[:2] == ("level1_m[t-2]", "level2_m[t-2]") and names[-1] == "V4"


# -- determinism and pickling --------------------------------------------------------------------
def test_same_seed_same_trajectory_for_a_whole_episode():
    first = rollout(gym.make(ENV_ID), seed=42, n_steps=5000)
    second = rollout(gym.make(ENV_ID), seed=42, n_steps=5000)
    assert len(first[0]) == 5001
    np.testing.assert_array_equal(first[0], second[0])
    assert first[1] == second[1]
    np.testing.assert_array_equal(first[2], second[2])
    other = rollout(gym.make(ENV_ID), seed=43, n_steps=50)
    assert not np.array_equal(first[0][:51], other[0])


def test_reseeding_the_same_env_repeats_the_episode():
    env = gym.make(ENV_ID)
    first = rollout(env, seed=7, n_steps=700)
    rollout(env, seed=None, n_steps=100)
    again = rollout(env, seed=7, n_steps=700)
    np.testing.assert_array_equal(first[0], again[0])
    assert first[1] == again[1]


def test_pickled_env_continues_identically():
    env = gym.make(ENV_ID)
    env.reset(seed=11, options={"scenario": "V3_stuck_at_0_t300"})
    for _ in range(250):
        env.step(0)
    clone = pickle.loads(pickle.dumps(env))
    for action in [0, 7, 0, 3] * 100:
        a = env.step(action)
        b = clone.step(action)
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1:] == b[1:]


# -- scenarios and options -----------------------------------------------------------------------
def test_named_scenario_and_unknown_name():
    env = gym.make(ENV_ID)
    _, info = env.reset(seed=0, options={"scenario": "level2_bias_0.8sigma_t2000"})
    assert info["scenario"] == "level2_bias_0.8sigma_t2000"
    assert info["fault_name"] == "level2_bias" and info["onset_step"] == 2000
    assert info["magnitude"] == 0.8 and info["active_fault_class"] == 0
    with pytest.raises(ValueError, match=r"unknown scenario 'no_such'.*valid scenarios are:.*"
                                         r"level1_bias_0\.5sigma_t1000.*nominal"):
        env.reset(options={"scenario": "no_such"})


def test_unknown_option_keys_are_ignored():
    env = gym.make(ENV_ID)
    a, _, _ = rollout(env, seed=1, n_steps=20)
    b, _, _ = rollout(env, seed=1, n_steps=20, options={"colour": "blue"})
    np.testing.assert_array_equal(a, b)


def test_scenario_object_option():
    env = gym.make(ENV_ID)
    _, info = env.reset(seed=0, options={"scenario": Scenario("custom", 2, 123, 2.5)})
    assert (info["scenario"], info["fault_class"], info["onset_step"]) == ("custom", 2, 123)
    with pytest.raises(ValueError, match=r"fault_class must be in 0\.\.15"):
        env.reset(options={"scenario": Scenario("bad", 99, 10)})
    with pytest.raises(ValueError, match="options\\['scenario'\\] must be a scenario name"):
        env.reset(options={"scenario": 3})


def test_every_paper_cell_is_a_named_scenario():
    env = gym.make(ENV_ID).unwrapped
    assert len(PAPER_SCENARIOS) == 40
    for name in PAPER_SCENARIOS:
        scenario = env.catalogue.scenario(name)
        assert scenario.fault_class in range(1, 11)
        assert scenario.onset_step in (300, 500, 1000, 2000, 3000)


def test_random_draws_cover_classes_onsets_and_nominal_share():
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=0)
    classes, onsets, n = [], [], 3000
    for _ in range(n):
        scenario = env.catalogue.draw(env.np_random, env.nominal_probability)
        classes.append(scenario.fault_class)
        if scenario.fault_class:
            onsets.append(scenario.onset_step)
    classes = np.array(classes)
    assert set(classes) == set(range(16))
    share = np.mean(classes == 0)
    assert abs(share - 0.2) < 4 * np.sqrt(0.2 * 0.8 / n)
    assert min(onsets) >= 300 and max(onsets) <= 3000


# -- info and reward -----------------------------------------------------------------------------
def test_info_has_the_same_keys_and_types_always():
    env = gym.make(ENV_ID)
    for seed in range(6):
        _, infos, _ = rollout(env, seed=seed, n_steps=40)
        for info in infos:
            assert list(info) == list(INFO_KEYS)
            for key, kind in INFO_KEYS.items():
                assert type(info[key]) is kind, (key, type(info[key]))


def test_ground_truth_switches_at_the_onset_and_rewards_follow_it():
    env = gym.make(ENV_ID)

    def oracle(k, obs, info):
        return info["active_fault_class"]

    _, infos, rewards = rollout(env, seed=0, n_steps=400,
                                options={"scenario": "P1_stuck_at_1_t300"}, policy=oracle)
    active = [i["active_fault_class"] for i in infos]
    assert active[299] == 0 and active[300] == 4 and set(active[300:]) == {4}
    assert [i["step"] for i in infos] == list(range(401))
    np.testing.assert_array_equal(rewards, 0.0 * (np.arange(400) < 300) + (np.arange(400) >= 300))
    _, _, always = rollout(env, seed=0, n_steps=400, options={"scenario": "P1_stuck_at_1_t300"},
                           policy=lambda k, o, i: 3)
    assert set(always[:300]) == {-1.0} and set(always[300:]) == {0.5}
    _, _, never = rollout(env, seed=0, n_steps=400, options={"scenario": "P1_stuck_at_1_t300"})
    assert set(never) == {0.0}
    env.reset(seed=0)
    assert type(env.step(3)[1]) is float


def test_episode_is_truncated_after_5000_steps_never_terminated():
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    flags = [env.step(0)[2:4] for _ in range(5000)]
    assert flags[-1] == (False, True)
    assert all(f == (False, False) for f in flags[:-1])
    assert all(type(t) is bool and type(u) is bool for t, u in flags)


# -- faults act as documented --------------------------------------------------------------------
def test_sensor_bias_shifts_the_reading_by_its_size_at_the_onset():
    env = gym.make(ENV_ID)
    clean, _, _ = rollout(env, seed=9, n_steps=1000, options={"scenario": "nominal"})
    biased, _, _ = rollout(env, seed=9, n_steps=1000,
                           options={"scenario": "level1_bias_3sigma_t1000"})
    np.testing.assert_array_equal(clean[:1000], biased[:1000])
    assert biased[1000, 0] - clean[1000, 0] == pytest.approx(0.03, abs=1e-6)
    assert biased[1000, 1] == clean[1000, 1]


def test_frozen_sensor_repeats_its_last_reading():
    observations, _, _ = rollout(gym.make(ENV_ID), seed=2, n_steps=1200,
                                 options={"scenario": "level2_frozen_t1000"})
    assert len(set(observations[999:, 1].tolist())) == 1
    assert len(set(observations[900:999, 1].tolist())) > 50


def test_stuck_actuator_changes_the_levels_not_the_commands_before_the_onset():
    clean, _, _ = rollout(gym.make(ENV_ID), seed=4, n_steps=800, options={"scenario": "nominal"})
    stuck, _, _ = rollout(gym.make(ENV_ID), seed=4, n_steps=800,
                          options={"scenario": "V3_stuck_at_0_t300"})
    np.testing.assert_array_equal(clean[:301], stuck[:301])
    assert np.abs(clean[301:, :2] - stuck[301:, :2]).max() > 0.05


def test_leak_drains_tank1_faster():
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=0, options={"scenario": "tank1_leak_0.3A_t1000"})
    for _ in range(1000):
        env.step(0)
    physical = env._sim.injector.parameters(env.plant._nominal, np.array([1000]))
    assert physical[0, 2] == pytest.approx(0.3 * env.plant.parameters.pipe_section_m2)


# -- bad input -----------------------------------------------------------------------------------
@pytest.mark.parametrize("action", [16, -1, 1.5, "1", np.array([1, 2]), None])
def test_invalid_action_names_the_allowed_range(action):
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"0\.\.15"):
        env.step(action)


def test_valid_action_forms():
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=0)
    for action in (0, np.int64(3), np.array(15), np.array([2])):
        env.step(action)


def test_step_before_reset_is_refused():
    with pytest.raises(gym.error.ResetNeeded):
        TwoTanksFaultEnv().step(0)


def test_bad_kwargs_name_the_problem():
    with pytest.raises(TypeError, match=r"unknown keyword argument\(s\) \['pipe_area'\].*"
                                        r"pipe_section_m2"):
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
