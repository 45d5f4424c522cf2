"""The DCMotor-Fault-v0 env contract (same as TwoTanks-Fault-v0) and its faults."""

from __future__ import annotations

import pickle
import re
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import fdi_gym  # registers the envs
from fdi_gym.envs.base import INFO_KEYS, FaultDetectionEnv
from fdi_gym.envs.dc_motor import DCMotorFaultEnv, DCMotorFaultVectorEnv
from fdi_gym.envs.two_tanks import TwoTanksFaultEnv
from fdi_gym.faults import Scenario
from fdi_gym.faults.dc_motor import PAPER_FAULTS, PAPER_SCENARIOS
from fdi_gym.plants.dc_motor import RPM_PER_RAD_S

ENV_ID = "DCMotor-Fault-v0"
I_M, I_G, TACH, REF, C_M = range(5)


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


# -- registration and structure ------------------------------------------------------------------
def test_registered_with_time_limit_and_module_prefix():
    env = gym.make(f"fdi_gym:{ENV_ID}")
    assert env.spec.max_episode_steps == 5000
    assert isinstance(env.unwrapped, DCMotorFaultEnv)
    assert fdi_gym.ENV_SPECS[ENV_ID] == ("fdi_gym.envs.dc_motor:DCMotorFaultEnv", 5000)


def test_shares_the_env_base_with_the_two_tanks_and_overrides_nothing_of_the_contract():
    assert DCMotorFaultEnv.__mro__[1] is FaultDetectionEnv
    for method in ("reset", "step", "_info", "_check_action", "_choose_scenario"):
        assert method not in vars(DCMotorFaultEnv)
        assert getattr(DCMotorFaultEnv, method) is getattr(TwoTanksFaultEnv, method)


def test_docstring_has_the_gymnasium_sections():
    doc = DCMotorFaultEnv.__doc__
    sections = re.findall(r"^    ## (.+)$", doc, flags=re.MULTILINE)
    assert sections == [
        "Description", "Action Space", "Observation Space", "Rewards", "Starting State",
        "Episode End", "Faults", "Metrics", "Arguments", "Version History",
    ]  # fmt: skip
    # Every class the catalogue defines appears in the Faults table under its id.
    env = DCMotorFaultEnv()
    for class_id, name in enumerate(env.catalogue.class_names):
        assert f"| {class_id} | {name} |" in doc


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
        sb3_checker.check_env(DCMotorFaultEnv(history=3), warn=True)


def test_native_vector_env_equals_sync_vector_env_across_autoresets():
    num_envs, max_steps, n_steps = 3, 40, 130  # three autoresets per sub-env
    rng = np.random.default_rng(0)
    actions = rng.integers(0, 13, size=(n_steps, num_envs))
    actions[rng.random((n_steps, num_envs)) < 0.7] = 0
    sync = gym.make_vec(ENV_ID, num_envs, vectorization_mode="sync", max_episode_steps=max_steps)
    native = DCMotorFaultVectorEnv(num_envs, max_episode_steps=max_steps)
    for env in (sync, native):
        env.reset(seed=11)
    results = [[sync.step(a), native.step(a)] for a in actions]
    for want, got in results:
        for w, g in zip(want[:4], got[:4], strict=True):
            assert w.dtype == g.dtype
            np.testing.assert_array_equal(g, w)
        for key in INFO_KEYS:
            np.testing.assert_array_equal(got[4][key], want[4][key])
    assert sum(step[1][3].sum() for step in results) == num_envs * (n_steps // (max_steps + 1))


# -- spaces --------------------------------------------------------------------------------------
def test_spaces_and_observation_bounds():
    env = gym.make(ENV_ID)
    assert env.action_space == gym.spaces.Discrete(13)
    space = env.observation_space
    assert space.dtype == np.float32 and space.shape == (5,)
    assert np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high))
    assert env.unwrapped.observation_names == (
        "motor_current_A", "generator_current_A", "tachometer_V", "speed_reference_rpm",
        "control_signal_V",
    )  # fmt: skip
    # The dropout fault makes the loop's biggest swings (C_m saturates at 24 V).
    scenario = Scenario("dropout_early", 12, 300)
    observations, _, _ = rollout(env, seed=3, n_steps=800, options={"scenario": scenario})
    assert all(space.contains(o) for o in observations)
    assert observations[:, C_M].max() == np.float32(24.0)


