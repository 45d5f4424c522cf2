"""Two-tank hybrid hydraulic system (messai2005 §IV, benchmark AS193 of the CNRS / GDR MACS).

Two cylindrical tanks R1, R2, joined at the bottom by pipe C1 (valve V3) and at
``upper_pipe_height_m`` by pipe C2 (valve V4), fed by on/off pumps P1, P2 and drained by on/off
valves V1, V2. Torricelli model, eqs. (2)-(7)::

    Q_P1 = D P1                Q_P2 = D P2
    Q_1  = A sqrt(2 g h1) V1   Q_2  = A sqrt(2 g h2) V2
    Q_3  = A sgn(h1 - h2) sqrt(2 g |h1 - h2|) V3
    Q_4  = A sgn(a - b) sqrt(2 g |a - b|) V4,   a = max(h1, 0.5), b = max(h2, 0.5)
    S dh1/dt = Q_P1 - Q_1 - Q_3 - Q_4 - Q_leak1
    S dh2/dt = Q_P2 + Q_3 + Q_4 - Q_2 - Q_leak2

``Q_leak_i = A_leak_i sqrt(2 g h_i)`` is an orifice of section ``A_leak_i`` at the bottom of tank
i, zero in a healthy plant; the leak fault opens it. The tanks are ``tank_height_m`` tall and
open at the top: a tank that reaches its rim overflows, so its level stays at the rim and the
excess inflow is lost. Levels are kept in ``[0, tank_height_m]``, never negative, never NaN.

P1, V1, V3, V4 are driven by the supervisory controller of messai2005 Table 1 (see
:data:`CONTROL_TABLE`); P2 and V2 are uncontrolled disturbances switched by PRBS.

Variation (:mod:`fdi_gym.plants.variation`; ranges and sources in ``docs/two_tanks.md``). In the
``"realistic"`` mode every episode has its own pump flows and orifice sections (each pump, outlet
and pipe its own, drawn in a tolerance band), the pump flows wander slowly (an
Ornstein-Uhlenbeck factor per pump) and a small random inflow disturbs each tank; the episode
starts from steady operation (a fault-free warm-up under the controller before step 0), and the
supervisor closes V1 for a short function test at a fixed period (so a drain valve blocked open
shows). The ``"paper"`` mode is messai2005's setting: every orifice ``A``, both pumps ``D``, no
process disturbance, both levels at 0.5 m with the controlled actuators closed, no valve test
(its observations are those of ``TwoTanks-Fault-v0`` bit for bit).
"""

from __future__ import annotations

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
from fdi_gym.plants.prbs import NEW_SEQUENCE, check_run_length, prbs_fill
from fdi_gym.plants.variation import REALISTIC, check_variation, ou_step

HOLD = -1
"""Controller table entry meaning "keep the previous command"."""

#: messai2005 Table 1, indexed ``[row, column, actuator]`` with actuators ``(P1, V1, V3, V4)``.
#: Rows by the tank-2 level of the previous sample ``h2(k-1)``: 0 = ``h2 >= M2``,
#: 1 = ``M2 > h2 > m2``, 2 = ``m2 >= h2``. Columns by the current tank-1 level ``h1(k)``:
#: 0 = ``h1 >= M1``, 1 = ``M1 > h1 > m1``, 2 = ``m1 >= h1``.
#:
#: The middle row's two outer cells are SWAPPED with respect to the extracted paper text, which
#: reads "h1 >= M1: P1=1 V1=hold V3=0 V4=0" and "m1 >= h1: P1=hold V1=1 V3=1 V4=1" -- that
#: would fill a full tank 1 and drain an empty one. Swapped, the controller does what the paper
#: says it does (keeps both levels in their bands). This is a reading of a garbled table, not a
#: fact from the paper (see ../shared/papers/READING-NOTES.md).
CONTROL_TABLE = np.array(
    [
        # h1 >= M1              M1 > h1 > m1            m1 >= h1
        [[0, 1, 1, 1], [HOLD, HOLD, 1, 1], [0, 0, 1, 1]],  # h2 >= M2
        [[HOLD, 1, 1, 1], [HOLD, HOLD, HOLD, HOLD], [1, HOLD, 0, 0]],  # M2 > h2 > m2
        [[0, 0, 1, 1], [HOLD, HOLD, 1, 1], [1, 0, 1, 1]],  # m2 >= h2
    ],
    dtype=np.int8,
)


