"""AMIRA DR300 DC motor in closed speed loop (patan2007 §2 and §6), driven by a current command.

Separately excited DC motor M1 whose shaft carries the tachometer, the clutch K, an incremental
encoder and the identical motor M2 working as a generator (a brake). Eqs. (1)-(2) of patan2007::

    u      = R i + L di/dt + Ke w                          (armature circuit of M1)
    J dw/dt = g Km i - T_f(w) - T_brake                     (torque balance of the shaft)
    T_f(w) = [T_C + (T_S - T_C) exp(-(w / w_S)^2)] tanh(w / w_eps) + B w
    T_brake = Km i_g tanh(w / w_eps)                         (M2, current-controlled)

``T_f`` is the friction the paper names: Stribeck (the ``T_S - T_C`` hump at low speed), Coulomb
(``T_C``) and viscous (``B w``); ``tanh(w / w_eps)`` is a regularised ``sign(w)`` (the usual
simulation form of Coulomb friction: no stick-slip, no discontinuity for the integrator).
``g`` is the *torque gain*, 1 in a healthy motor: the paper's motor-torque faults change the
torque produced (``g Km i``), not the back-EMF. A torque-constant fault (``Km`` drift, e.g. a
weakening magnet) changes both: the back-EMF constant of M1 scales with ``Km``.

Drive (patan2007 §2: "The input signal of the engine M1 is an armature current"; reasoning in
``docs/dc_motor.md``). The control signal C_m is the input of M1's current amplifier, in volts
on a +-``control_limit_v`` interface with ``current_amplifier_gain_a_per_v`` (10 V = 2 A, the
rated current; eq. (27)'s +-9 V then asks for at most 1.8 A). The amplifier is ideal: its
current loop is far faster than the 10 ms sample (the armature's own L/R is 0.64 ms), so the
armature current is the command ``i = 0.2 C_m`` as long as the 24 V supply allows it, and the
voltage-limited current ``(+-24 V - Ke w) / R`` where it does not (quasi-static: L drops out).

Load (M2 "operates in the generator mode and its input signal is an armature current"). M2's
armature current i_g is commanded by its own amplifier; it brakes the shaft with ``Km i_g`` and
is the measured generator current I_g. Paper mode (§6: "load of the motor is equal to 0"):
i_g = 0. Realistic mode ("a changing load", §2): i_g is piecewise constant, steps at random
times.

Control (patan2007 §6). A discrete PI speed controller, sampled every ``sample_period_s``, acts
on the error between the reference and the speed read from the tachometer signal with the
nominal tachometer gain (after any tachometer fault: the fault reaches the loop, as on the real
rig). The reference is a set point plus white Gaussian noise: paper mode 2000 rpm reached by a
soft-start ramp of ``reference_ramp_s`` from rest; realistic mode set points that change at
random times (slew-limited), from steady operation at 2000 rpm. C_m is saturated at
+-``control_limit_v``; the integrator is frozen while the output is saturated in the direction
of the error (conditional-integration anti-windup). ``options={"mode": "open_loop"}`` at reset
replaces the controller by the identification input of eq. (27), ``C_m(k)`` at step k.

Variation (realistic mode; ranges and sources in ``docs/dc_motor.md``): per episode R, Km, J,
the viscous and Coulomb friction and the tachometer gain are drawn in tolerance bands
(:meth:`DCMotorPlant.parameter_spread`), the initial speed around the operating point, the set
point and load sequences from the episode's generator.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from fdi_gym._jit import jit, kernel_array
from fdi_gym.plants.base import (
    Plant,
    check_half_widths,
    check_non_negative,
    check_positive,
    check_substeps,
)
from fdi_gym.plants.variation import REALISTIC, check_variation

RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)
"""Conversion factor: speed in rpm = speed in rad/s x RPM_PER_RAD_S."""

#: patan2007 Table 1: moments of inertia of the parts on the shaft, kg m^2. The second motor
#: (generator) is identical to the first. Fig. 1 mentions two encoders; the issue's shaft
#: carries one (a second would add 1.45e-6, i.e. 1.8 %).
SHAFT_INERTIAS_KG_M2: dict[str, float] = {
    "motor_M1": 17.7e-6,
    "tachometer": 10.6e-6,
    "clutch_K": 33e-6,
    "encoder": 1.45e-6,
    "generator_M2": 17.7e-6,
}

#: The two operating modes a reset may ask for (``options["mode"]``).
MODES = ("closed_loop", "open_loop")


def identification_input(step: np.ndarray) -> np.ndarray:
    """patan2007 eq. (27), the open-loop identification input C_m(k) in volts::

        C_m(k) = 3 sin(2 pi 0.017 k) + 3 sin(2 pi 0.011 k - pi/7) + 3 sin(2 pi 0.003 k + pi/3)

    ``step`` is the sample index k (any shape); persistently exciting of order 6.
    """
    k = np.asarray(step, dtype=np.float64)
    two_pi = 2.0 * math.pi
    return 3.0 * (
        np.sin(two_pi * 0.017 * k)
        + np.sin(two_pi * 0.011 * k - math.pi / 7.0)
        + np.sin(two_pi * 0.003 * k + math.pi / 3.0)
    )


@functools.lru_cache(maxsize=64)
def _identification_block(first_step: int, n_steps: int) -> np.ndarray:
    """``identification_input`` of steps ``first_step .. first_step + n_steps - 1``, read-only.

    Cached: in lockstep every row of a batch needs the same block (the steps, not the episode,
    decide it), and the three sines were a third of a block's draw."""
    block = identification_input(np.arange(first_step, first_step + n_steps))
    block.flags.writeable = False
    return block