def test_history_stacks_the_last_samples_oldest_first():
    a, _, _ = rollout(gym.make(ENV_ID), seed=5, n_steps=10)
    stacked = gym.make(ENV_ID, history=3)
    b, _, _ = rollout(stacked, seed=5, n_steps=10)
    assert stacked.observation_space.shape == (15,)
    np.testing.assert_array_equal(b[0], np.tile(a[0], 3))
    for k in range(2, 11):
        np.testing.assert_array_equal(b[k], np.concatenate(a[k - 2 : k + 1]))
    names = stacked.unwrapped.observation_names
    assert names[0] == "motor_current_A[t-2]" and names[-1] == "control_signal_V"


# -- determinism and pickling --------------------------------------------------------------------
def test_same_seed_same_trajectory():
    first = rollout(gym.make(ENV_ID), seed=42, n_steps=2500)
    second = rollout(gym.make(ENV_ID), seed=42, n_steps=2500)
    np.testing.assert_array_equal(first[0], second[0])
    assert first[1] == second[1]
    np.testing.assert_array_equal(first[2], second[2])
    other = rollout(gym.make(ENV_ID), seed=43, n_steps=50)
    assert not np.array_equal(first[0][:51], other[0])


def test_reseeding_the_same_env_repeats_the_episode():
    env = gym.make(ENV_ID)
    first = rollout(env, seed=7, n_steps=300, options={"scenario": "f22"})
    rollout(env, seed=None, n_steps=100)
    again = rollout(env, seed=7, n_steps=300, options={"scenario": "f22"})
    np.testing.assert_array_equal(first[0], again[0])
    assert first[1] == again[1]


def test_pickled_env_continues_identically():
    env = gym.make(ENV_ID)
    env.reset(seed=11, options={"scenario": Scenario("early_f12", 2, 300, -0.25)})
    for _ in range(250):
        env.step(0)
    clone = pickle.loads(pickle.dumps(env))
    for action in [0, 7, 0, 3] * 50:
        a = env.step(action)
        b = clone.step(action)
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1:] == b[1:]


# -- scenarios and options -----------------------------------------------------------------------
def test_paper_faults_are_named_scenarios_with_onset_2000_in_paper_order():
    env = DCMotorFaultEnv()
    assert PAPER_SCENARIOS == ("f11", "f12", "f13", "f14", "f15", "f16", "f21", "f22", "f23", "f24")
    sizes = [+0.25, -0.25, +0.10, -0.10, +0.05, -0.05, +0.40, -0.40, +0.20, -0.20]
    for class_id, (name, size) in enumerate(zip(PAPER_SCENARIOS, sizes, strict=True), start=1):
        scenario = env.catalogue.scenario(name)
        assert (scenario.fault_class, scenario.onset_step, scenario.magnitude) == (
            class_id, 2000, size
        )  # fmt: skip
        assert env.catalogue.class_names[class_id].startswith(name + "_")
    assert [change for _, _, change in PAPER_FAULTS] == sizes


def test_named_scenario_and_unknown_name():
    env = gym.make(ENV_ID)
    _, info = env.reset(seed=0, options={"scenario": "f24"})
    assert info["scenario"] == "f24" and info["fault_name"] == "f24_torque_minus20pct"
    assert info["onset_step"] == 2000 and info["magnitude"] == -0.2
    assert info["active_fault_class"] == 0
    with pytest.raises(ValueError, match=r"unknown scenario 'f17'.*valid scenarios are:.*f11"):
        env.reset(options={"scenario": "f17"})


def test_unknown_option_keys_are_ignored_and_bad_mode_is_refused():
    env = gym.make(ENV_ID)
    a, _, _ = rollout(env, seed=1, n_steps=20)
    b, _, _ = rollout(env, seed=1, n_steps=20, options={"colour": "blue", "mode": "closed_loop"})
    np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match=r"options\['mode'\] must be one of \['closed_loop', "):
        env.reset(options={"mode": "open"})