@dataclass(frozen=True)
class TwoTanksParameters:
    """Physical, control and simulation constants of the two-tank plant (SI units).

    ``pipe_section_m2`` (the effective section ``A`` of the outlets and pipes) is not given in
    messai2005; 2.3e-5 m^2 is the AMIRA DTS200 three-tank rig's 0.5 cm^2 pipe times its
    outflow coefficient of about 0.46 (the rig shares S and D with this benchmark).
    """

    tank_section_m2: float = 0.0154
    tank_height_m: float = 1.0
    pump_flow_m3_s: float = 1e-4
    pipe_section_m2: float = 2.3e-5
    upper_pipe_height_m: float = 0.5
    gravity_m_s2: float = 9.81
    #: Control bands of messai2005 eqs. (8)-(9): m1 <= h1 <= M1, m2 <= h2 <= M2.
    band_tank1_m: tuple[float, float] = (0.4, 0.6)
    band_tank2_m: tuple[float, float] = (0.2, 0.75)
    #: PRBS run lengths of the disturbances P2 and V2, in samples (= seconds).
    run_length_p2: tuple[int, int] = (10, 30)
    run_length_v2: tuple[int, int] = (30, 50)
    #: Level-sensor noise: Gaussian, 1 % of the 1 m span.
    level_noise_std_m: float = 0.01
    #: Span of the level transducers; readings are clipped to it (room for noise and bias
    #: around the physical 0..1 m).
    sensor_range_m: tuple[float, float] = (-0.2, 1.2)
    #: Initial levels of both tanks (messai2005 fault runs start from 0.5 m).
    initial_level_m: tuple[float, float] = (0.5, 0.5)
    sample_period_s: float = 1.0
    #: RK4 sub-steps per sample (tests/test_two_tanks_plant.py shows the convergence).
    n_substeps: int = 4
    #: ``"realistic"`` (per-episode variation, below) or ``"paper"`` (messai2005's fixed
    #: setting); see :mod:`fdi_gym.plants.variation`. The fields below act in realistic mode
    #: only; their sources are in docs/two_tanks.md.
    variation: str = REALISTIC
    #: Relative half-width of the uniform band of each pump's flow (P1, P2 drawn apart).
    pump_flow_spread: float = 0.05
    #: Relative half-width of the band of each orifice's effective section (V1, V2 outlets,
    #: C1 and C2 pipes drawn apart).
    section_spread: float = 0.10
    #: Slowly varying pump flow: stationary relative std and correlation time (s) of each
    #: pump's flow factor (Ornstein-Uhlenbeck, sampled exactly every ``process_hold_s``).
    pump_flow_wander_std: float = 0.02
    pump_flow_wander_time_s: float = 300.0
    #: Random inflow into each tank (m^3/s), a new independent value every ``process_hold_s``.
    inflow_disturbance_std_m3_s: float = 1.5e-6
    #: The process disturbances above are held this many samples (s) between draws: 10 s is
    #: short against the 300 s wander and the tanks' ~100 s cycles, and keeps the per-step
    #: draws (the cost of a step at large batches) near v0's.
    process_hold_s: int = 10
    #: Fault-free closed-loop operation simulated before step 0 (s), from levels drawn in the
    #: bands and random commands: the episode starts in steady operation.
    warm_up_s: int = 1000
    #: Valve function test: the supervisor commands V1 closed for ``valve_test_duration_s``
    #: every ``valve_test_period_s`` (phase drawn per episode).
    valve_test_period_s: int = 400
    valve_test_duration_s: int = 20

    def __post_init__(self) -> None:
        check_variation(self.variation)
        non_negative = (
            "pump_flow_spread",
            "section_spread",
            "pump_flow_wander_std",
            "inflow_disturbance_std_m3_s",
        )
        check_non_negative(self, non_negative)
        check_half_widths(self, ("pump_flow_spread", "section_spread"))
        check_positive(self, ("pump_flow_wander_time_s",))
        if (
            isinstance(self.process_hold_s, bool)
            or not isinstance(self.process_hold_s, int)
            or self.process_hold_s < 1
        ):
            raise ValueError(
                f"process_hold_s must be an int >= 1 (seconds), got {self.process_hold_s!r}"
            )
        for name in ("warm_up_s", "valve_test_period_s", "valve_test_duration_s"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"{name} must be an int >= 0 (seconds), got {value!r}")
        if not 0 <= self.valve_test_duration_s <= self.valve_test_period_s:
            raise ValueError(
                f"valve_test_duration_s must lie in [0, valve_test_period_s="
                f"{self.valve_test_period_s}], got {self.valve_test_duration_s!r}"
            )
        positive = (
            "tank_section_m2",
            "tank_height_m",
            "pump_flow_m3_s",
            "pipe_section_m2",
            "gravity_m_s2",
            "sample_period_s",
        )
        check_positive(self, positive)
        if not 0 <= self.upper_pipe_height_m <= self.tank_height_m:
            raise ValueError(
                f"upper_pipe_height_m must lie in [0, tank_height_m={self.tank_height_m}], "
                f"got {self.upper_pipe_height_m!r}"
            )
        check_substeps(self.n_substeps)
        if not self.level_noise_std_m >= 0:
            raise ValueError(f"level_noise_std_m must be >= 0, got {self.level_noise_std_m!r}")
        for name in ("band_tank1_m", "band_tank2_m", "sensor_range_m", "initial_level_m"):
            low, high = getattr(self, name)
            if name == "initial_level_m":
                ok = 0 <= low <= self.tank_height_m and 0 <= high <= self.tank_height_m
            else:
                ok = low < high
            if not ok:
                raise ValueError(f"{name} is not a valid pair of levels: {(low, high)!r}")


#: Index of each actuator in the observation's actuator block.
ACTUATORS = ("P1", "P2", "V1", "V2", "V3", "V4")
_P1, _P2, _V1, _V2, _V3, _V4 = range(6)


