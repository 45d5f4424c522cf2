"""The DTS200 three-tank plant: Torricelli flows and mass balance, the controlled steady state in
closed form, RK4 convergence, the PI loops (settling, saturation, anti-windup), the per-episode
rig and start, the exogenous stream, and bad parameters."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import fdi_gym  # noqa: F401  (registers the envs)
from fdi_gym.plants.three_tanks import (
    EXOGENOUS,
    PARAMETERS,
    ThreeTanksParameters,
    ThreeTanksPlant,
    _pi,
)

PLANT = ThreeTanksPlant()
P = PLANT.parameters
NOMINAL = PLANT.nominal_parameter_values
G = P.gravity_m_s2


def parameters(**changes: float) -> np.ndarray:
    values = NOMINAL.copy()
    for name, value in changes.items():
        values[PARAMETERS.index(name)] = value
    return values


def test_flows_are_torricelli_with_the_published_coefficients():
    # Only the pipe T1 -> T3 carries flow (h3 = h2 = 0, T2 empty): dh1/dt = -Q13 / A.
    rate = PLANT.level_rate([[0.4, 0.0, 0.0]], [[0.0, 0.0]], NOMINAL)[0]
    q13 = 0.46 * 5e-5 * math.sqrt(2 * G * 0.4)
    np.testing.assert_allclose(rate, [-q13 / 0.0154, 0.0, q13 / 0.0154], rtol=1e-12)
    # Flow runs downhill both ways: T2 above T3 (= T1) sends water back through the pipe T3 - T2.
    rate = PLANT.level_rate([[0.1, 0.3, 0.1]], [[0.0, 0.0]], NOMINAL)[0]
    q23 = 0.45 * 5e-5 * math.sqrt(2 * G * 0.2)
    q20 = 0.60 * 5e-5 * math.sqrt(2 * G * 0.3)
    np.testing.assert_allclose(rate, [0.0, (-q23 - q20) / 0.0154, q23 / 0.0154], rtol=1e-12)
    # A leak of section a drains a_L sqrt(2 g h); the pumps add their inflow.
    leaky = parameters(leak_section_tank3_m2=1e-6)
    rate = PLANT.level_rate([[0.25, 0.0, 0.25]], [[2e-5, 3e-5]], leaky)[0]
    q3 = 0.45 * 5e-5 * math.sqrt(2 * G * 0.25)
    leak = 1e-6 * math.sqrt(2 * G * 0.25)
    np.testing.assert_allclose(
        rate, [2e-5 / 0.0154, (3e-5 + q3) / 0.0154, (-q3 - leak) / 0.0154], rtol=1e-12
    )


def test_the_volume_balance_closes_at_random_states_with_leaks():
    rng = np.random.default_rng(0)
    n = 500
    level = rng.uniform(0.0, 0.62, (n, 3))
    inflow = rng.uniform(0.0, 1e-4, (n, 2))
    physical = np.tile(NOMINAL, (n, 1))
    for column in ("leak_section_tank1_m2", "leak_section_tank2_m2", "leak_section_tank3_m2"):
        physical[:, PARAMETERS.index(column)] = rng.uniform(0.0, 5e-6, n)
    sections = physical[:, [PARAMETERS.index(f"tank{i}_section_m2") for i in (1, 2, 3)]]
    sections *= rng.uniform(0.99, 1.01, (n, 3))
    physical[:, [PARAMETERS.index(f"tank{i}_section_m2") for i in (1, 2, 3)]] = sections
    rate = PLANT.level_rate(level, inflow, physical)
    root = np.sqrt(2 * G * level)
    leaks = sum(
        physical[:, PARAMETERS.index(f"leak_section_tank{i}_m2")] * root[:, i - 1]
        for i in (1, 2, 3)
    )
    outflow = 0.60 * 5e-5 * root[:, 1]
    np.testing.assert_allclose(
        (sections * rate).sum(axis=1), inflow.sum(axis=1) - outflow - leaks, rtol=1e-9, atol=1e-18
    )


def test_steady_state_is_the_closed_form_equilibrium_of_random_rigs():
    rng = np.random.default_rng(1)
    for _ in range(20):
        rig = PLANT.episode_parameters(rng)
        levels, commands = PLANT.steady_state(rig)
        assert levels[0] == P.setpoint_level1_m and levels[1] == P.setpoint_level2_m
        assert P.setpoint_level2_m < levels[2] < P.setpoint_level1_m
        gains = rig[[PARAMETERS.index("pump1_gain"), PARAMETERS.index("pump2_gain")]]
        rate = PLANT.level_rate(levels[None], (gains * commands)[None], rig)[0]
        np.testing.assert_allclose(rate, 0.0, atol=1e-15)
        assert (commands > 0).all() and (commands < P.pump_flow_max_m3_s).all()
    # The nominal rig: h3 = 0.353 m, pump flows 39 and 20 ml/s.
    levels, commands = PLANT.steady_state(NOMINAL)
    np.testing.assert_allclose(levels[2], 0.3533, atol=1e-4)
    np.testing.assert_allclose(commands, [3.90e-5, 2.04e-5], rtol=0.01)


def test_rk4_converges_and_the_default_substeps_are_accurate():
    rng = np.random.default_rng(2)
    level = rng.uniform(0.0, 0.62, (2000, 3))
    inflow = rng.uniform(0.0, 1e-4, (2000, 2))
    reference = PLANT.integrate(level, inflow, NOMINAL, n_substeps=256)
    # Anywhere in the tanks (near-equal levels, where sqrt is not smooth, included): within 1 %
    # of the level noise per sample at the default sub-steps.
    error = np.abs(PLANT.integrate(level, inflow, NOMINAL) - reference).max()
    assert P.n_substeps == 2 and error < 0.01 * P.level_noise_std_m
    # Around the operating point (smooth flows): fourth order.
    levels, commands = PLANT.steady_state(NOMINAL)
    near = levels + rng.uniform(-0.05, 0.05, (2000, 3))
    near_inflow = commands + rng.uniform(-2e-5, 2e-5, (2000, 2))
    exact = PLANT.integrate(near, near_inflow, NOMINAL, n_substeps=256)
    errors = [
        np.abs(PLANT.integrate(near, near_inflow, NOMINAL, n_substeps=n) - exact).max()
        for n in (1, 2)
    ]
    assert errors[0] / errors[1] > 12


def test_tanks_overflow_at_the_rim_and_stay_empty_without_inflow():
    full = PLANT.integrate(
        [[0.61, 0.0, 0.0]],
        [[1e-4, 0.0]],
        parameters(outflow_coefficient_13=0),
        duration_s=300.0,
        n_substeps=600,
    )
    assert full[0, 0] == P.tank_height_m
    empty = PLANT.integrate([[0.0, 0.0, 0.0]], [[0.0, 0.0]], NOMINAL, duration_s=100.0)
    assert (empty == 0.0).all()


def test_the_closed_loop_settles_at_the_steady_state_without_noise():
    env = gym.make("ThreeTanks-Fault-v0", level_noise_std_m=0.0, pump_disturbance_std_m3_s=0.0)
    observation, _ = env.reset(
        seed=3, options={"scenario": "nominal", "initial_level_m": (0.45, 0.25, 0.30)}
    )
    for _ in range(1500):
        observation, *_ = env.step(0)
    rig = env.unwrapped._sim.parameters[:, 0]
    levels, commands = env.unwrapped.plant.steady_state(rig)
    np.testing.assert_allclose(observation[:3], levels, atol=2e-5)
    np.testing.assert_allclose(observation[3:], commands, rtol=1e-3)


def test_pi_saturates_and_does_not_wind_up():
    kp, ki, top = P.proportional_gain_m2_s, P.integral_gain_m2_s2, P.pump_flow_max_m3_s
    command, integral = _pi(0.5, 9.9e-5, kp, ki, top)
    # Saturated high with a positive error: the output is clipped, the integrator frozen.
    assert command == top and integral == 9.9e-5
    # The error turns: the integrator moves again and the output leaves the saturation at once.
    command, integral = _pi(-0.01, integral, kp, ki, top)
    assert integral < 9.9e-5 and command < top
    command, integral = _pi(-0.5, 0.0, kp, ki, top)
    assert command == 0.0 and integral == 0.0
    command, integral = _pi(0.01, 1e-5, kp, ki, top)
    assert command == pytest.approx(kp * 0.01 + 1e-5)
    assert integral == pytest.approx(1e-5 + ki * 0.01)


def test_episode_rigs_spread_within_their_ranges_with_eight_draws_always():
    rng = np.random.default_rng(4)
    rigs = np.array([PLANT.episode_parameters(rng) for _ in range(4000)])
    relative = rigs / np.where(NOMINAL == 0, 1, NOMINAL)
    spreads = {
        "outflow_coefficient_13": 0.05,
        "outflow_coefficient_32": 0.05,
        "outflow_coefficient_20": 0.05,
        "pump1_gain": 0.03,
        "pump2_gain": 0.03,
        "tank1_section_m2": 0.01,
        "tank2_section_m2": 0.01,
        "tank3_section_m2": 0.01,
    }
    for name, spread in spreads.items():
        column = relative[:, PARAMETERS.index(name)]
        assert column.min() >= 1 - spread and column.max() <= 1 + spread
        assert column.min() < 1 - 0.9 * spread and column.max() > 1 + 0.9 * spread
    for leak in ("leak_section_tank1_m2", "leak_section_tank2_m2", "leak_section_tank3_m2"):
        assert (rigs[:, PARAMETERS.index(leak)] == 0).all()
    # A fixed rig (spreads 0) takes the same draws, so the rest of the episode is unchanged.
    fixed = ThreeTanksPlant(
        ThreeTanksParameters(coefficient_spread=0.0, pump_gain_spread=0.0, section_spread=0.0)
    )
    a, b = np.random.default_rng(5), np.random.default_rng(5)
    np.testing.assert_array_equal(fixed.episode_parameters(a), NOMINAL)
    PLANT.episode_parameters(b)
    assert a.random() == b.random()


def test_initial_state_is_near_the_episode_steady_state_and_options_are_checked():
    rng = np.random.default_rng(6)
    rig = PLANT.episode_parameters(rng)
    levels, commands = PLANT.steady_state(rig)
    state = PLANT.initial_state(rng, rig, None)
    assert np.abs(state[:3] - levels).max() <= P.initial_level_spread_m
    np.testing.assert_array_equal(state[3:5], commands)
    given = PLANT.initial_state(rng, rig, {"initial_level_m": (0.1, 0.2, 0.3)})
    np.testing.assert_array_equal(given[:3], [0.1, 0.2, 0.3])
    with pytest.raises(ValueError, match=r"three levels \(T1, T2, T3\) in \[0, 0.62\] m"):
        PLANT.initial_state(rng, rig, {"initial_level_m": (0.1, 0.2)})
    with pytest.raises(ValueError, match="three levels"):
        PLANT.initial_state(rng, rig, {"initial_level_m": (0.1, 0.2, 0.9)})


def test_exogenous_blocks_continue_across_calls_and_have_the_stated_statistics():
    whole = np.empty((1000, len(EXOGENOUS)))
    split = np.empty_like(whole)
    carry = PLANT.draw_exogenous(np.random.default_rng(7), None, whole)
    rng = np.random.default_rng(7)
    half = PLANT.draw_exogenous(rng, None, split[:500])
    assert PLANT.draw_exogenous(rng, half, split[500:]) == carry
    np.testing.assert_array_equal(whole, split)
    long = np.empty((200_000, len(EXOGENOUS)))
    PLANT.draw_exogenous(np.random.default_rng(8), None, long)
    np.testing.assert_allclose(long[:, :3].std(axis=0), P.level_noise_std_m, rtol=0.01)
    np.testing.assert_allclose(long[:, 3:].std(axis=0), P.pump_disturbance_std_m3_s, rtol=0.05)
    pole = math.exp(-P.sample_period_s / P.pump_disturbance_time_s)
    for column in (3, 4):
        lag1 = np.corrcoef(long[:-1, column], long[1:, column])[0, 1]
        assert lag1 == pytest.approx(pole, abs=0.01)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("tank_section_m2", 0.0, "tank_section_m2 must be a finite number > 0"),
        ("outflow_coefficient_13", -0.4, "outflow_coefficient_13 must be a finite number > 0"),
        ("level_noise_std_m", -1.0, "level_noise_std_m must be a finite number >= 0"),
        ("coefficient_spread", 1.5, r"coefficient_spread must be a relative spread in \[0, 1\)"),
        ("setpoint_level1_m", 0.7, r"setpoint_level1_m must lie in \(0, tank_height_m=0.62\)"),
        ("setpoint_level2_m", 0.55, "setpoint_level1_m must exceed setpoint_level2_m"),
        ("sensor_range_m", (0.7, 0.0), "sensor_range_m must be"),
        ("n_substeps", 0, "n_substeps must be an int >= 1"),
    ],
)
def test_bad_parameters_name_the_problem(field, value, message):
    with pytest.raises(ValueError, match=message):
        ThreeTanksParameters(**{field: value})
    with pytest.raises(ValueError, match=message):
        gym.make("ThreeTanks-Fault-v0", **{field: value})


def test_compiled_and_pure_python_give_the_same_bytes(tmp_path):
    # numba and NUMBA_DISABLE_JIT=1 run the same per-row functions (the physics, the PI loops,
    # the exogenous draws): every named scenario, 300 steps from an onset moved to step 100.
    code = """
import sys, numpy as np, gymnasium as gym, fdi_gym
from fdi_gym.faults import Scenario
env = gym.make("ThreeTanks-Fault-v0").unwrapped
out = []
for seed, (name, s) in enumerate(sorted(env.catalogue.scenarios.items())):
    scenario = Scenario(name, s.fault_class, 100 if s.fault_class else -1, s.magnitude)
    obs, _ = env.reset(seed=seed, options={"scenario": scenario})
    out.append(obs)
    for _ in range(300):
        out.append(env.step(0)[0])
np.save(sys.argv[1], np.array(out))
"""
    import os
    import subprocess
    import sys

    for name, extra in (("jit", {}), ("python", {"NUMBA_DISABLE_JIT": "1"})):
        subprocess.run(
            [sys.executable, "-c", code, str(tmp_path / f"{name}.npy")],
            check=True,
            env={**os.environ, **extra},
        )
    np.testing.assert_array_equal(np.load(tmp_path / "jit.npy"), np.load(tmp_path / "python.npy"))