def test_open_loop_mode_applies_eq27_and_same_noise_stream():
    env = gym.make(ENV_ID)
    closed, _, _ = rollout(env, seed=2, n_steps=300)
    opened, _, _ = rollout(env, seed=2, n_steps=300, options={"mode": "open_loop"})
    k = np.arange(301)
    expected = (
        3 * np.sin(2 * np.pi * 0.017 * k)
        + 3 * np.sin(2 * np.pi * 0.011 * k - np.pi / 7)
        + 3 * np.sin(2 * np.pi * 0.003 * k + np.pi / 3)
    )
    np.testing.assert_allclose(opened[:, C_M], expected, atol=1e-6)
    assert np.all(opened[:, REF] == 0.0)
    # Step 0: motor at rest in both modes, so the sensor readings (noise only) agree.
    np.testing.assert_array_equal(opened[0, : TACH + 1], closed[0, : TACH + 1])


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
    assert set(classes) == set(range(13))
    assert abs(np.mean(classes == 0) - 0.2) < 4 * np.sqrt(0.2 * 0.8 / n)
    assert min(onsets) >= 500 and max(onsets) <= 3000
    assert env.benchmark_zone.t_on == 200 and env.benchmark_zone.t_hor == 4999


# -- info and reward -----------------------------------------------------------------------------
def test_info_has_the_same_keys_and_types_always():
    env = gym.make(ENV_ID)
    for seed in range(4):
        _, infos, _ = rollout(env, seed=seed, n_steps=20)
        for info in infos:
            assert list(info) == list(INFO_KEYS)
            for key, kind in INFO_KEYS.items():
                assert type(info[key]) is kind, (key, type(info[key]))


def test_ground_truth_switches_at_the_onset_and_rewards_follow_it():
    env = gym.make(ENV_ID)
    scenario = Scenario("f21_early", 7, 300, 0.4)

    def oracle(k, obs, info):
        return info["active_fault_class"]

    _, infos, rewards = rollout(env, seed=0, n_steps=400, options={"scenario": scenario},
                                policy=oracle)  # fmt: skip
    active = [i["active_fault_class"] for i in infos]
    assert active[299] == 0 and active[300] == 7 and set(active[300:]) == {7}
    np.testing.assert_array_equal(rewards, (np.arange(400) >= 300).astype(float))
    _, _, wrong = rollout(env, seed=0, n_steps=400, options={"scenario": scenario},
                          policy=lambda k, o, i: 8)  # fmt: skip
    assert set(wrong[:300]) == {-1.0} and set(wrong[300:]) == {0.5}


def test_episode_is_truncated_after_5000_steps_never_terminated():
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    flags = [env.step(0)[2:4] for _ in range(5000)]
    assert flags[-1] == (False, True)
    assert all(f == (False, False) for f in flags[:-1])


# -- faults act as documented (closed-loop physics) ----------------------------------------------
def steady_means(scenario, seed=0, n_steps=2600):
    """Mean observation over the settled fault-free window 1500-1999 and the settled faulty
    window 2300-2599 (the loop has settled 300 steps = 3 s after the onset)."""
    env = gym.make(ENV_ID)
    observations, _, _ = rollout(env, seed=seed, n_steps=n_steps, options={"scenario": scenario})
    speed_rpm = env.unwrapped._sim.state["speed_rad_s"][0] * RPM_PER_RAD_S
    return observations[1500:2000].mean(axis=0), observations[2300:].mean(axis=0), speed_rpm


@pytest.mark.parametrize(("scenario", "gain"), [("f11", 1.25), ("f12", 0.75)])
def test_tachometer_fault_moves_the_true_speed_the_tachometer_keeps_the_reference(scenario, gain):
    before, after, speed_rpm = steady_means(scenario)
    # The loop drives the *reported* speed back to 2000 rpm, so the true speed goes to
    # 2000 / gain; the generator current, proportional to the true speed, shows it.
    assert after[TACH] == pytest.approx(before[TACH], abs=0.02)
    assert speed_rpm == pytest.approx(2000.0 / gain, abs=30.0)
    assert after[I_G] / before[I_G] == pytest.approx(1.0 / gain, rel=0.02)