class TwoTanksConstants(NamedTuple):
    """The compiled functions' constants (:meth:`TwoTanksPlant.step_constants`)."""

    table: np.ndarray
    m1: float
    big_m1: float
    m2: float
    big_m2: float
    sample_period_s: float
    n_substeps: int
    two_g: float
    upper_pipe_m: float
    tank_section_m2: float
    tank_height_m: float


class TwoTanksPhysics(NamedTuple):
    """The physical constants of the compiled physics (:func:`_rate`,
    :func:`_integrate_columns`)."""

    two_g: float
    upper_pipe_m: float
    tank_section_m2: float
    tank_height_m: float


class ControlBands(NamedTuple):
    """Table 1 and its level bands (:func:`_table_update`)."""

    table: np.ndarray
    m1: float
    big_m1: float
    m2: float
    big_m2: float


class TwoTanksExogenousConstants(NamedTuple):
    """The constants of :func:`draw_block` (:meth:`TwoTanksPlant.exogenous_constants`, a plain
    tuple at the call; named in compiled code)."""

    noise_std: float
    #: The PRBS run lengths (samples) of P2 and V2.
    p2_low: int
    p2_high: int
    v2_low: int
    v2_high: int
    realistic: bool
    wander_std: float
    #: The pump-flow wander's decay per hold.
    wander_decay: float
    disturbance_std: float
    #: Samples each process disturbance is held.
    hold: int
    test_period: int
    test_duration: int


class TwoTanksActuators(NamedTuple):
    """One row's applied actuator signals (order :data:`ACTUATORS`)."""

    p1: float
    p2: float
    v1: float
    v2: float
    v3: float
    v4: float


class TwoTanksRow(NamedTuple):
    """One row's flows and sections over a sample (order of :data:`PARAMETERS`), for
    :func:`_rate`."""

    #: The pumps' current flows (m^3/s): the parameter times the flow factor.
    pump1_flow: float
    pump2_flow: float
    outlet1_section: float
    outlet2_section: float
    lower_pipe_section: float
    upper_pipe_section: float
    leak1_section: float
    leak2_section: float
    #: The inflow disturbances (m^3/s).
    disturbance1: float
    disturbance2: float


#: Rows of the state array: the levels, the held commands (P1, V1, V3, V4) of the previous
#: sample, the reported tank-2 level of the previous sample (Table 1 reads h2(k-1)), and the
#: process disturbances of the current sample (copied from the exogenous block by ``control``,
#: held over the sample by ``advance``).
STATE = (
    "level1_m",
    "level2_m",
    "P1_held",
    "V1_held",
    "V3_held",
    "V4_held",
    "level2_reported_prev_m",
    "pump1_flow_factor",
    "pump2_flow_factor",
    "inflow_disturbance1_m3_s",
    "inflow_disturbance2_m3_s",
)
_LEVEL1, _LEVEL2, _HELD, _LEVEL2_PREV, _DISTURBANCE = 0, 1, 2, 6, 7
#: Columns of the exogenous block: the level-sensor noise, the PRBS disturbances, the process
#: disturbances (factors 1 and flows 0 in paper mode) and the valve test (1 = V1 closed).
EXOGENOUS = (
    "level1_noise_m",
    "level2_noise_m",
    "P2",
    "V2",
    "pump1_flow_factor",
    "pump2_flow_factor",
    "inflow_disturbance1_m3_s",
    "inflow_disturbance2_m3_s",
    "V1_test_closed",
)
#: The per-row parameters (the pumps' flows, the orifices' effective sections, the leaks).
PARAMETERS = (
    "pump1_flow_m3_s",
    "pump2_flow_m3_s",
    "outlet1_section_m2",
    "outlet2_section_m2",
    "lower_pipe_section_m2",
    "upper_pipe_section_m2",
    "leak_section_tank1_m2",
    "leak_section_tank2_m2",
)


