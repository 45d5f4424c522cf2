"""DCMotor-Fault-v1 specifics: spaces, scenarios, open loop, faults (see test_env_contract)."""

from __future__ import annotations

import itertools

import gymnasium as gym
import numpy as np
import pytest
from helpers import rollout

from fdi_gym.envs import DCMotorFaultEnv, DCMotorFaultVectorEnv
from fdi_gym.envs.base import INFO_KEYS
from fdi_gym.faults import Scenario
from fdi_gym.faults.dc_motor import PAPER_FAULTS, PAPER_SCENARIOS
from fdi_gym.plants.dc_motor import RPM_PER_RAD_S

ENV_ID = "DCMotor-Fault-v1"
PAPER_ID = "DCMotor-Fault-Paper-v1"
I_M, I_G, TACH, REF, C_M = range(5)


# -- checkers ------------------------------------------------------------------------------------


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
        "motor_current_A",
        "generator_current_A",
        "tachometer_V",
        "speed_reference_rpm",
        "control_signal_V",
    )
    # The dropout fault makes the loop's biggest swings (C_m saturates at the +-10 V of the
    # control interface).
    scenario = Scenario("dropout_early", 12, 1100)
    observations, _, _ = rollout(env, seed=3, n_steps=1600, options={"scenario": scenario})
    assert all(space.contains(o) for o in observations)
    assert observations[:, C_M].max() == np.float32(10.0)


# -- scenarios and options -----------------------------------------------------------------------
def test_paper_faults_are_named_scenarios_with_onset_2000_in_paper_order():
    env = DCMotorFaultEnv()
    paper = DCMotorFaultEnv(variation="paper")
    assert PAPER_SCENARIOS == ("f11", "f12", "f13", "f14", "f15", "f16", "f21", "f22", "f23", "f24")
    sizes = [+0.25, -0.25, +0.10, -0.10, +0.05, -0.05, +0.40, -0.40, +0.20, -0.20]
    for class_id, (name, size) in enumerate(zip(PAPER_SCENARIOS, sizes, strict=True), start=1):
        scenario = env.catalogue.scenario(name)
        assert (scenario.fault_class, scenario.onset_step, scenario.magnitude) == (
            class_id,
            2000,
            size,
        )
        assert env.catalogue.class_names[class_id].startswith(name + "_")
        # Drawn sizes: the paper's in paper mode, a band around it in realistic mode.
        assert paper.catalogue.fault_class(class_id).magnitude_range == (size, size)
        low, high = env.catalogue.fault_class(class_id).magnitude_range
        assert low < size <= high if size > 0 else low <= size < high
        assert (low > 0) == (size > 0)
    assert [change for _, _, change in PAPER_FAULTS] == sizes
    # The bands of one signal and sign tile 2-25 % (tachometer) and 10-40 % (torque).
    for first, last, edges in ((1, 6, (0.02, 0.25)), (7, 10, (0.10, 0.40))):
        bands = sorted(
            env.catalogue.fault_class(c).magnitude_range
            for c in range(first, last + 1)
            if env.catalogue.fault_class(c).magnitude_range[0] > 0
        )
        assert bands[0][0] == pytest.approx(edges[0]) and bands[-1][1] == pytest.approx(edges[1])
        for (_, high), (low, _) in itertools.pairwise(bands):
            assert high == low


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
    # Step 0: the paper mode's motor at rest in both modes, so the sensor readings (noise
    # only) agree.
    paper = gym.make(PAPER_ID)
    closed, _, _ = rollout(paper, seed=2, n_steps=300)
    opened, _, _ = rollout(paper, seed=2, n_steps=300, options={"mode": "open_loop"})
    np.testing.assert_array_equal(opened[0, : TACH + 1], closed[0, : TACH + 1])


# -- faults act as documented (closed-loop physics) ----------------------------------------------
def steady_means(scenario, seed=0, n_steps=2600):
    """Mean observation over the settled fault-free window 1500-1999 and the settled faulty
    window 2300-2599 (the loop has settled 300 steps = 3 s after the onset), paper mode (fixed
    set point, zero load)."""
    env = gym.make(PAPER_ID)
    observations, _, _ = rollout(env, seed=seed, n_steps=n_steps, options={"scenario": scenario})
    speed_rpm = env.unwrapped._sim.state_of("speed_rad_s")[0] * RPM_PER_RAD_S
    return observations[1500:2000].mean(axis=0), observations[2300:].mean(axis=0), speed_rpm


