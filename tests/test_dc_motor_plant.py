"""Physics of the DC motor rig under the current-commanded drive: steady states, the supply's
voltage limit, energy balance, integration convergence, the loop, the variation modes."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from fdi_gym.faults import Scenario
from fdi_gym.faults.dc_motor import dc_motor_catalogue
from fdi_gym.plants.dc_motor import (
    EXP_IS_ZERO_BELOW,
    RPM_PER_RAD_S,
    SHAFT_INERTIAS_KG_M2,
    TANH_IS_ONE_ABOVE,
    DCMotorParameters,
    DCMotorPlant,
    identification_input,
)
from fdi_gym.simulation import BatchSimulation
from fdi_gym.specs.dc_motor import SPEC

PLANT = DCMotorPlant(DCMotorParameters(variation="paper"))
REALISTIC = DCMotorPlant()
P = PLANT.parameters
NOMINAL = PLANT.nominal_parameter_values[None, :]
NAMES = PLANT.parameter_names
KE = P.voltage_constant_v_s_per_rad
AMP = P.current_amplifier_gain_a_per_v
#: patan2007 Table 1 ratings.
RATED_SPEED_RPM, RATED_CURRENT_A, RATED_VOLTAGE_V = 3000.0, 2.0, 24.0


def run_constant_command(
    control_v, duration_s, speed=0.0, physical=NOMINAL, brake=0.0, n_substeps=None
):
    n = P.n_substeps if n_substeps is None else n_substeps
    steps = round(duration_s / P.sample_period_s)
    w = np.array([speed])
    for _ in range(steps):
        i, w = PLANT.integrate(w, np.array([control_v]), physical, brake, n_substeps=n)
    return i, w


def bisect(surplus, low, high):
    for _ in range(200):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if surplus(middle) > 0 else (low, middle)
    return 0.5 * (low + high)


# -- parameters ----------------------------------------------------------------------------------
def test_table1_values_and_the_summed_shaft_inertia():
    assert P.armature_resistance_ohm == 3.13 and P.torque_constant_nm_per_amp == 0.06
    assert P.voltage_constant_v_per_rpm == 6.27e-3 and P.tachometer_gain_v_per_rpm == 5e-3
    # Motor + tachometer + clutch + encoder + identical generator.
    assert P.inertia_kg_m2 == pytest.approx(17.7e-6 + 10.6e-6 + 33e-6 + 1.45e-6 + 17.7e-6)
    assert sum(SHAFT_INERTIAS_KG_M2.values()) == P.inertia_kg_m2
    # Ke in SI equals Km to 0.2 % (as it must for a DC machine): Table 1 is self-consistent.
    assert pytest.approx(P.torque_constant_nm_per_amp, rel=3e-3) == KE
    # The control interface's full scale is the rated current; eq. (27) stays inside it.
    assert P.control_limit_v * AMP == RATED_CURRENT_A
    assert np.abs(identification_input(np.arange(100_000))).max() * AMP < RATED_CURRENT_A


def test_bad_parameters_are_rejected_with_the_field_name():
    with pytest.raises(ValueError, match="armature_resistance_ohm must be a finite number > 0"):
        DCMotorParameters(armature_resistance_ohm=0.0)
    with pytest.raises(ValueError, match="n_substeps"):
        DCMotorParameters(n_substeps=0)
    with pytest.raises(ValueError, match="coulomb_friction_nm must be a finite number >= 0"):
        DCMotorParameters(coulomb_friction_nm=-1e-3)
    with pytest.raises(ValueError, match="current_range_a"):
        DCMotorParameters(current_range_a=(1.0, -1.0))
    with pytest.raises(ValueError, match=r"variation must be one of \['realistic', 'paper'\]"):
        DCMotorParameters(variation="nominal")
    with pytest.raises(ValueError, match="friction_spread must be < 1"):
        DCMotorParameters(friction_spread=1.5)
    with pytest.raises(ValueError, match="brake_current_range_a"):
        DCMotorParameters(brake_current_range_a=(0.3, 0.1))
    with pytest.raises(ValueError, match="setpoint_hold_range_s must hold at least one sample"):
        DCMotorParameters(setpoint_hold_range_s=(0.001, 1.0))
    with pytest.raises(ValueError, match=r"options\['mode'\] must be one of"):
        PLANT.initial_state(
            np.random.default_rng(0), PLANT.nominal_parameter_values, {"mode": "manual"}
        )


# -- physics -------------------------------------------------------------------------------------
def test_motor_at_rest_without_command_stays_at_rest_exactly():
    i, w = run_constant_command(0.0, 2.0)
    assert i[0] == 0.0 and w[0] == 0.0


@pytest.mark.parametrize("brake_a", [0.0, 0.1, 0.3])
def test_under_speed_control_the_current_balances_friction_and_brake(brake_a):
    # A current command held: the speed settles where the motor torque Km i balances the
    # friction and the brake Km i_g (eq. (2) in steady state); the current is the command.
    # The command that holds 150 rad/s; 60 s = 15 mechanical time constants J / B from 100.
    current = brake_a + PLANT.friction_torque(np.array([150.0]))[0] / P.torque_constant_nm_per_amp
    i, w = run_constant_command(current / AMP, 60.0, speed=100.0, brake=brake_a)
    expected = bisect(
        lambda x: (
            P.torque_constant_nm_per_amp * (current - brake_a)
            - PLANT.friction_torque(np.array([x]))[0]
        ),
        0.0,
        350.0,
    )
    assert expected == pytest.approx(150.0, rel=1e-12)
    assert i[0] == pytest.approx(current, rel=1e-15)
    assert w[0] == pytest.approx(expected, rel=1e-6)


def test_the_supply_limits_the_current_at_high_speed():
    # At full command the speed rises until the back-EMF leaves (24 V - Ke w) / R of current.
    i, w = run_constant_command(P.control_limit_v, 20.0)
    expected = bisect(
        lambda x: (
            P.torque_constant_nm_per_amp * (RATED_VOLTAGE_V - KE * x) / P.armature_resistance_ohm
            - PLANT.friction_torque(np.array([x]))[0]
        ),
        0.0,
        RATED_VOLTAGE_V / KE,
    )
    assert w[0] == pytest.approx(expected, rel=1e-6)
    assert i[0] == pytest.approx(
        (RATED_VOLTAGE_V - KE * w[0]) / P.armature_resistance_ohm, rel=1e-12
    )
    assert i[0] < AMP * P.control_limit_v  # voltage-limited, not the command


def test_the_response_is_odd_in_the_command():
    _, forward = run_constant_command(5.0, 3.0)
    _, backward = run_constant_command(-5.0, 3.0)
    assert backward[0] == pytest.approx(-forward[0], rel=1e-12)


def test_mechanical_energy_balance_closes():
    # 3 s of eq. (27) through the amplifier, integrated in fine steps; the shaft's balance
    #   g Km i w = d(J w^2 / 2)/dt + T_f w          (no brake)
    # integrated by the trapezoidal rule must close to the quadrature error.
    h, per_sample = 1e-4, 100
    w = np.zeros(1)
    e_shaft = e_friction = 0.0
    for k in range(300):
        u = identification_input(np.array([k]))
        trace_i, trace_w = [], [w[0]]
        i0, _ = PLANT.integrate(w, u, NOMINAL, duration_s=0.0, n_substeps=1)
        trace_i.append(i0[0])
        for _ in range(per_sample):
            i, w = PLANT.integrate(w, u, NOMINAL, duration_s=h, n_substeps=1)
            trace_i.append(i[0])
            trace_w.append(w[0])
        ti, tw = np.array(trace_i), np.array(trace_w)
        e_shaft += np.trapezoid(P.torque_constant_nm_per_amp * ti * tw, dx=h)
        e_friction += np.trapezoid(PLANT.friction_torque(tw) * tw, dx=h)
    kinetic = 0.5 * P.inertia_kg_m2 * w[0] ** 2
    assert e_shaft > 1.0 and kinetic > 1e-3  # the test exercises both terms
    assert e_shaft - e_friction == pytest.approx(kinetic, abs=1e-4 * e_shaft)


def test_torque_fault_changes_the_torque_not_the_voltage_limit():
    faulty = NOMINAL.copy()
    faulty[0, NAMES.index("torque_gain")] = 0.6
    # Same command, same speed, same current: only the torque differs.
    i_faulty, w_faulty = PLANT.integrate(np.array([200.0]), np.array([5.0]), faulty)
    i, w = PLANT.integrate(np.array([200.0]), np.array([5.0]), NOMINAL)
    assert i_faulty[0] == i[0] and w_faulty[0] < w[0]
    # The torque-constant drift also lowers the back-EMF: more current where the supply limits.
    weak = NOMINAL.copy()
    weak[0, NAMES.index("torque_constant_nm_per_amp")] *= 0.8
    i_weak, _ = PLANT.integrate(np.array([350.0]), np.array([10.0]), weak)
    i_full, _ = PLANT.integrate(np.array([350.0]), np.array([10.0]), NOMINAL)
    assert i_weak[0] > i_full[0]


def simulate_sequence(
    commands: np.ndarray, n_substeps: int, speed: float = 0.0, duration_s: float | None = None
) -> np.ndarray:
    """Speed after each sample of a piecewise-constant command sequence."""
    w = np.array([speed])
    out = np.empty(len(commands))
    for k, u in enumerate(commands):
        _, w = PLANT.integrate(
            w, np.array([u]), NOMINAL, duration_s=duration_s, n_substeps=n_substeps
        )
        out[k] = w[0]
    return out


def test_integration_converges_at_fourth_order():
    # Random commands held 0.5 s each from 1000 rpm, running into the supply limit (the
    # current then depends on the speed): errors large enough to measure at coarse sub-steps.
    sequence = np.random.default_rng(0).uniform(0.5, P.control_limit_v, 10)
    reference = simulate_sequence(sequence, 1024, speed=105.0, duration_s=0.5)
    errors = [
        np.abs(simulate_sequence(sequence, n, speed=105.0, duration_s=0.5) - reference).max()
        for n in (2, 4, 8)
    ]
    for coarse, fine in itertools.pairwise(errors):
        # Fourth order: halving the sub-step divides the error by ~16; ask for 10.
        assert fine < coarse / 10, errors


def test_default_substeps_are_converged_on_the_operating_inputs():
    # Eq. (27) from rest (open loop, crossing zero speed), and a full-scale command step on the
    # running motor (the hardest jump the closed loop makes).
    noise_rad_s = P.tachometer_noise_std_v / P.tachometer_gain_v_per_rpm / RPM_PER_RAD_S
    cases = (
        (identification_input(np.arange(300)), 0.0),
        (np.array([P.control_limit_v] * 3 + [0.7] * 27), 209.4),
    )
    for commands, start in cases:
        reference = simulate_sequence(commands, 256, start)
        error = np.abs(simulate_sequence(commands, P.n_substeps, start) - reference).max()
        assert error < 0.01 * noise_rad_s, error


# -- the loops -----------------------------------------------------------------------------------
def run_batch(n_steps: int, seeds, options=None, plant=PLANT, scenario="nominal"):
    catalogue = dc_motor_catalogue(plant)
    sim = BatchSimulation(SPEC, len(seeds), plant, catalogue)
    sim.reset_rows(
        range(len(seeds)),
        [np.random.default_rng(s) for s in seeds],
        [catalogue.scenario(scenario)] * len(seeds),
        options,
    )
    speed_rpm = np.empty((n_steps, len(seeds)))
    current = np.empty((n_steps, len(seeds)))
    observations = np.empty((n_steps, len(seeds), 5))
    for k in range(n_steps):
        speed_rpm[k] = sim.state_of("speed_rad_s") * RPM_PER_RAD_S
        current[k] = sim.state_of("current_a")
        observations[k] = sim.tick()
    return speed_rpm, current, observations, sim


def test_closed_loop_settles_at_the_reference_and_stays_in_the_rated_range():
    speed, current, observations, _ = run_batch(3000, seeds=(0, 1, 2))
    settled = speed[150:]
    # Mean at the set point: the noise on the reference (20 rpm) averages out.
    assert np.abs(settled.mean(axis=0) - P.speed_reference_rpm).max() < 2.0
    assert settled.std(axis=0).min() > 3.0 and settled.std(axis=0).max() < 15.0
    assert np.abs(settled - P.speed_reference_rpm).max() < 50.0
    # Start-up: soft ramp (a type-1 loop lags the ramp and overshoots at its end: ~3.5 %),
    # current within rating, no saturation.
    assert speed.max() < 1.05 * P.speed_reference_rpm
    assert np.abs(current).max() < RATED_CURRENT_A
    control = observations[..., 4]
    assert np.abs(control).max() < P.control_limit_v
    # Paper mode, zero load: the current holds the friction alone (8.2 mNm / Km = 0.137 A),
    # the generator current is noise around 0.
    holding = PLANT.holding_current(
        P.speed_reference_rpm / RPM_PER_RAD_S, PLANT.nominal_parameter_values
    )
    assert observations[150:, :, 0].mean() == pytest.approx(holding, abs=0.005)
    assert control[150:].mean() == pytest.approx(holding / AMP, abs=0.025)
    assert abs(observations[150:, :, 1].mean()) < 0.001
    # The reported tachometer signal reads 5 mV/rpm of the true speed (plus noise).
    tach_rpm = observations[150:, :, 2] / P.tachometer_gain_v_per_rpm
    assert np.abs((tach_rpm - settled).mean()) < 1.0


def test_realistic_mode_starts_in_steady_operation_and_follows_set_points_and_load():
    speed, current, observations, sim = run_batch(5000, seeds=(0, 1, 2, 3), plant=REALISTIC)
    p = REALISTIC.parameters
    # Step 0 is steady operation around 2000 rpm, not a start from rest.
    assert np.all(
        np.abs(speed[0] - p.speed_reference_rpm)
        < 5 * p.initial_speed_spread * p.speed_reference_rpm
    )
    reference = observations[..., 3]
    # The set point moves inside its range; the speed follows it (the noise averaged).
    assert reference.std() > 50.0
    low, high = p.setpoint_range_rpm
    assert np.all(speed[200:] > low - 100.0) and np.all(speed[200:] < high + 100.0)
    # The brake current (the measured I_g) steps between levels in its range.
    brake = sim._exo[..., 6]
    assert brake.min() >= p.brake_current_range_a[0] and brake.max() <= p.brake_current_range_a[1]
    assert len(np.unique(observations[:, 0, 1].round(1))) > 1
    assert np.abs(current).max() < RATED_CURRENT_A
    # Each episode has its own parameters inside their bands.
    spread = REALISTIC.parameter_spread()
    relative = sim.parameters / REALISTIC.nominal_parameter_values[:, None] - 1.0
    assert np.all(np.abs(relative) <= spread[:, None])
    assert np.all(np.ptp(relative, axis=1)[spread > 0] > 0)


def test_open_loop_response_to_eq27_stays_within_the_drive_limits():
    speed, current, observations, _ = run_batch(2000, seeds=(0,), options={"mode": "open_loop"})
    np.testing.assert_array_equal(observations[:, 0, 4], identification_input(np.arange(2000)))
    np.testing.assert_array_equal(observations[:, 0, 3], 0.0)  # no reference in open loop
    assert np.abs(current).max() < RATED_CURRENT_A
    # A current command integrates to speed: the 0.3 Hz component swings it until the 24 V
    # supply limits it (about 3400 rpm, 1.13 x the rated speed; docs/dc_motor.md).
    no_load_limit_rpm = RATED_VOLTAGE_V / KE * RPM_PER_RAD_S
    assert np.abs(speed).max() < no_load_limit_rpm
    assert speed.max() > 800.0 and speed.min() < -800.0  # informative: both directions


def test_identification_input_is_eq27():
    k = np.array([0, 1, 250, 999])
    expected = [
        3 * math.sin(2 * math.pi * 0.017 * j)
        + 3 * math.sin(2 * math.pi * 0.011 * j - math.pi / 7)
        + 3 * math.sin(2 * math.pi * 0.003 * j + math.pi / 3)
        for j in k
    ]
    np.testing.assert_allclose(identification_input(k), expected, rtol=0, atol=1e-12)
    assert identification_input(np.arange(100_000)).__abs__().max() <= 9.0


@pytest.mark.parametrize("plant", [PLANT, REALISTIC], ids=["paper", "realistic"])
def test_a_batch_row_equals_the_single_run_bit_for_bit(plant):
    # Mixed scenarios and modes in one batch, across an exogenous block boundary (500 steps).
    catalogue = dc_motor_catalogue(plant)
    rows = [("f12", None, 3), ("tachometer_dropout_t2000", None, 4), ("f22", "open_loop", 5)]
    scenarios = [
        Scenario(
            name, catalogue.scenario(name).fault_class, 300, catalogue.scenario(name).magnitude
        )
        for name, _, _ in rows
    ]
    batch = BatchSimulation(SPEC, len(rows), plant, catalogue)
    for r, ((_, mode, seed), scenario) in enumerate(zip(rows, scenarios, strict=True)):
        batch.reset_rows([r], [np.random.default_rng(seed)], [scenario], {"mode": mode})
    batched = np.stack([batch.tick() for _ in range(700)], axis=1)
    for r, ((_, mode, seed), scenario) in enumerate(zip(rows, scenarios, strict=True)):
        single = BatchSimulation(SPEC, 1, plant, catalogue)
        single.reset_rows([0], [np.random.default_rng(seed)], [scenario], {"mode": mode})
        alone = np.stack([single.tick()[0] for _ in range(700)])
        np.testing.assert_array_equal(batched[r], alone)


def test_the_friction_constants_are_exact_where_the_fast_path_uses_them():
    # The compiled integration skips exp and tanh where this C library returns exactly 0.0 and
    # +-1.0 (fdi_gym.plants.dc_motor.EXP_IS_ZERO_BELOW, TANH_IS_ONE_ABOVE): check it does.
    tanh_arguments = [np.linspace(TANH_IS_ONE_ABOVE, 60.0, 5001), np.logspace(1.8, 300, 500)]
    for x in np.concatenate(tanh_arguments):
        assert math.tanh(x) == 1.0 and math.tanh(-x) == -1.0
    exp_arguments = [np.linspace(EXP_IS_ZERO_BELOW, -2000.0, 5001), -np.logspace(3.5, 300, 500)]
    for y in np.concatenate(exp_arguments):
        assert math.exp(y) == 0.0


def _exact_rk4_reference(w, control, brake, q, n_substeps=P.n_substeps):
    """Pure-Python RK4 of eq. (2) with the amplifier's current and math.exp/math.tanh at every
    stage, in the operation order of the compiled kernels (the reference the fast path must
    equal bit for bit); returns (current, speed)."""
    c = PLANT._constants
    km = max(q[1], 0.0)
    command, gain_km, ke = c.amplifier_gain * control, q[0] * km, c.emf_per_km * km
    inv_r, inv_j = 1.0 / q[2], 1.0 / q[3]
    coulomb, hump, linear = q[5] + c.brake_km * brake, q[5] * c.hump_per_coulomb, q[4]

    def current_at(w):
        emf = ke * w
        return min(max(command, (-c.voltage_limit - emf) * inv_r), (c.voltage_limit - emf) * inv_r)

    def rate(w):
        scaled = w * c.inv_stribeck
        friction = (coulomb + hump * math.exp(-(scaled * scaled))) * math.tanh(w * c.inv_smoothing)
        return (gain_km * current_at(w) - friction - linear * w) * inv_j

    h = P.sample_period_s / n_substeps
    half = 0.5 * h
    for _ in range(n_substeps):
        a = rate(w)
        b = rate(w + half * a)
        cc = rate(w + half * b)
        d = rate(w + h * cc)
        w = w + h / 6.0 * (a + 2.0 * b + 2.0 * cc + d)
    return current_at(w), w


def test_the_two_pass_integration_equals_the_exact_friction_bit_for_bit():
    # Rows far in the saturated region, near its edges (|w| ~ 137 rad/s and ~ 11 rad/s), at
    # rest and reversing: the vectorised pass plus the exact re-run of the rows that left it.
    rng = np.random.default_rng(7)
    speed = np.concatenate(
        [
            rng.uniform(-400, 400, 200),
            rng.uniform(130, 145, 100),
            -rng.uniform(130, 145, 100),
            rng.uniform(-12, 12, 100),
            [0.0, 136.6, -136.6, 11.0, -11.0],
        ]
    )
    control = rng.uniform(-10, 10, speed.size)
    brake = rng.uniform(0.0, 0.3, speed.size)
    physical = np.repeat(NOMINAL, speed.size, axis=0)
    physical[:, 0] = rng.uniform(0.5, 1.5, speed.size)
    physical[:, 2:6] *= rng.uniform(0.7, 1.3, (speed.size, 4))
    got_i, got_w = PLANT.integrate(speed, control, physical, brake)
    for r in range(speed.size):
        want = _exact_rk4_reference(speed[r], control[r], brake[r], physical[r])
        assert (got_i[r], got_w[r]) == want, r