def _check_range(name: str, pair: tuple[float, float], low_bound: float = 0.0) -> None:
    if (
        len(pair) != 2
        or not (np.isfinite(pair[0]) and np.isfinite(pair[1]))
        or not low_bound <= pair[0] <= pair[1]
    ):
        raise ValueError(
            f"{name} must be a (low, high) pair with {low_bound:g} <= low <= high, got {pair!r}"
        )


@dataclass(frozen=True)
class DCMotorParameters:
    """Physical, control and simulation constants of the DC motor rig (SI units unless the name
    says otherwise, e.g. ``_rpm``).

    From patan2007 Table 1: ``armature_resistance_ohm``, ``torque_constant_nm_per_amp``,
    ``voltage_constant_v_per_rpm``, ``tachometer_gain_v_per_rpm``, ``inertia_kg_m2`` (the sum of
    :data:`SHAFT_INERTIAS_KG_M2`: 80.45e-6), the 24 V / 2 A ratings and, from §6,
    ``speed_reference_rpm``. Chosen (the paper does not give them; reasoning in
    ``docs/dc_motor.md``):

    * the drive: ``current_amplifier_gain_a_per_v = 0.2`` on a +-10 V control interface
      (10 V = the rated 2 A), the amplifier's supply ``voltage_limit_v = 24`` (the rated
      voltage);
    * friction: Coulomb 4 mNm, static (Stribeck peak) 6 mNm below ~50 rpm, viscous
      2e-5 Nm s/rad (4 mNm at 2000 rpm): the no-load current is then ~0.14 A, 7 % of the
      rated 2 A, typical of such motors;
    * ``sample_period_s = 0.01``: 100 Hz; the eq. (27) frequencies 0.003-0.017 cycles/sample
      become 0.3-1.7 Hz; a 5000-step episode is 50 s;
    * ``n_substeps = 4``: RK4 with h = 2.5 ms on the shaft speed (the only state: the
      current is algebraic); the tests check the convergence;
    * PI gains 0.02 V/rpm and 0.15 V/(rpm s): a loop crossover of ~28 rad/s (closed-loop
      time constant ~35 ms) with ~65 deg of phase margin including the sample's delay;
    * noise: reference 20 rpm (1 % of 2000), current sensors 0.01 A (0.5 % of rated), the
      tachometer 0.02 V (4 rpm, 0.2 % of its 10 V at 2000 rpm);
    * the realistic mode's ranges (the fields after ``variation``).
    """

    armature_resistance_ohm: float = 3.13
    torque_constant_nm_per_amp: float = 0.06
    voltage_constant_v_per_rpm: float = 6.27e-3
    inertia_kg_m2: float = sum(SHAFT_INERTIAS_KG_M2.values())
    viscous_friction_nm_s_per_rad: float = 2.0e-5
    coulomb_friction_nm: float = 4.0e-3
    static_friction_nm: float = 6.0e-3
    stribeck_speed_rad_s: float = 5.0
    #: Speed scale of the regularised sign of the Coulomb/Stribeck terms and the brake.
    friction_smoothing_rad_s: float = 0.5
    tachometer_gain_v_per_rpm: float = 5.0e-3
    speed_reference_rpm: float = 2000.0
    #: Soft start (paper mode): the reference ramps from 0 to ``speed_reference_rpm`` over this
    #: time, from rest.
    reference_ramp_s: float = 1.0
    reference_noise_std_rpm: float = 20.0
    proportional_gain_v_per_rpm: float = 0.02
    integral_gain_v_per_rpm_s: float = 0.15
    #: The control signal C_m: +-this many volts at the current amplifier's input ...
    control_limit_v: float = 10.0
    #: ... and the armature current commanded per volt of C_m.
    current_amplifier_gain_a_per_v: float = 0.2
    #: The amplifier's supply: the armature voltage cannot exceed it.
    voltage_limit_v: float = 24.0
    current_noise_std_a: float = 0.01
    tachometer_noise_std_v: float = 0.02
    #: Spans of the transducers; readings are clipped to them.
    current_range_a: tuple[float, float] = (-5.0, 5.0)
    tachometer_range_v: tuple[float, float] = (-20.0, 20.0)
    #: Bounds of the (noisy) reference signal in the observation.
    reference_range_rpm: tuple[float, float] = (-4000.0, 4000.0)
    sample_period_s: float = 0.01
    #: RK4 sub-steps per sample (tests/test_dc_motor_plant.py shows the convergence).
    n_substeps: int = 4
    #: ``"realistic"`` (per-episode variation, the fields below) or ``"paper"`` (patan2007's
    #: fixed setting: nominal parameters, 2000 rpm from rest, zero load); see
    #: :mod:`fdi_gym.plants.variation` and docs/dc_motor.md for the sources of the ranges.
    variation: str = REALISTIC
    #: Relative half-widths of the uniform tolerance bands drawn per episode.
    resistance_spread: float = 0.10
    torque_constant_spread: float = 0.05
    inertia_spread: float = 0.05
    friction_spread: float = 0.30
    tachometer_gain_spread: float = 0.01
    #: Set points (rpm) drawn uniformly, each held for a time drawn uniformly in
    #: ``setpoint_hold_range_s``, reached at ``setpoint_slew_rpm_s``; the first is
    #: ``speed_reference_rpm``.
    setpoint_range_rpm: tuple[float, float] = (1500.0, 2500.0)
    setpoint_hold_range_s: tuple[float, float] = (4.0, 12.0)
    setpoint_slew_rpm_s: float = 1000.0
    #: Brake current of M2 (A), piecewise constant: levels drawn uniformly, each held for a
    #: time drawn uniformly in ``brake_hold_range_s``.
    brake_current_range_a: tuple[float, float] = (0.0, 0.3)
    brake_hold_range_s: tuple[float, float] = (2.0, 10.0)
    #: Relative standard deviation of the initial speed around the first set point.
    initial_speed_spread: float = 0.01

    def __post_init__(self) -> None:
        check_variation(self.variation)
        positive = (
            "armature_resistance_ohm",
            "torque_constant_nm_per_amp",
            "voltage_constant_v_per_rpm",
            "inertia_kg_m2",
            "stribeck_speed_rad_s",
            "friction_smoothing_rad_s",
            "tachometer_gain_v_per_rpm",
            "control_limit_v",
            "current_amplifier_gain_a_per_v",
            "voltage_limit_v",
            "sample_period_s",
            "setpoint_slew_rpm_s",
        )
        check_positive(self, positive)
        non_negative = (
            "viscous_friction_nm_s_per_rad",
            "coulomb_friction_nm",
            "static_friction_nm",
            "reference_ramp_s",
            "reference_noise_std_rpm",
            "proportional_gain_v_per_rpm",
            "integral_gain_v_per_rpm_s",
            "current_noise_std_a",
            "tachometer_noise_std_v",
            "resistance_spread",
            "torque_constant_spread",
            "inertia_spread",
            "friction_spread",
            "tachometer_gain_spread",
            "initial_speed_spread",
        )
        check_non_negative(self, non_negative)
        half_widths = (
            "resistance_spread",
            "torque_constant_spread",
            "inertia_spread",
            "friction_spread",
            "tachometer_gain_spread",
        )
        check_half_widths(self, half_widths)
        if not np.isfinite(self.speed_reference_rpm):
            raise ValueError(
                f"speed_reference_rpm must be finite, got {self.speed_reference_rpm!r}"
            )
        check_substeps(self.n_substeps)
        for name in ("current_range_a", "tachometer_range_v", "reference_range_rpm"):
            pair = getattr(self, name)
            if len(pair) != 2 or not pair[0] < pair[1]:
                raise ValueError(f"{name} must be a (low, high) pair with low < high, got {pair!r}")
        _check_range("setpoint_range_rpm", self.setpoint_range_rpm, -math.inf)
        _check_range("brake_current_range_a", self.brake_current_range_a)
        for name in ("setpoint_hold_range_s", "brake_hold_range_s"):
            pair = getattr(self, name)
            _check_range(name, pair)
            if pair[0] < self.sample_period_s:
                raise ValueError(
                    f"{name} must hold at least one sample ({self.sample_period_s} s), got {pair!r}"
                )

    @property
    def voltage_constant_v_s_per_rad(self) -> float:
        """Back-EMF constant Ke in SI units (V s/rad)."""
        return self.voltage_constant_v_per_rpm * RPM_PER_RAD_S