class TwoTanksPlant(Plant):
    """Batched two-tank plant in closed loop with the Table 1 supervisory controller.

    Step ``k`` (every ``sample_period_s``), in the order of :mod:`fdi_gym.plants.base`:

    1. the level sensors read ``h(k)`` plus Gaussian noise; sensor faults act; the readings are
       clipped to ``sensor_range_m``;
    2. the controller sets P1, V1, V3, V4 from the reported ``h1(k)`` and ``h2(k-1)`` (Table 1;
       ``h2(-1)`` is the initial level); P2, V2 take their PRBS values;
    3. the observation is the two readings and the six *commanded* actuator signals;
    4. actuator and process faults act, and the levels are integrated to ``h(k+1)`` by RK4.
    """

    sensor_names = ("level1_m", "level2_m")
    actuator_names = ACTUATORS
    parameter_names = PARAMETERS
    state_names = STATE
    exogenous_names = EXOGENOUS

    def __init__(self, parameters: TwoTanksParameters | None = None) -> None:
        self.parameters = parameters or TwoTanksParameters()
        p = self.parameters
        self.sample_period_s = p.sample_period_s
        self.sensor_noise_std = (p.level_noise_std_m, p.level_noise_std_m)
        self.observation_low = np.array([p.sensor_range_m[0]] * 2 + [0.0] * 6)
        self.observation_high = np.array([p.sensor_range_m[1]] * 2 + [1.0] * 6)
        m1, big_m1 = p.band_tank1_m
        m2, big_m2 = p.band_tank2_m
        p2_low, p2_high = check_run_length(p.run_length_p2)
        v2_low, v2_high = check_run_length(p.run_length_v2)
        self.realistic = p.variation == REALISTIC
        self._exogenous_constants = tuple(
            TwoTanksExogenousConstants(
                noise_std=float(p.level_noise_std_m),
                p2_low=p2_low,
                p2_high=p2_high,
                v2_low=v2_low,
                v2_high=v2_high,
                realistic=self.realistic,
                wander_std=float(p.pump_flow_wander_std),
                wander_decay=math.exp(
                    -p.process_hold_s * p.sample_period_s / p.pump_flow_wander_time_s
                ),
                disturbance_std=float(p.inflow_disturbance_std_m3_s),
                hold=int(p.process_hold_s),
                test_period=max(int(p.valve_test_period_s), 1),
                test_duration=int(p.valve_test_duration_s),
            )
        )
        self._physics = TwoTanksPhysics(
            2.0 * p.gravity_m_s2, p.upper_pipe_height_m, p.tank_section_m2, p.tank_height_m
        )
        self._constants = TwoTanksConstants(
            CONTROL_TABLE,
            float(m1),
            float(big_m1),
            float(m2),
            float(big_m2),
            float(p.sample_period_s),
            int(p.n_substeps),
            *self._physics,
        )

    def nominal_parameters(self) -> dict[str, float]:
        p = self.parameters
        return {
            "pump1_flow_m3_s": p.pump_flow_m3_s,
            "pump2_flow_m3_s": p.pump_flow_m3_s,
            "outlet1_section_m2": p.pipe_section_m2,
            "outlet2_section_m2": p.pipe_section_m2,
            "lower_pipe_section_m2": p.pipe_section_m2,
            "upper_pipe_section_m2": p.pipe_section_m2,
            "leak_section_tank1_m2": 0.0,
            "leak_section_tank2_m2": 0.0,
        }

    def parameter_spread(self) -> np.ndarray:
        """Realistic mode: ``pump_flow_spread`` on both pumps, ``section_spread`` on the four
        orifices, the leaks fixed (fault-only); paper mode: all fixed."""
        p = self.parameters
        if not self.realistic:
            return np.zeros(len(PARAMETERS))
        return np.array([p.pump_flow_spread] * 2 + [p.section_spread] * 4 + [0.0] * 2)

    def step_constants(self) -> tuple[Any, ...]:
        """:class:`TwoTanksConstants` as a plain tuple (numba types it faster at the call)."""
        return tuple(self._constants)

    # -- state and exogenous inputs ---------------------------------------------------------
    def initial_state(
        self, rng: np.random.Generator, parameters: np.ndarray, options: Mapping[str, Any] | None
    ) -> np.ndarray:
        """The state at step 0.

        Paper mode: both levels at ``initial_level_m`` (messai2005's fault runs), the controlled
        actuators off/closed; draws nothing. Realistic mode: steady operation -- levels drawn
        uniformly in the control bands and random commands, then ``warm_up_s`` seconds of
        fault-free closed loop with this episode's ``parameters`` and its own noise and
        disturbances (from ``rng``); step 0 continues from there. ``options["initial_level_m"]``
        (a pair of levels in metres) starts at those levels with the actuators closed and no
        warm-up, in either mode."""
        p = self.parameters
        requested = None if options is None else options.get("initial_level_m")
        if requested is not None:
            initial = tuple(requested)
            if len(initial) != 2 or not all(0 <= h <= p.tank_height_m for h in initial):
                raise ValueError(
                    f"options['initial_level_m'] must be two levels in [0, {p.tank_height_m}] m,"
                    f" got {requested!r}"
                )
        else:
            initial = p.initial_level_m
        h1, h2 = (float(h) for h in initial)
        # Commands of the previous sample: all off/closed at start; h2(-1) is the initial h2;
        # no process disturbance yet (control writes the sample's own before advance reads it).
        state = np.array([h1, h2, 0.0, 0.0, 0.0, 0.0, h2, 1.0, 1.0, 0.0, 0.0])
        if not self.realistic or requested is not None or p.warm_up_s == 0:
            return state
        (m1, big_m1), (m2, big_m2) = p.band_tank1_m, p.band_tank2_m
        state[_LEVEL1] = rng.uniform(m1, big_m1)
        state[_LEVEL2] = state[_LEVEL2_PREV] = rng.uniform(m2, big_m2)
        state[_HELD : _HELD + 4] = rng.integers(0, 2, 4)
        column = np.ascontiguousarray(state[:, None])
        exogenous = np.empty((int(p.warm_up_s), 1, len(EXOGENOUS)))
        _warm_up(
            rng,
            column,
            np.ascontiguousarray(np.asarray(parameters, np.float64)[:, None]),
            exogenous,
            self.step_constants(),
            self.new_exogenous_carry(),
            self._exogenous_constants,
        )
        return column[:, 0].copy()

    def new_exogenous_carry(self) -> np.ndarray:
        """The carry of a new episode's draws, :data:`NEW_CARRY` (see :func:`draw_block`)."""
        return np.array(NEW_CARRY, dtype=np.float64)

    def exogenous_constants(self, carry: np.ndarray, n_steps: int) -> tuple[Any, ...]:
        """The constants of :func:`draw_block` (the same for every row)."""
        return self._exogenous_constants

    def draw_exogenous(
        self, rng: np.random.Generator, carry: tuple[float, ...] | None, out: np.ndarray
    ) -> tuple[float, ...]:
        """The level noise, the P2 and V2 sequences, then (realistic mode) the pump-flow
        factors, the inflow disturbances and the valve test (:func:`draw_block`, one compiled
        call); the carry is the two PRBS carries ``(value, samples left)``, the two flow
        factors, the two inflows, the samples left in their hold and the valve test's clock.
        In paper mode the draws of ``rng.standard_normal((n, 2)) * sigma`` and two
        :func:`prbs_block` calls only (the process columns are 1, 0 and "no test")."""
        state = self.new_exogenous_carry() if carry is None else np.array(carry, np.float64)
        block = np.empty(out.shape)
        _draw_kernel(rng, block, state, self._exogenous_constants)
        out[...] = block
        return tuple(state.tolist())

    # -- physics ----------------------------------------------------------------------------
    # The physics and the controller run in compiled per-row functions (module level, below);
    # the methods here are their batched numpy entry points, for models and tests.
    def level_rate(
        self, level_m: np.ndarray, actuators: np.ndarray, physical: np.ndarray
    ) -> np.ndarray:
        """dh/dt in m/s, shape ``(B, 2)``, from levels ``(B, 2)``, applied actuator signals
        ``(B, 6)`` (order :data:`ACTUATORS`) and parameters ``(B, 8)`` (order
        :attr:`parameter_names`), without process disturbances. Eqs. (2)-(7) plus the leak
        orifices."""
        level_m, actuators, physical = _batch_arrays(level_m, actuators, physical)
        rate = np.empty_like(level_m)
        _level_rate_kernel(rate, level_m, actuators, physical, self._physics)
        return rate

    def integrate(
        self,
        level_m: np.ndarray,
        actuators: np.ndarray,
        physical: np.ndarray,
        duration_s: float | None = None,
        n_substeps: int | None = None,
    ) -> np.ndarray:
        """Levels after ``duration_s`` (default one sample) with constant actuators and
        parameters ``(B, 8)`` and no process disturbance: classical RK4 with a fixed sub-step
        of ``sample_period_s / n_substeps`` (``n_substeps`` defaults to the parameters'; a
        duration that is not a whole number of sub-steps gets the next whole number, evenly
        spaced), each result clipped to
        ``[0, tank_height_m]`` (a dry tank stays dry, a full one overflows)."""
        p = self.parameters
        duration_s = p.sample_period_s if duration_s is None else float(duration_s)
        n_substeps = p.n_substeps if n_substeps is None else int(n_substeps)
        if n_substeps < 1:
            raise ValueError(f"n_substeps must be >= 1 (per sample period), got {n_substeps}")
        if not (np.isfinite(duration_s) and duration_s >= 0):
            raise ValueError(f"duration_s must be a finite number >= 0, got {duration_s!r}")
        # Rounded first so that e.g. 3 x 0.1 s at 10 sub-steps/s gives 3, not 4, sub-steps.
        total_substeps = max(1, math.ceil(round(duration_s / p.sample_period_s * n_substeps, 9)))
        level_m, actuators, physical = _batch_arrays(level_m, actuators, physical)
        level = level_m.copy()
        _integrate_kernel(level, actuators, physical, duration_s, total_substeps, self._physics)
        return level

    # -- control ----------------------------------------------------------------------------
    def control(
        self, level1_m: np.ndarray, level2_prev_m: np.ndarray, previous: np.ndarray
    ) -> np.ndarray:
        """Table 1: commands (P1, V1, V3, V4), shape ``(B, 4)``, from the reported ``h1(k)``,
        ``h2(k-1)`` and the previous commands."""
        command = np.array(previous, dtype=np.float64, order="C")
        if command.ndim != 2 or command.shape[1] != 4:
            raise ValueError(f"previous commands must have shape (B, 4), got {command.shape}")
        level1 = kernel_array(
            np.broadcast_to(np.asarray(level1_m, dtype=np.float64), command.shape[:1])
        )
        level2 = kernel_array(
            np.broadcast_to(np.asarray(level2_prev_m, dtype=np.float64), command.shape[:1])
        )
        held = np.ascontiguousarray(command.T)
        c = self._constants
        _control_kernel(held, level1, level2, ControlBands(c.table, c.m1, c.big_m1, c.m2, c.big_m2))
        return np.ascontiguousarray(held.T)

    def compile_kernels(self) -> None:
        level = np.full((1, 2), 0.5 * self.parameters.tank_height_m)
        actuators = np.zeros((1, 6))
        physical = self.nominal_parameter_values[None, :]
        self.level_rate(level, actuators, physical)
        self.integrate(level, actuators, physical)
        self.control(level[:, 0], level[:, 1], np.zeros((1, 4)))