@pytest.mark.parametrize(("scenario", "gain"), [("f21", 1.4), ("f22", 0.6)])
def test_torque_fault_raises_or_lowers_the_current_at_the_same_speed(scenario, gain):
    before, after, speed_rpm = steady_means(scenario)
    # Same speed, same load torque: the motor current scales with 1 / torque gain.
    assert after[I_M] / before[I_M] == pytest.approx(1.0 / gain, rel=0.03)
    assert after[I_G] == pytest.approx(before[I_G], abs=0.002)
    assert speed_rpm == pytest.approx(2000.0, abs=30.0)


def test_fault_free_prefix_is_identical_to_nominal():
    nominal, _, _ = rollout(gym.make(ENV_ID), seed=4, n_steps=700, options={"scenario": "nominal"})
    faulty, _, _ = rollout(gym.make(ENV_ID), seed=4, n_steps=700,
                           options={"scenario": Scenario("f22_early", 8, 500, -0.4)})  # fmt: skip
    # A process fault at step 500 first shows in the observation of step 501.
    np.testing.assert_array_equal(nominal[:501], faulty[:501])
    assert not np.array_equal(nominal[501:], faulty[501:])


def test_tachometer_dropout_reads_zero_for_3_of_every_200_steps():
    observations, _, _ = rollout(gym.make(ENV_ID), seed=1, n_steps=800,
                                 options={"scenario": Scenario("d", 12, 300)})  # fmt: skip
    dropped = np.flatnonzero(observations[:, TACH] == 0.0)
    expected = [s for start in (300, 500, 700) for s in range(start, start + 3)]
    np.testing.assert_array_equal(dropped, expected)


def test_torque_constant_drift_reaches_its_size_at_the_horizon():
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=0, options={"scenario": "torque_constant_drift_0.3_t2000"})
    km = env.plant.parameters.torque_constant_nm_per_amp
    for step, loss in ((1999, 0.0), (2000, 0.0), (3000, 0.15), (4000, 0.3)):
        physical = env._sim.injector.parameters(env.plant._nominal, np.array([step]))
        assert physical[0, 1] == pytest.approx(km * (1 - loss), rel=1e-12)


# -- bad input -----------------------------------------------------------------------------------
@pytest.mark.parametrize("action", [13, -1, 1.5, "1", np.array([1, 2]), None])
def test_invalid_action_names_the_allowed_range(action):
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"0\.\.12"):
        env.step(action)


def test_step_before_reset_is_refused():
    with pytest.raises(gym.error.ResetNeeded):
        DCMotorFaultEnv().step(0)


def test_bad_kwargs_name_the_problem():
    with pytest.raises(TypeError, match=r"unknown keyword argument\(s\) \['inductance'\].*"
                                        r"armature_inductance_henry"):  # fmt: skip
        gym.make(ENV_ID, inductance=1e-3)
    with pytest.raises(ValueError, match="history must be an int >= 1"):
        gym.make(ENV_ID, history=0)
    with pytest.raises(ValueError, match="nominal_probability must be in"):
        gym.make(ENV_ID, nominal_probability=-0.1)
    with pytest.raises(ValueError, match="armature_resistance_ohm must be a finite number > 0"):
        gym.make(ENV_ID, armature_resistance_ohm=0.0)
    with pytest.raises(ValueError, match=r"fault_class must be in 0\.\.12"):
        gym.make(ENV_ID).reset(options={"scenario": Scenario("bad", 13, 10)})


def test_plant_parameters_are_kwargs():
    env = gym.make(ENV_ID, reference_noise_std_rpm=0.0, generator_load_ohm=50.0)
    assert env.unwrapped.plant.parameters.generator_load_ohm == 50.0
    observations, _, _ = rollout(env, seed=0, n_steps=200)
    np.testing.assert_array_equal(observations[150:, REF], 2000.0)