class DCMotorConstants(NamedTuple):
    """The compiled functions' constants (:meth:`DCMotorPlant.step_constants`)."""

    tachometer_nominal_v_per_rpm: float
    kp: float
    ki_times_period: float
    control_limit: float
    amplifier_gain: float
    voltage_limit: float
    sample_period_s: float
    n_substeps: int
    emf_per_km: float
    hump_per_coulomb: float
    inv_stribeck: float
    inv_smoothing: float
    brake_km: float


class DCMotorExogenousConstants(NamedTuple):
    """The constants of :func:`draw_block` (:meth:`DCMotorPlant.exogenous_constants`, a plain
    tuple at the call; named in compiled code)."""

    #: The sigmas of the four sensor signals' noise ``(4,)``.
    noise_scale: np.ndarray
    #: The eq. (27) input of steps ``table_start ..``.
    identification: np.ndarray
    table_start: int
    realistic: bool
    first_setpoint: float
    setpoint_low: float
    setpoint_high: float
    #: Hold times in samples.
    hold_low: int
    hold_high: int
    #: Set-point slew per sample (rpm).
    slew: float
    brake_low: float
    brake_high: float
    brake_hold_low: int
    brake_hold_high: int
    #: Paper mode's soft-start reference.
    reference_rpm: float
    ramp_s: float
    period_s: float


#: Rows of the state array (``open_loop`` is 1.0 for a row in open loop, else 0.0); the brake
#: current of the current sample is copied there from the exogenous block by ``control``.
STATE = ("current_a", "speed_rad_s", "integral_v", "open_loop", "brake_current_a")
_CURRENT, _SPEED, _INTEGRAL, _OPEN_LOOP, _BRAKE = range(5)
#: Columns of the exogenous block: the noise of the four sensor signals (in their units), the
#: eq. (27) input, the noise-free speed set point and M2's brake current of the block's steps.
EXOGENOUS = (
    "motor_current_noise_a",
    "generator_current_noise_a",
    "tachometer_noise_v",
    "reference_noise_rpm",
    "open_loop_input_v",
    "speed_setpoint_rpm",
    "brake_current_a",
)
#: The per-row parameters (the faults' and the tolerance bands').
PARAMETERS = (
    "torque_gain",
    "torque_constant_nm_per_amp",
    "armature_resistance_ohm",
    "inertia_kg_m2",
    "viscous_friction_nm_s_per_rad",
    "coulomb_friction_nm",
    "tachometer_gain_v_per_rpm",
)
_GAIN, _KM, _R, _J, _B, _TC, _TACHO = range(7)