# -- compiled per-row physics (the one implementation) ----------------------------------------
def _batch_arrays(
    level_m: np.ndarray, actuators: np.ndarray, physical: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Float64 arrays of shapes ``(B, 2)``, ``(B, 6)``, ``(B, 8)`` (row vectors broadcast)."""
    level_m = kernel_array(level_m)
    if level_m.ndim != 2 or level_m.shape[1] != 2:
        raise ValueError(f"level_m must have shape (B, 2), got {level_m.shape}")
    batch = level_m.shape[0]
    try:
        actuators = np.broadcast_to(np.asarray(actuators, dtype=np.float64), (batch, 6))
        physical = np.broadcast_to(np.asarray(physical, dtype=np.float64), (batch, len(PARAMETERS)))
    except ValueError:
        raise ValueError(
            f"actuators must have shape (B, 6) and physical (B, {len(PARAMETERS)}) with "
            f"B = {batch}, got "
            f"{np.shape(actuators)} and {np.shape(physical)}"
        ) from None
    return level_m, kernel_array(actuators), kernel_array(physical)


@jit(inline=True)
def _rate(h1, h2, a, q, physics):
    """dh/dt of one row in m/s, eqs. (2)-(7) plus the leak orifices and the inflow
    disturbances, from the levels, the six applied actuator signals ``a``
    (:class:`TwoTanksActuators`), the row's flows and sections ``q`` (:class:`TwoTanksRow`)
    and the :class:`TwoTanksPhysics`.

    Branch-free (max, copysign) so that LLVM vectorises the loops over rows that inline it;
    the numbers are numpy's ``maximum``/``sign`` formulation's, except that a zero head may
    give a flow of -0.0 instead of 0.0. With every section equal, both pumps equal and no
    disturbance (paper mode) the operations and their order are those of the one-section
    model of ``TwoTanks-Fault-v1``: the same doubles (adding a disturbance of 0.0 to a
    non-negative inflow changes no bit).
    """
    two_g, upper_pipe_m = physics.two_g, physics.upper_pipe_m
    # Guard the square roots: RK4 stages may probe slightly below zero.
    h1 = max(h1, 0.0)
    h2 = max(h2, 0.0)
    root1 = np.sqrt(two_g * h1)
    root2 = np.sqrt(two_g * h2)
    head_low = h1 - h2
    q_low = q.lower_pipe_section * math.copysign(np.sqrt(two_g * abs(head_low)), head_low) * a.v3
    head_up = max(h1, upper_pipe_m) - max(h2, upper_pipe_m)
    q_up = q.upper_pipe_section * math.copysign(np.sqrt(two_g * abs(head_up)), head_up) * a.v4
    inflow1 = q.pump1_flow * a.p1 + q.disturbance1
    inflow2 = q.pump2_flow * a.p2 + q.disturbance2
    out1 = q.outlet1_section * root1 * a.v1
    out2 = q.outlet2_section * root2 * a.v2
    rate1 = (inflow1 - out1 - q_low - q_up - q.leak1_section * root1) / physics.tank_section_m2
    rate2 = (inflow2 + q_low + q_up - out2 - q.leak2_section * root2) / physics.tank_section_m2
    return rate1, rate2


@jit(inline=True)
def _rk4_substep(h1, h2, a, q, h, physics):
    """One classical RK4 sub-step of length ``h`` for one row (see :func:`_rate`), clipped to
    the tank."""
    half = 0.5 * h
    sixth = h / 6.0
    a1, a2 = _rate(h1, h2, a, q, physics)
    b1, b2 = _rate(h1 + half * a1, h2 + half * a2, a, q, physics)
    c1, c2 = _rate(h1 + half * b1, h2 + half * b2, a, q, physics)
    d1, d2 = _rate(h1 + h * c1, h2 + h * c2, a, q, physics)
    tank_height_m = physics.tank_height_m
    new1 = min(max(h1 + sixth * (a1 + 2.0 * b1 + 2.0 * c1 + d1), 0.0), tank_height_m)
    new2 = min(max(h2 + sixth * (a2 + 2.0 * b2 + 2.0 * c2 + d2), 0.0), tank_height_m)
    return new1, new2


@jit
def _integrate_columns(
    level1,
    level2,
    signals,
    physical,
    factors,
    disturbances,
    duration_s,
    n_substeps,
    physics,
):
    """In place: levels ``level1, level2`` ``(B,)`` after ``duration_s`` in ``n_substeps``
    RK4 sub-steps, with actuator signals ``(6, B)``, parameters ``(8, B)``, pump-flow factors
    ``(2, B)``, inflow disturbances ``(2, B)`` and the :class:`TwoTanksPhysics` (one column
    per row: the inner loop over rows is what LLVM vectorises)."""
    h = duration_s / n_substeps
    batch = level1.shape[0]
    q1 = np.empty(batch)
    q2 = np.empty(batch)
    for i in range(batch):
        q1[i] = physical[0, i] * factors[0, i]
        q2[i] = physical[1, i] * factors[1, i]
    for _ in range(n_substeps):
        for i in range(batch):
            a = TwoTanksActuators(
                signals[0, i],
                signals[1, i],
                signals[2, i],
                signals[3, i],
                signals[4, i],
                signals[5, i],
            )
            q = TwoTanksRow(
                q1[i],
                q2[i],
                physical[2, i],
                physical[3, i],
                physical[4, i],
                physical[5, i],
                physical[6, i],
                physical[7, i],
                disturbances[0, i],
                disturbances[1, i],
            )
            level1[i], level2[i] = _rk4_substep(level1[i], level2[i], a, q, h, physics)


@jit(inline=True)
def _table_update(held, first, i, level1_m, level2_prev_m, bands):
    """In place: Table 1 on row ``i``'s held commands (P1, V1, V3, V4), the entries
    ``held[first + a, i]`` of an ``(n, B)`` array (``bands``: :class:`ControlBands`)."""
    column = 0 if level1_m >= bands.big_m1 else (2 if level1_m <= bands.m1 else 1)
    row = 0 if level2_prev_m >= bands.big_m2 else (2 if level2_prev_m <= bands.m2 else 1)
    table = bands.table
    for a in range(4):
        entry = table[row, column, a]
        if entry != HOLD:
            held[first + a, i] = float(entry)


@jit
def _level_rate_kernel(rate, level, actuators, physical, physics):
    for i in range(level.shape[0]):
        a, q = actuators[i], physical[i]
        rate[i, 0], rate[i, 1] = _rate(
            level[i, 0],
            level[i, 1],
            TwoTanksActuators(a[0], a[1], a[2], a[3], a[4], a[5]),
            TwoTanksRow(q[0], q[1], q[2], q[3], q[4], q[5], q[6], q[7], 0.0, 0.0),
            physics,
        )


@jit
def _integrate_kernel(level, actuators, physical, duration_s, n_substeps, physics):
    """In place: ``level`` ``(B, 2)`` after ``duration_s`` (row-major in, columns inside), no
    process disturbance."""
    batch = level.shape[0]
    level1 = level[:, 0].copy()
    level2 = level[:, 1].copy()
    _integrate_columns(
        level1,
        level2,
        actuators.T.copy(),
        physical.T.copy(),
        np.ones((2, batch)),
        np.zeros((2, batch)),
        duration_s,
        n_substeps,
        physics,
    )
    level[:, 0] = level1
    level[:, 1] = level2


@jit
def _control_kernel(held, level1_m, level2_prev_m, bands):
    for i in range(held.shape[1]):
        _table_update(held, 0, i, level1_m[i], level2_prev_m[i], bands)


#: The carry of a new episode's exogenous draws (see :func:`draw_block`): both PRBS not
#: started, the flow factors not drawn (NaN), no inflow, the hold run out, no valve-test phase.
NEW_CARRY = (*NEW_SEQUENCE, *NEW_SEQUENCE, math.nan, math.nan, 0.0, 0.0, 0, -1)


@jit(inline=True)
def draw_block(rng, out, carry, constants):
    """One episode's exogenous block into ``out`` ``(n_steps, 9)``, continuing from ``carry``
    (float64 ``(10,)``, updated in place: the two PRBS carries ``(value, samples left)``, the
    two flow factors, the two inflows, the samples left in their hold, the valve test's clock;
    :data:`NEW_CARRY` for a new episode); ``constants`` is
    :meth:`TwoTanksPlant.exogenous_constants`.

    Paper mode draws exactly what ``TwoTanks-Fault-v0`` drew (noise, then the two PRBS); the
    realistic mode draws, after those, every ``hold`` samples the pump-flow factors (started
    from their stationary law on the first block: ``factor`` NaN) and the inflow
    disturbances, and on the first block (``test_clock < 0``) the valve test's phase."""
    c = TwoTanksExogenousConstants(*constants)
    noise_std, wander_std, wander_decay = c.noise_std, c.wander_std, c.wander_decay
    disturbance_std, hold = c.disturbance_std, c.hold
    test_period, test_duration = c.test_period, c.test_duration
    p2_value, p2_left = np.int64(carry[0]), np.int64(carry[1])
    v2_value, v2_left = np.int64(carry[2]), np.int64(carry[3])
    factor1, factor2, inflow1, inflow2 = carry[4], carry[5], carry[6], carry[7]
    hold_left, test_clock = np.int64(carry[8]), np.int64(carry[9])
    n_steps = out.shape[0]
    # In numpy's order: standard_normal((n, 2)) is C order, step by step.
    for k in range(n_steps):
        out[k, 0] = rng.standard_normal() * noise_std
        out[k, 1] = rng.standard_normal() * noise_std
    p2_value, p2_left = prbs_fill(rng, out, 2, p2_value, p2_left, c.p2_low, c.p2_high)
    v2_value, v2_left = prbs_fill(rng, out, 3, v2_value, v2_left, c.v2_low, c.v2_high)
    if not c.realistic:
        for k in range(n_steps):
            out[k, 4] = 1.0
            out[k, 5] = 1.0
            out[k, 6] = 0.0
            out[k, 7] = 0.0
            out[k, 8] = 0.0
    else:
        if math.isnan(factor1):
            factor1 = 1.0 + wander_std * rng.standard_normal()
            factor2 = 1.0 + wander_std * rng.standard_normal()
        if test_clock < 0:
            test_clock = rng.integers(0, test_period)
        for k in range(n_steps):
            if hold_left == 0:
                factor1 = ou_step(factor1, 1.0, wander_std, wander_decay, rng)
                factor2 = ou_step(factor2, 1.0, wander_std, wander_decay, rng)
                inflow1 = disturbance_std * rng.standard_normal()
                inflow2 = disturbance_std * rng.standard_normal()
                hold_left = hold
            out[k, 4] = factor1
            out[k, 5] = factor2
            out[k, 6] = inflow1
            out[k, 7] = inflow2
            hold_left -= 1
            out[k, 8] = 1.0 if test_clock < test_duration else 0.0
            # The clock stays in 0 .. test_period - 1: a wrap, not a modulo (an integer
            # division per sample was a third of the draw's time).
            test_clock += 1
            if test_clock == test_period:
                test_clock = 0
    carry[0], carry[1], carry[2], carry[3] = p2_value, p2_left, v2_value, v2_left
    carry[4], carry[5], carry[6], carry[7] = factor1, factor2, inflow1, inflow2
    carry[8], carry[9] = hold_left, test_clock


@jit
def _draw_kernel(rng, out, carry, constants):
    draw_block(rng, out, carry, constants)


# -- the plant's three functions of the simulation step (fdi_gym.plants.base) -----------------
@jit(inline=True)
def measure(observation, state, exogenous, position, step, parameters, constants):
    """Every row's level readings (observation entries 0, 1): the levels plus the sensor noise
    of the row's block step."""
    for i in range(observation.shape[0]):
        k = position[i]
        observation[i, 0] = state[_LEVEL1, i] + exogenous[k, i, 0]
        observation[i, 1] = state[_LEVEL2, i] + exogenous[k, i, 1]


@jit(inline=True)
def control(observation, state, exogenous, position, step, parameters, constants):
    """Table 1 on every row's reported ``h1(k)`` (observation entry 0) and ``h2(k-1)`` -> the
    commands, entries 2-7 in :data:`ACTUATORS` order (V1 closed while the valve test runs);
    P2, V2 from the PRBS blocks; the sample's process disturbances into the state."""
    c = TwoTanksConstants(*constants)
    bands = ControlBands(c.table, c.m1, c.big_m1, c.m2, c.big_m2)
    for i in range(observation.shape[0]):
        k = position[i]
        _table_update(state, _HELD, i, observation[i, 0], state[_LEVEL2_PREV, i], bands)
        observation[i, 2 + _P1] = state[_HELD, i]
        observation[i, 2 + _P2] = exogenous[k, i, 2]
        observation[i, 2 + _V1] = 0.0 if exogenous[k, i, 8] != 0.0 else state[_HELD + 1, i]
        observation[i, 2 + _V2] = exogenous[k, i, 3]
        observation[i, 2 + _V3] = state[_HELD + 2, i]
        observation[i, 2 + _V4] = state[_HELD + 3, i]
        state[_LEVEL2_PREV, i] = observation[i, 1]
        for j in range(4):
            state[_DISTURBANCE + j, i] = exogenous[k, i, 4 + j]


@jit(inline=True)
def advance(state, applied, physical, constants):
    """Every row's levels to ``k + 1`` by RK4 (the loop over rows inside each sub-step is what
    LLVM vectorises: the level rows of ``state`` are contiguous over the rows)."""
    c = TwoTanksConstants(*constants)
    _integrate_columns(
        state[_LEVEL1],
        state[_LEVEL2],
        applied,
        physical,
        state[_DISTURBANCE : _DISTURBANCE + 2],
        state[_DISTURBANCE + 2 : _DISTURBANCE + 4],
        c.sample_period_s,
        c.n_substeps,
        TwoTanksPhysics(c.two_g, c.upper_pipe_m, c.tank_section_m2, c.tank_height_m),
    )


@jit
def _warm_up(rng, state, parameters, exogenous, constants, carry, exogenous_constants):
    """In place: one row's state ``(n_state, 1)`` after ``exogenous.shape[0]`` steps of the
    fault-free closed loop (the plant's own measure, control and advance) with its own
    exogenous draws from ``rng`` (from the carry of a new episode); ``exogenous`` is scratch
    ``(n_steps, 1, 9)``."""
    draw_block(rng, exogenous[:, 0, :], carry, exogenous_constants)
    observation = np.empty((1, 8))
    applied = np.empty((6, 1))
    position = np.zeros(1, dtype=np.int64)
    step = np.zeros(1, dtype=np.int64)
    for k in range(exogenous.shape[0]):
        position[0] = k
        step[0] = k
        measure(observation, state, exogenous, position, step, parameters, constants)
        control(observation, state, exogenous, position, step, parameters, constants)
        for j in range(6):
            applied[j, 0] = observation[0, 2 + j]
        advance(state, applied, parameters, constants)