@pytest.mark.parametrize(("scenario", "gain"), [("f11", 1.25), ("f12", 0.75)])
def test_tachometer_fault_moves_the_true_speed_the_tachometer_keeps_the_reference(scenario, gain):
    before, after, speed_rpm = steady_means(scenario)
    # The loop drives the *reported* speed back to 2000 rpm, so the true speed goes to
    # 2000 / gain; the current that holds it follows the friction at that speed.
    env = gym.make(PAPER_ID).unwrapped
    plant = env.plant
    holding = [
        plant.holding_current(rpm / RPM_PER_RAD_S, plant.nominal_parameter_values)
        for rpm in (2000.0, 2000.0 / gain)
    ]
    assert after[TACH] == pytest.approx(before[TACH], abs=0.02)
    assert speed_rpm == pytest.approx(2000.0 / gain, abs=30.0)
    assert after[I_M] / before[I_M] == pytest.approx(holding[1] / holding[0], rel=0.03)
    assert abs(after[I_G]) < 0.002  # zero load in paper mode


@pytest.mark.parametrize(("scenario", "gain"), [("f21", 1.4), ("f22", 0.6)])
def test_torque_fault_raises_or_lowers_the_current_at_the_same_speed(scenario, gain):
    before, after, speed_rpm = steady_means(scenario)
    # Same speed, same friction: the commanded current (C_m) scales with 1 / torque gain
    # (-29 % / +67 % for the 40 % faults: what the current drive makes of patan2007's faults).
    assert after[I_M] / before[I_M] == pytest.approx(1.0 / gain, rel=0.03)
    assert after[C_M] / before[C_M] == pytest.approx(1.0 / gain, rel=0.03)
    assert speed_rpm == pytest.approx(2000.0, abs=30.0)


def test_fault_free_prefix_is_identical_to_nominal():
    nominal, _, _ = rollout(gym.make(ENV_ID), seed=4, n_steps=700, options={"scenario": "nominal"})
    faulty, _, _ = rollout(
        gym.make(ENV_ID),
        seed=4,
        n_steps=700,
        options={"scenario": Scenario("f22_early", 8, 500, -0.4)},
    )
    # A process fault at step 500 first shows in the observation of step 501.
    np.testing.assert_array_equal(nominal[:501], faulty[:501])
    assert not np.array_equal(nominal[501:], faulty[501:])


def test_tachometer_dropout_reads_zero_for_3_of_every_200_steps():
    observations, _, _ = rollout(
        gym.make(ENV_ID), seed=1, n_steps=800, options={"scenario": Scenario("d", 12, 300)}
    )
    dropped = np.flatnonzero(observations[:, TACH] == 0.0)
    expected = [s for start in (300, 500, 700) for s in range(start, start + 3)]
    np.testing.assert_array_equal(dropped, expected)


def test_torque_constant_drift_reaches_its_size_at_the_horizon():
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=0, options={"scenario": "torque_constant_drift_0.3_t2000"})
    km = env.plant.parameters.torque_constant_nm_per_amp
    for step, loss in ((1999, 0.0), (2000, 0.0), (3000, 0.15), (4000, 0.3)):
        physical = env._sim.faults.parameters(env.plant.nominal_parameter_values, step)
        assert physical[0, 1] == pytest.approx(km * (1 - loss), rel=1e-12)


# -- bad input -----------------------------------------------------------------------------------


def test_bad_kwargs_name_the_problem():
    with pytest.raises(
        TypeError,
        match=r"unknown keyword argument\(s\) \['inductance'\].*"
        r"armature_resistance_ohm",
    ):
        gym.make(ENV_ID, inductance=1e-3)
    with pytest.raises(ValueError, match="history must be an int >= 1"):
        gym.make(ENV_ID, history=0)
    with pytest.raises(ValueError, match="nominal_probability must be in"):
        gym.make(ENV_ID, nominal_probability=-0.1)
    with pytest.raises(ValueError, match="armature_resistance_ohm must be a finite number > 0"):
        gym.make(ENV_ID, armature_resistance_ohm=0.0)
    with pytest.raises(ValueError, match=r"fault_class must be in 0\.\.12"):
        gym.make(ENV_ID).reset(options={"scenario": Scenario("bad", 13, 10)})
    with pytest.raises(ValueError, match=r"variation must be one of \['realistic', 'paper'\]"):
        gym.make(ENV_ID, variation="exact")


def test_plant_parameters_are_kwargs():
    env = gym.make(
        ENV_ID, reference_noise_std_rpm=0.0, brake_current_range_a=(0.1, 0.1), variation="paper"
    )
    assert env.unwrapped.plant.parameters.brake_current_range_a == (0.1, 0.1)
    observations, _, _ = rollout(env, seed=0, n_steps=200)
    np.testing.assert_array_equal(observations[150:, REF], 2000.0)


def test_the_paper_variant_is_registered_and_is_the_kwarg():
    registered, _, _ = rollout(gym.make(PAPER_ID), seed=5, n_steps=300)
    kwarg, _, _ = rollout(gym.make(ENV_ID, variation="paper"), seed=5, n_steps=300)
    realistic, _, _ = rollout(gym.make(ENV_ID), seed=5, n_steps=300)
    np.testing.assert_array_equal(registered, kwarg)
    assert not np.array_equal(registered, realistic)
    assert gym.make(PAPER_ID).unwrapped.plant.parameters.variation == "paper"