class DCMotorPlant(Plant):
    """Batched DC motor rig in closed speed loop (or open loop with eq. (27)).

    Step ``k`` (every ``sample_period_s``):

    1. the sensors read the motor current ``i(k)``, the generator (brake) current ``i_g(k)``
       and the tachometer voltage ``5 mV/rpm x w(k)`` (the episode's own gain), each plus
       Gaussian noise; the noisy reference ``r(k)`` is formed; sensor faults act; the readings
       are clipped to the transducer spans;
    2. the PI controller computes C_m(k) from ``r(k)`` and the speed read from the reported
       tachometer signal (open-loop rows: C_m(k) = eq. (27)); C_m is saturated at +-10 V;
    3. the observation is the four signals of step 1 and C_m(k) as commanded;
    4. process faults act; the amplifier holds the current 0.2 C_m(k) (voltage-limited) over
       the sample and ``w`` is integrated by RK4 to ``k + 1``.

    In open-loop rows the reference signal reads 0 (there is no reference).
    """

    sensor_names = ("motor_current_A", "generator_current_A", "tachometer_V", "speed_reference_rpm")
    actuator_names = ("control_signal_V",)
    parameter_names = PARAMETERS
    state_names = STATE
    exogenous_names = EXOGENOUS

    def __init__(self, parameters: DCMotorParameters | None = None) -> None:
        self.parameters = parameters or DCMotorParameters()
        p = self.parameters
        self.sample_period_s = p.sample_period_s
        self.realistic = p.variation == REALISTIC
        self.sensor_noise_std = (
            p.current_noise_std_a,
            p.current_noise_std_a,
            p.tachometer_noise_std_v,
            p.reference_noise_std_rpm,
        )
        self._noise_scale = np.array(self.sensor_noise_std)
        self.observation_low = np.array(
            [p.current_range_a[0]] * 2
            + [p.tachometer_range_v[0], p.reference_range_rpm[0], -p.control_limit_v]
        )
        self.observation_high = np.array(
            [p.current_range_a[1]] * 2
            + [p.tachometer_range_v[1], p.reference_range_rpm[1], p.control_limit_v]
        )
        ke = p.voltage_constant_v_s_per_rad
        hump_per_coulomb = (
            (p.static_friction_nm - p.coulomb_friction_nm) / p.coulomb_friction_nm
            if p.coulomb_friction_nm > 0
            else 0.0
        )
        self._constants = DCMotorConstants(
            float(p.tachometer_gain_v_per_rpm),
            float(p.proportional_gain_v_per_rpm),
            float(p.integral_gain_v_per_rpm_s * p.sample_period_s),
            float(p.control_limit_v),
            float(p.current_amplifier_gain_a_per_v),
            float(p.voltage_limit_v),
            float(p.sample_period_s),
            int(p.n_substeps),
            ke / p.torque_constant_nm_per_amp,
            float(hump_per_coulomb),
            1.0 / p.stribeck_speed_rad_s,
            1.0 / p.friction_smoothing_rad_s,
            float(p.torque_constant_nm_per_amp),
        )
        steps = p.sample_period_s
        # The processes' fields of DCMotorExogenousConstants (after the noise and the table).
        self._processes: dict[str, Any] = dict(
            realistic=self.realistic,
            first_setpoint=float(p.speed_reference_rpm),
            setpoint_low=float(p.setpoint_range_rpm[0]),
            setpoint_high=float(p.setpoint_range_rpm[1]),
            hold_low=max(1, round(p.setpoint_hold_range_s[0] / steps)),
            hold_high=max(1, round(p.setpoint_hold_range_s[1] / steps)),
            slew=float(p.setpoint_slew_rpm_s * steps),
            brake_low=float(p.brake_current_range_a[0]),
            brake_high=float(p.brake_current_range_a[1]),
            brake_hold_low=max(1, round(p.brake_hold_range_s[0] / steps)),
            brake_hold_high=max(1, round(p.brake_hold_range_s[1] / steps)),
            reference_rpm=float(p.speed_reference_rpm),
            ramp_s=float(p.reference_ramp_s),
            period_s=float(p.sample_period_s),
        )
        #: The eq. (27) input of steps 0.. (grown by :meth:`exogenous_constants`).
        self._identification = np.empty(0)

    def nominal_parameters(self) -> dict[str, float]:
        p = self.parameters
        return {
            "torque_gain": 1.0,
            "torque_constant_nm_per_amp": p.torque_constant_nm_per_amp,
            "armature_resistance_ohm": p.armature_resistance_ohm,
            "inertia_kg_m2": p.inertia_kg_m2,
            "viscous_friction_nm_s_per_rad": p.viscous_friction_nm_s_per_rad,
            "coulomb_friction_nm": p.coulomb_friction_nm,
            "tachometer_gain_v_per_rpm": p.tachometer_gain_v_per_rpm,
        }

    def parameter_spread(self) -> np.ndarray:
        """Realistic mode: the bands of R, Km, J, both frictions and the tachometer gain (the
        torque gain is the faults' alone); paper mode: all fixed."""
        p = self.parameters
        if not self.realistic:
            return np.zeros(len(PARAMETERS))
        return np.array(
            [
                0.0,
                p.torque_constant_spread,
                p.resistance_spread,
                p.inertia_spread,
                p.friction_spread,
                p.friction_spread,
                p.tachometer_gain_spread,
            ]
        )

    def step_constants(self) -> tuple[Any, ...]:
        """:class:`DCMotorConstants` as a plain tuple (numba types it faster at the call)."""
        return tuple(self._constants)

    # -- state and exogenous inputs ---------------------------------------------------------
    def initial_state(
        self, rng: np.random.Generator, parameters: np.ndarray, options: Mapping[str, Any] | None
    ) -> np.ndarray:
        """Reads ``options["mode"]`` (``"closed_loop"``, the default, or ``"open_loop"`` for the
        eq. (27) input). Open loop, and closed loop in paper mode: motor at rest, no current,
        controller integrator empty; draws nothing. Closed loop in realistic mode: steady
        operation at the first set point -- the speed drawn around it
        (``initial_speed_spread``), the current that holds it against this episode's friction
        and the integrator that commands that current (the first brake step then settles
        within a few samples, before ``t_on``)."""
        mode = "closed_loop"
        if options is not None and options.get("mode") is not None:
            mode = options["mode"]
            if mode not in MODES:
                raise ValueError(f"options['mode'] must be one of {list(MODES)}, got {mode!r}")
        if mode == "open_loop":
            return np.array([0.0, 0.0, 0.0, 1.0, 0.0])
        if not self.realistic:
            return np.array([0.0, 0.0, 0.0, 0.0, 0.0])
        p = self.parameters
        speed = (
            p.speed_reference_rpm
            / RPM_PER_RAD_S
            * (1.0 + p.initial_speed_spread * rng.standard_normal())
        )
        current = self.holding_current(speed, np.asarray(parameters, np.float64))
        return np.array([current, speed, current / p.current_amplifier_gain_a_per_v, 0.0, 0.0])

    def new_exogenous_carry(self) -> np.ndarray:
        """The carry of a new episode's draws (see :func:`draw_block`): step 0, the first set
        point, neither process started."""
        first = self.parameters.speed_reference_rpm
        return np.array([0.0, first, first, -1.0, 0.0, -1.0])

    def exogenous_constants(self, carry: np.ndarray, n_steps: int) -> tuple[Any, ...]:
        """The constants of :func:`draw_block` for rows whose carries are ``carry``
        ``(n_rows, 6)`` and which draw blocks of ``n_steps`` steps: the eq. (27) input is
        tabulated from step 0 on, block by block (by numpy, the same numbers as
        :func:`identification_input`; the compiled draws need no sine)."""
        block = n_steps
        needed = int(carry[:, 0].max()) + block if len(carry) else 0
        if needed > len(self._identification):
            first = len(self._identification)
            self._identification = np.concatenate(
                [self._identification]
                + [_identification_block(start, block) for start in range(first, needed, block)]
            )
        return tuple(
            DCMotorExogenousConstants(self._noise_scale, self._identification, 0, **self._processes)
        )

    def draw_exogenous(
        self, rng: np.random.Generator, carry: tuple[float, ...] | None, out: np.ndarray
    ) -> tuple[float, ...]:
        """The noise of the four signals (``rng.normal(0, 1, (n, 4))`` times the sigmas), the
        eq. (27) input, then the set point (paper mode: the soft-start ramp to 2000 rpm;
        realistic: slew-limited steps between set points drawn at random times) and the brake
        current (paper mode 0; realistic: piecewise-constant levels). One compiled call
        (:func:`draw_block`); the carry is the next block's first step and the two processes'
        states."""
        # Noise columns: motor current, generator current, tachometer, reference. Drawn in
        # every mode, so a row's random stream does not depend on its mode.
        state = self.new_exogenous_carry() if carry is None else np.array(carry, np.float64)
        first_step, n_steps = int(state[0]), out.shape[0]
        block = np.empty(out.shape)
        constants = DCMotorExogenousConstants(
            self._noise_scale,
            _identification_block(first_step, n_steps),
            first_step,
            **self._processes,
        )
        _draw_kernel(rng, block, state, tuple(constants))
        out[...] = block
        return tuple(state.tolist())

    # -- physics (numpy-facing; the compiled per-row functions below are the implementation)
    def friction_torque(
        self, speed_rad_s: np.ndarray, physical: np.ndarray | None = None
    ) -> np.ndarray:
        """T_f(w) in N m: Stribeck + Coulomb (regularised sign) + viscous, with the parameters
        ``physical`` (``(n_parameters,)``, default nominal)."""
        q = self.nominal_parameter_values if physical is None else np.asarray(physical)
        w = kernel_array(speed_rad_s)
        out = np.empty_like(w)
        c = self._constants
        _friction_kernel(
            out.reshape(-1),
            w.reshape(-1),
            float(q[_TC]),
            float(q[_TC] * c.hump_per_coulomb),
            c.inv_stribeck,
            c.inv_smoothing,
        )
        return out + q[_B] * w

    def holding_current(
        self, speed_rad_s: float, physical: np.ndarray, brake_current_a: float = 0.0
    ) -> float:
        """The armature current whose torque ``g Km i`` balances the friction and the brake at
        a constant speed (eq. (2) in steady state)."""
        torque = float(
            self.friction_torque(np.array([speed_rad_s]), physical)[0]
        ) + self.parameters.torque_constant_nm_per_amp * brake_current_a * math.tanh(
            speed_rad_s / self.parameters.friction_smoothing_rad_s
        )
        return torque / (physical[_GAIN] * max(physical[_KM], 0.0))

    def integrate(
        self,
        speed_rad_s: np.ndarray,
        control_v: np.ndarray,
        physical: np.ndarray,
        brake_current_a: np.ndarray | float = 0.0,
        duration_s: float | None = None,
        n_substeps: int | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(current, speed)`` of every row after ``duration_s`` (default one sample) with the
        control signal ``control_v`` (B,) held, parameters ``physical`` ``(B, n_parameters)``
        and brake current ``(B,)``: classical RK4 in ``n_substeps`` sub-steps on the speed,
        the current the amplifier's (algebraic)."""
        p = self.parameters
        duration_s = p.sample_period_s if duration_s is None else float(duration_s)
        n_substeps = p.n_substeps if n_substeps is None else int(n_substeps)
        if n_substeps < 1:
            raise ValueError(f"n_substeps must be >= 1, got {n_substeps}")
        speed = np.array(speed_rad_s, dtype=np.float64, ndmin=1)
        batch = speed.shape[0]
        try:
            control = kernel_array(np.broadcast_to(control_v, (batch,)))
            brake = kernel_array(np.broadcast_to(brake_current_a, (batch,)))
            physical = kernel_array(np.broadcast_to(physical, (batch, len(PARAMETERS))).T)
        except ValueError:
            raise ValueError(
                f"speed, control and brake must have shape (B,) and physical "
                f"(B, {len(PARAMETERS)}) with B = {batch}, got {np.shape(control_v)}, "
                f"{np.shape(brake_current_a)} and {np.shape(physical)}"
            ) from None
        current = np.empty(batch)
        _integrate_rows(
            current,
            speed,
            control,
            brake,
            physical,
            duration_s / n_substeps,
            n_substeps,
            self.step_constants(),
        )
        return current, speed

    # -- control ----------------------------------------------------------------------------
    def reference_rpm(self, step: np.ndarray) -> np.ndarray:
        """Paper mode's noise-free reference at ``step``: the soft-start ramp, then the
        constant set point."""
        step = kernel_array(step, np.int64)
        out = np.empty(step.shape)
        p = self.parameters
        _reference_kernel(
            out.reshape(-1),
            step.reshape(-1),
            float(p.speed_reference_rpm),
            float(p.reference_ramp_s),
            float(p.sample_period_s),
        )
        return out

    def compile_kernels(self) -> None:
        physical = self.nominal_parameter_values
        self.friction_torque(np.array([1.0]), physical)
        self.integrate(np.array([1.0]), np.array([0.0]), physical[None, :])
        self.reference_rpm(np.array([0]))


# -- compiled per-row physics and control (the one implementation) ------------------------------
#: Where the friction's transcendental factors are exact constants in double precision:
#: ``tanh(x)`` is exactly +-1.0 for ``|x| >= 22`` and ``exp(-y)`` exactly 0.0 for ``y >= 746``
#: (the true values are within 2e-19 of 1 and below 2^-1076; fdlibm and glibc return these
#: constants by an explicit branch from about the same points; tests/test_dc_motor_plant.py checks
#: the C library this runs on). There (|w| > 137 rad/s with the default Stribeck speed, where the
#: motor runs almost all the time) the friction needs neither call, and the loop over rows can
#: be vectorised: a compiled tick of 1024 rows went from 640 us to 108 us, same doubles.
TANH_IS_ONE_ABOVE = 22.0
EXP_IS_ZERO_BELOW = -746.0


@jit(inline=True)
def _friction_saturated(w, coulomb, hump, inv_stribeck, inv_smoothing):
    """(friction, saturated) at speed ``w``: whether ``w`` lies where the friction's
    transcendental factors are exact constants, and the friction computed with them (branch-free,
    so that loops over rows calling it vectorise). When ``saturated`` the friction is the very
    double that :func:`_friction_exact` computes; otherwise it is meaningless."""
    scaled = w * inv_stribeck
    smoothed = w * inv_smoothing
    saturated = (-(scaled * scaled) <= EXP_IS_ZERO_BELOW) & (abs(smoothed) >= TANH_IS_ONE_ABOVE)
    # exp(-(scaled^2)) == 0.0 and tanh(smoothed) == copysign(1.0, smoothed) there, exactly.
    return (coulomb + hump * 0.0) * math.copysign(1.0, smoothed), saturated


@jit(inline=True)
def _friction_exact(w, coulomb, hump, inv_stribeck, inv_smoothing):
    """(friction, True): the Stribeck + Coulomb friction torque in N m at speed ``w`` (rad/s),
    without the viscous part, [T_C + (T_S - T_C) exp(-(w / w_S)^2)] tanh(w / w_eps)."""
    friction, saturated = _friction_saturated(w, coulomb, hump, inv_stribeck, inv_smoothing)
    if saturated:
        return friction, True
    scaled = w * inv_stribeck
    return (coulomb + hump * math.exp(-(scaled * scaled))) * math.tanh(w * inv_smoothing), True


@jit
def _friction_row(w, coulomb, hump, inv_stribeck, inv_smoothing):
    """Stribeck + Coulomb friction torque in N m at speed ``w`` (see :func:`_friction_exact`)."""
    return _friction_exact(w, coulomb, hump, inv_stribeck, inv_smoothing)[0]


class DCMotorRow(NamedTuple):
    """One row's coefficients of eq. (2) over a sample (:func:`_integrate_rows`)."""

    #: The armature current commanded (A): amplifier gain x C_m.
    command_a: float
    #: Torque gain x Km (the torque per ampere produced).
    gain_km: float
    #: Back-EMF constant Ke (V s/rad), proportional to Km.
    ke: float
    inv_r: float
    inv_j: float
    #: Viscous friction B.
    linear: float
    #: Coulomb friction plus the brake torque.
    coulomb: float
    #: The Stribeck hump T_S - T_C.
    hump: float


@jit(inline=True)
def _rate_row(w, row, c, friction_of):
    """(dw/dt, armature current, friction valid) of one row (a :class:`DCMotorRow`; ``c`` the
    :class:`DCMotorConstants`): the amplifier's current (the command, within what the supply
    allows at this speed: ``(+-V - Ke w) / R``) and eq. (2) with the friction (and the brake,
    folded into ``coulomb``) from ``friction_of`` (:func:`_friction_exact` or
    :func:`_friction_saturated`)."""
    emf = row.ke * w
    current = min(
        max(row.command_a, (-c.voltage_limit - emf) * row.inv_r),
        (c.voltage_limit - emf) * row.inv_r,
    )
    friction, valid = friction_of(w, row.coulomb, row.hump, c.inv_stribeck, c.inv_smoothing)
    return (row.gain_km * current - friction - row.linear * w) * row.inv_j, current, valid


@jit(inline=True)
def _rk4_substep(w, row, h, c, friction_of):
    """``(w, friction valid at every stage)`` of one row after one classical RK4 sub-step of
    length ``h``."""
    half = 0.5 * h
    a, _, a_valid = _rate_row(w, row, c, friction_of)
    b, _, b_valid = _rate_row(w + half * a, row, c, friction_of)
    c_, _, c_valid = _rate_row(w + half * b, row, c, friction_of)
    d, _, d_valid = _rate_row(w + h * c_, row, c, friction_of)
    return (w + h / 6.0 * (a + 2.0 * b + 2.0 * c_ + d), a_valid & b_valid & c_valid & d_valid)


@jit(inline=True)
def _integrate_rows(current, speed, control, brake, physical, h, n_substeps, constants):
    """In place: every row's speed ``(B,)`` after ``n_substeps`` RK4 sub-steps of length ``h``
    with the control signals ``(B,)``, brake currents ``(B,)`` and parameters
    ``(n_parameters, B)``; ``current`` ``(B,)`` receives the armature current at the end.

    Two passes, one result: first every row with the saturated friction, branch-free with the
    rows in the inner loop (LLVM vectorises it); then the rows that left the saturated region
    at some RK4 stage (open loop's speed reversals, start-up from rest) again from their start,
    with the exact friction. Every row ends with the numbers of the exact friction alone.
    """
    c = DCMotorConstants(*constants)
    batch = speed.shape[0]
    command = np.empty(batch)
    gain_km = np.empty(batch)
    ke = np.empty(batch)
    inv_r = np.empty(batch)
    inv_j = np.empty(batch)
    coulomb = np.empty(batch)
    hump = np.empty(batch)
    for r in range(batch):
        # A drifting Km is floored at 0 (a long incipient fault could drive it past zero).
        km = max(physical[_KM, r], 0.0)
        command[r] = c.amplifier_gain * control[r]
        gain_km[r] = physical[_GAIN, r] * km
        ke[r] = c.emf_per_km * km
        inv_r[r] = 1.0 / physical[_R, r]
        inv_j[r] = 1.0 / physical[_J, r]
        coulomb[r] = physical[_TC, r] + c.brake_km * brake[r]
        hump[r] = physical[_TC, r] * c.hump_per_coulomb
    linear = physical[_B]
    start = speed.copy()
    valid = np.ones(batch, dtype=np.bool_)
    for _ in range(n_substeps):
        for r in range(batch):
            row = DCMotorRow(
                command[r], gain_km[r], ke[r], inv_r[r], inv_j[r], linear[r], coulomb[r], hump[r]
            )
            speed[r], stage_valid = _rk4_substep(speed[r], row, h, c, _friction_saturated)
            valid[r] = valid[r] & stage_valid
    for r in range(batch):
        if not valid[r]:
            w = start[r]
            row = DCMotorRow(
                command[r], gain_km[r], ke[r], inv_r[r], inv_j[r], linear[r], coulomb[r], hump[r]
            )
            for _ in range(n_substeps):
                w, _ = _rk4_substep(w, row, h, c, _friction_exact)
            speed[r] = w
        emf = ke[r] * speed[r]
        current[r] = min(
            max(command[r], (-c.voltage_limit - emf) * inv_r[r]), (c.voltage_limit - emf) * inv_r[r]
        )


@jit
def _reference_row(step, reference_rpm, ramp_s, sample_period_s):
    """Noise-free soft-start reference at ``step``: the ramp, then the set point."""
    if ramp_s <= 0.0:
        return reference_rpm
    return reference_rpm * min(step * sample_period_s / ramp_s, 1.0)


@jit
def _friction_kernel(out, w, coulomb, hump, inv_stribeck, inv_smoothing):
    for r in range(w.shape[0]):
        out[r] = _friction_row(w[r], coulomb, hump, inv_stribeck, inv_smoothing)


@jit
def _reference_kernel(out, step, reference_rpm, ramp_s, sample_period_s):
    for r in range(step.shape[0]):
        out[r] = _reference_row(step[r], reference_rpm, ramp_s, sample_period_s)


@jit(inline=True)
def draw_block(rng, out, carry, constants):
    """One episode's exogenous block into ``out`` ``(n_steps, 7)``: the draws of numpy's
    ``rng.normal(0.0, 1.0, (n, 4)) * noise_scale`` (C order), the eq. (27) input, then the set
    point and the brake current. ``carry`` (float64 ``(6,)``, updated in place) is the block's
    first step, the set point, its target, the steps left at the target, the brake current
    and the steps left at it (a negative count = not started); ``constants`` is
    :meth:`DCMotorPlant.exogenous_constants` (its table holds the eq. (27) input from its
    first step on)."""
    c = DCMotorExogenousConstants(*constants)
    noise_scale, identification, slew = c.noise_scale, c.identification, c.slew
    first_step = np.int64(carry[0])
    setpoint, target, setpoint_left = carry[1], carry[2], np.int64(carry[3])
    brake, brake_left = carry[4], np.int64(carry[5])
    n_steps = out.shape[0]
    offset = first_step - c.table_start
    for k in range(n_steps):
        for j in range(4):
            out[k, j] = rng.normal(0.0, 1.0) * noise_scale[j]
        out[k, 4] = identification[offset + k]
    if not c.realistic:
        for k in range(n_steps):
            out[k, 5] = _reference_row(first_step + k, c.reference_rpm, c.ramp_s, c.period_s)
            out[k, 6] = 0.0
    else:
        if setpoint_left < 0:
            # The first set point is held for a drawn time before the first change.
            setpoint = target = c.first_setpoint
            setpoint_left = rng.integers(c.hold_low, c.hold_high + 1)
        if brake_left < 0:
            brake = rng.uniform(c.brake_low, c.brake_high)
            brake_left = rng.integers(c.brake_hold_low, c.brake_hold_high + 1)
        for k in range(n_steps):
            if setpoint_left == 0:
                target = rng.uniform(c.setpoint_low, c.setpoint_high)
                setpoint_left = rng.integers(c.hold_low, c.hold_high + 1)
            setpoint += min(max(target - setpoint, -slew), slew)
            out[k, 5] = setpoint
            setpoint_left -= 1
            if brake_left == 0:
                brake = rng.uniform(c.brake_low, c.brake_high)
                brake_left = rng.integers(c.brake_hold_low, c.brake_hold_high + 1)
            out[k, 6] = brake
            brake_left -= 1
    carry[0], carry[1], carry[2] = first_step + n_steps, setpoint, target
    carry[3], carry[4], carry[5] = setpoint_left, brake, brake_left


@jit
def _draw_kernel(rng, out, carry, constants):
    draw_block(rng, out, carry, constants)


# -- the plant's three functions of the simulation step (fdi_gym.plants.base) -----------------
@jit(inline=True)
def measure(observation, state, exogenous, position, step, parameters, constants):
    """Every row's true signals plus noise (observation entries 0-3): motor current, generator
    (brake) current, tachometer (the row's own gain), and the noisy reference (0 in open
    loop)."""
    for i in range(observation.shape[0]):
        k = position[i]
        speed_rpm = state[_SPEED, i] * RPM_PER_RAD_S
        observation[i, 0] = state[_CURRENT, i] + exogenous[k, i, 0]
        observation[i, 1] = exogenous[k, i, 6] + exogenous[k, i, 1]
        observation[i, 2] = parameters[_TACHO, i] * speed_rpm + exogenous[k, i, 2]
        if state[_OPEN_LOOP, i] != 0.0:
            observation[i, 3] = 0.0
        else:
            observation[i, 3] = exogenous[k, i, 5] + exogenous[k, i, 3]


@jit(inline=True)
def control(observation, state, exogenous, position, step, parameters, constants):
    """The PI on the speed read off each row's reported tachometer signal (observation entry
    2, with the nominal gain; or eq. (27) in open loop) -> C_m, entry 4, saturated;
    conditional-integration anti-windup. The sample's brake current into the state."""
    c = DCMotorConstants(*constants)
    limit, kp, ki, tachometer = (
        c.control_limit,
        c.kp,
        c.ki_times_period,
        c.tachometer_nominal_v_per_rpm,
    )
    for i in range(observation.shape[0]):
        state[_BRAKE, i] = exogenous[position[i], i, 6]
        if state[_OPEN_LOOP, i] != 0.0:
            observation[i, 4] = min(max(exogenous[position[i], i, 4], -limit), limit)
            continue
        error_rpm = observation[i, 3] - observation[i, 2] / tachometer
        integral = state[_INTEGRAL, i]
        unsaturated = kp * error_rpm + integral
        observation[i, 4] = min(max(unsaturated, -limit), limit)
        # Conditional integration: do not wind up further into the saturation.
        winding_up = (unsaturated > limit and error_rpm > 0.0) or (
            unsaturated < -limit and error_rpm < 0.0
        )
        if not winding_up:
            state[_INTEGRAL, i] = integral + ki * error_rpm


@jit(inline=True)
def advance(state, applied, physical, constants):
    """Every row's speed to ``k + 1`` with C_m held over the sample (zero-order hold) through
    the ideal current amplifier, RK4 over all rows at once; the current at ``k + 1``."""
    c = DCMotorConstants(*constants)
    _integrate_rows(
        state[_CURRENT],
        state[_SPEED],
        applied[0],
        state[_BRAKE],
        physical,
        c.sample_period_s / c.n_substeps,
        c.n_substeps,
        constants,
    )
