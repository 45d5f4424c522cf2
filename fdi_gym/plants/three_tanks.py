"""Three-tank system AMIRA DTS200 under two PI level loops (the classic FDI benchmark rig).

Three cylindrical tanks T1, T3, T2 stand in a row (T3 in the middle) and are joined at the bottom
by two pipes of section ``S_n``; pump 1 feeds T1, pump 2 feeds T2, and the nominal outflow leaves
T2 through a third pipe of section ``S_n``. Torricelli flows with outflow coefficients::

    Q_13 = az_13 S_n sgn(h1 - h3) sqrt(2 g |h1 - h3|)
    Q_32 = az_32 S_n sgn(h3 - h2) sqrt(2 g |h3 - h2|)
    Q_20 = az_20 S_n sqrt(2 g h2)
    Q_Li = a_Li sqrt(2 g h_i)                      (leak of tank i: a_Li = 0 when healthy)
    A_1 dh1/dt = Q_1 - Q_13 - Q_L1
    A_3 dh3/dt = Q_13 - Q_32 - Q_L3
    A_2 dh2/dt = Q_2 + Q_32 - Q_20 - Q_L2

``Q_j = k_j u_j + d_j`` is what pump j delivers: its gain ``k_j`` (1 when calibrated) times the
commanded flow ``u_j`` in m^3/s, saturated to ``[0, pump_flow_max_m3_s]``, plus a small
coloured disturbance ``d_j`` (flow ripple: first-order autoregressive noise), never negative.
The tanks are ``tank_height_m`` tall and open: a full tank overflows (its level stays at the
rim), an empty one stays empty.

Control. Two decentralized discrete PI controllers, the standard set-up of the benchmark: pump 1
holds the reported ``h1`` at ``setpoint_level1_m``, pump 2 the reported ``h2`` at
``setpoint_level2_m``; ``h3`` settles where ``Q_13 = Q_32``. The outputs are saturated to the pump
range with conditional-integration anti-windup (the integrator is frozen while the output is
saturated in the direction of the error).

Every episode is a slightly different rig (:meth:`ThreeTanksPlant.episode_parameters`: the outflow
coefficients, pump gains and tank sections drawn around their nominal values) and starts near its
own controlled steady state. Every number, its source and the reason for every chosen one are
in ``docs/three_tanks.md`` and on :class:`ThreeTanksParameters`; the tests
(``tests/test_three_tanks_plant.py``) check the steady state against its closed form, mass
conservation, RK4 convergence and the loops' settling.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from fdi_gym._jit import jit, kernel_array
from fdi_gym.plants.base import Plant, check_non_negative, check_positive, check_substeps


@dataclass(frozen=True)
class ThreeTanksParameters:
    """Physical, control, noise and simulation constants of the three-tank rig (SI units).

    From the published DTS200 figures (sources in ``docs/three_tanks.md``): the tank section
    (0.0154 m^2), the pipe section S_n (5e-5 m^2), the outflow coefficients (az_13 = 0.46,
    az_32 = 0.45, az_20 = 0.60), the tank height (0.62 m) and the pump range (0..1e-4 m^3/s).
    Chosen (reasons in ``docs/three_tanks.md``): the set points, the PI gains, the noise and
    disturbance levels, the per-episode spreads, the transducer span, the sample period and the
    RK4 sub-steps.
    """

    tank_section_m2: float = 0.0154
    pipe_section_m2: float = 5e-5
    outflow_coefficient_13: float = 0.46
    outflow_coefficient_32: float = 0.45
    outflow_coefficient_20: float = 0.60
    tank_height_m: float = 0.62
    pump_flow_max_m3_s: float = 1e-4
    gravity_m_s2: float = 9.81
    #: Set points of the two level loops (T1 and T2); T3 settles between them.
    setpoint_level1_m: float = 0.50
    setpoint_level2_m: float = 0.20
    #: PI gains (the same for both loops): u = Kp e + Ki sum(e) Ts, e in m, u in m^3/s.
    proportional_gain_m2_s: float = 5e-4
    integral_gain_m2_s2: float = 5e-6
    #: Level-sensor noise: Gaussian, standard deviation in m.
    level_noise_std_m: float = 0.002
    #: Pump flow ripple: stationary standard deviation (m^3/s) and correlation time (s).
    pump_disturbance_std_m3_s: float = 4e-7
    pump_disturbance_time_s: float = 20.0
    #: Per-episode spread: every episode draws each outflow coefficient uniformly within
    #: +-coefficient_spread (relative) of its nominal value, each pump gain within
    #: +-pump_gain_spread of 1 and each tank section within +-section_spread (relative).
    coefficient_spread: float = 0.05
    pump_gain_spread: float = 0.03
    section_spread: float = 0.01
    #: Initial levels: the episode's controlled steady state, each level moved by a uniform
    #: draw within +-initial_level_spread_m.
    initial_level_spread_m: float = 0.01
    #: Span of the level transducers; readings are clipped to it.
    sensor_range_m: tuple[float, float] = (-0.05, 0.70)
    sample_period_s: float = 1.0
    #: RK4 sub-steps per sample (tests/test_three_tanks_plant.py shows the convergence).
    n_substeps: int = 2

    def __post_init__(self) -> None:
        positive = (
            "tank_section_m2",
            "pipe_section_m2",
            "outflow_coefficient_13",
            "outflow_coefficient_32",
            "outflow_coefficient_20",
            "tank_height_m",
            "pump_flow_max_m3_s",
            "gravity_m_s2",
            "pump_disturbance_time_s",
            "sample_period_s",
        )
        check_positive(self, positive)
        non_negative = (
            "proportional_gain_m2_s",
            "integral_gain_m2_s2",
            "level_noise_std_m",
            "pump_disturbance_std_m3_s",
            "initial_level_spread_m",
        )
        check_non_negative(self, non_negative)
        for name in ("coefficient_spread", "pump_gain_spread", "section_spread"):
            value = getattr(self, name)
            if not (np.isfinite(value) and 0 <= value < 1):
                raise ValueError(f"{name} must be a relative spread in [0, 1), got {value!r}")
        for name in ("setpoint_level1_m", "setpoint_level2_m"):
            value = getattr(self, name)
            if not 0 < value < self.tank_height_m:
                raise ValueError(
                    f"{name} must lie in (0, tank_height_m={self.tank_height_m}), got {value!r}"
                )
        if not self.setpoint_level1_m > self.setpoint_level2_m:
            raise ValueError(
                "setpoint_level1_m must exceed setpoint_level2_m (the flow runs T1 -> T3 -> T2), "
                f"got {self.setpoint_level1_m!r} and {self.setpoint_level2_m!r}"
            )
        low, high = self.sensor_range_m
        if not low < high:
            raise ValueError(
                f"sensor_range_m must be (low, high) with low < high, got {self.sensor_range_m!r}"
            )
        check_substeps(self.n_substeps)


#: Rows of the state array: the three levels, the two PI integrators (m^3/s) and the pump
#: disturbances of the current sample (written by the controller from the exogenous block, read
#: by the integration).
STATE = (
    "level1_m",
    "level2_m",
    "level3_m",
    "integral1_m3_s",
    "integral2_m3_s",
    "disturbance1_m3_s",
    "disturbance2_m3_s",
)
_H1, _H2, _H3, _I1, _I2, _D1, _D2 = range(7)
#: Columns of the exogenous block: the noise of the three level sensors and the two pump
#: disturbances.
EXOGENOUS = (
    "level1_noise_m",
    "level2_noise_m",
    "level3_noise_m",
    "pump1_disturbance_m3_s",
    "pump2_disturbance_m3_s",
)
#: The rows' parameters, in order (what the process faults and the per-episode spread change).
PARAMETERS = (
    "outflow_coefficient_13",
    "outflow_coefficient_32",
    "outflow_coefficient_20",
    "pump1_gain",
    "pump2_gain",
    "leak_section_tank1_m2",
    "leak_section_tank2_m2",
    "leak_section_tank3_m2",
    "tank1_section_m2",
    "tank2_section_m2",
    "tank3_section_m2",
)
(_C13, _C32, _C20, _K1, _K2, _L1, _L2, _L3, _A1, _A2, _A3) = range(11)


class ThreeTanksConstants(NamedTuple):
    """The compiled functions' constants (:meth:`ThreeTanksPlant.step_constants`)."""

    setpoint1: float
    setpoint2: float
    kp: float
    ki_times_period: float
    pump_max: float
    sample_period_s: float
    n_substeps: int
    #: S_n sqrt(2 g): a coefficient times this and sqrt(head) is a flow.
    pipe_root: float
    #: sqrt(2 g): a leak section times this and sqrt(h) is a flow.
    root_two_g: float
    tank_height_m: float


class ThreeTanksPhysics(NamedTuple):
    """The physical constants of the compiled integration (:func:`_integrate_columns`)."""

    #: S_n sqrt(2 g): a coefficient times this and sqrt(head) is a flow.
    pipe_root: float
    #: sqrt(2 g): a leak section times this and sqrt(h) is a flow.
    root_two_g: float
    tank_height_m: float


class ThreeTanksExogenousConstants(NamedTuple):
    """The constants of :func:`draw_block` (:meth:`ThreeTanksPlant.exogenous_constants`)."""

    noise_std: float
    disturbance_std: float
    #: AR(1) pole of the pump disturbance per sample, and its innovation scale.
    pole: float
    scale: float


class ThreeTanksRow(NamedTuple):
    """One row's flow coefficients over a sample (:func:`_row_coefficients`, :func:`_rates`)."""

    #: The outflow coefficients times S_n sqrt(2 g).
    k13: float
    k32: float
    k20: float
    #: The leak sections times sqrt(2 g).
    leak1: float
    leak2: float
    leak3: float
    #: The inverse tank sections.
    inv_a1: float
    inv_a2: float
    inv_a3: float


class ThreeTanksPlant(Plant):
    """Batched DTS200 three-tank rig in closed loop with two PI level controllers.

    Step ``k`` (every ``sample_period_s``), in the order of :mod:`fdi_gym.plants.base`:

    1. the three level sensors read ``h(k)`` plus Gaussian noise; sensor faults act; the readings
       are clipped to ``sensor_range_m``;
    2. the PI controllers set the pump commands from the reported ``h1(k)``, ``h2(k)``;
    3. the observation is the three readings and the two commanded pump flows;
    4. actuator and process faults act, and the levels are integrated by RK4 to ``k + 1`` with
       the pump flows held over the sample.
    """

    sensor_names = ("level1_m", "level2_m", "level3_m")
    actuator_names = ("pump1_flow_m3_s", "pump2_flow_m3_s")
    parameter_names = PARAMETERS
    state_names = STATE
    exogenous_names = EXOGENOUS

    def __init__(self, parameters: ThreeTanksParameters | None = None) -> None:
        self.parameters = parameters or ThreeTanksParameters()
        p = self.parameters
        self.sample_period_s = p.sample_period_s
        self.sensor_noise_std = (p.level_noise_std_m,) * 3
        low, high = p.sensor_range_m
        self.observation_low = np.array([low] * 3 + [0.0, 0.0])
        self.observation_high = np.array([high] * 3 + [p.pump_flow_max_m3_s] * 2)
        root_two_g = math.sqrt(2.0 * p.gravity_m_s2)
        self._physics = ThreeTanksPhysics(
            float(p.pipe_section_m2 * root_two_g), root_two_g, float(p.tank_height_m)
        )
        self._constants = ThreeTanksConstants(
            float(p.setpoint_level1_m),
            float(p.setpoint_level2_m),
            float(p.proportional_gain_m2_s),
            float(p.integral_gain_m2_s2 * p.sample_period_s),
            float(p.pump_flow_max_m3_s),
            float(p.sample_period_s),
            int(p.n_substeps),
            float(p.pipe_section_m2 * root_two_g),
            root_two_g,
            float(p.tank_height_m),
        )
        # AR(1) pole of the pump disturbance per sample, and its innovation scale.
        pole = math.exp(-p.sample_period_s / p.pump_disturbance_time_s)
        self._disturbance = (pole, math.sqrt(1.0 - pole * pole))

    def nominal_parameters(self) -> dict[str, float]:
        p = self.parameters
        return {
            "outflow_coefficient_13": p.outflow_coefficient_13,
            "outflow_coefficient_32": p.outflow_coefficient_32,
            "outflow_coefficient_20": p.outflow_coefficient_20,
            "pump1_gain": 1.0,
            "pump2_gain": 1.0,
            "leak_section_tank1_m2": 0.0,
            "leak_section_tank2_m2": 0.0,
            "leak_section_tank3_m2": 0.0,
            "tank1_section_m2": p.tank_section_m2,
            "tank2_section_m2": p.tank_section_m2,
            "tank3_section_m2": p.tank_section_m2,
        }

    def step_constants(self) -> tuple[Any, ...]:
        """:class:`ThreeTanksConstants` as a plain tuple (numba types it faster at the call)."""
        return tuple(self._constants)

    # -- the episode: its rig, its start, its noise ------------------------------------------
    def episode_parameters(self, rng: np.random.Generator) -> np.ndarray:
        """This episode's rig: eight uniform draws in ``[-1, 1)`` (always eight, whatever the
        spreads), in order the coefficients az_13, az_32, az_20, the pump gains, the sections
        of T1, T2, T3, each scaling its nominal value by ``1 + spread x draw``; no leak."""
        p = self.parameters
        u = rng.uniform(-1.0, 1.0, 8)
        values = self.nominal_parameter_values.copy()
        spreads = [p.coefficient_spread] * 3 + [p.pump_gain_spread] * 2
        for column, (draw, spread) in enumerate(zip(u[:5], spreads, strict=True)):
            values[column] *= 1.0 + spread * draw
        for column, draw in zip((_A1, _A2, _A3), u[5:], strict=True):
            values[column] *= 1.0 + p.section_spread * draw
        return values

    def steady_state(self, parameters: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The controlled steady state of a leak-free rig with ``parameters``
        (``(n_parameters,)``): levels ``(h1, h2, h3)`` in m (``h1, h2`` at the set points,
        ``h3`` where ``Q_13 = Q_32``) and pump commands ``(u1, u2)`` in m^3/s (the integrators'
        values there, since the error is 0)."""
        p = self.parameters
        c13, c32, c20 = parameters[_C13], parameters[_C32], parameters[_C20]
        h1, h2 = p.setpoint_level1_m, p.setpoint_level2_m
        h3 = (c13 * c13 * h1 + c32 * c32 * h2) / (c13 * c13 + c32 * c32)
        pipe_root = self._constants.pipe_root
        q13 = c13 * pipe_root * math.sqrt(h1 - h3)
        q20 = c20 * pipe_root * math.sqrt(h2)
        u1 = q13 / parameters[_K1]
        u2 = (q20 - q13) / parameters[_K2]
        return np.array([h1, h2, h3]), np.array([u1, u2])

    def initial_state(
        self, rng: np.random.Generator, parameters: np.ndarray, options: Mapping[str, Any] | None
    ) -> np.ndarray:
        """The episode's controlled steady state (:meth:`steady_state`), each level moved by a
        uniform draw within ``+-initial_level_spread_m`` (three draws), the integrators at the
        steady-state commands (a bumpless start). ``options["initial_level_m"]`` (three levels
        in m, order T1, T2, T3) replaces the levels (the draws are still taken)."""
        p = self.parameters
        levels, commands = self.steady_state(parameters)
        levels = levels + p.initial_level_spread_m * rng.uniform(-1.0, 1.0, 3)
        if options is not None and options.get("initial_level_m") is not None:
            given = tuple(options["initial_level_m"])
            if len(given) != 3 or not all(0 <= float(h) <= p.tank_height_m for h in given):
                raise ValueError(
                    f"options['initial_level_m'] must be three levels (T1, T2, T3) in "
                    f"[0, {p.tank_height_m}] m, got {options['initial_level_m']!r}"
                )
            levels = np.array([float(h) for h in given])
        levels = np.clip(levels, 0.0, p.tank_height_m)
        return np.array([*levels, *commands, 0.0, 0.0])

    def new_exogenous_carry(self) -> np.ndarray:
        """The carry of a new episode's draws: no disturbance yet (see :func:`draw_block`)."""
        return np.zeros(3)

    def exogenous_constants(self, carry: np.ndarray, n_steps: int) -> tuple[Any, ...]:
        """The constants of :func:`draw_block` (the same for every row)."""
        p = self.parameters
        pole, scale = self._disturbance
        return tuple(
            ThreeTanksExogenousConstants(
                float(p.level_noise_std_m), float(p.pump_disturbance_std_m3_s), pole, scale
            )
        )

    def draw_exogenous(
        self, rng: np.random.Generator, carry: tuple[float, ...] | None, out: np.ndarray
    ) -> tuple[float, ...]:
        """Per step, in this order: the three sensor noises (``rng.standard_normal()`` times
        ``level_noise_std_m``), then the innovations of the two pump disturbances (AR(1) of
        stationary standard deviation ``pump_disturbance_std_m3_s`` and correlation time
        ``pump_disturbance_time_s``; a new episode starts them from the stationary
        distribution). The carry is the two disturbances of the block's last step and 1.0
        (started)."""
        state = self.new_exogenous_carry() if carry is None else np.array(carry, np.float64)
        block = np.empty(out.shape)
        _draw_kernel(rng, block, state, self.exogenous_constants(state[None], out.shape[0]))
        out[...] = block
        return tuple(state.tolist())

    # -- physics (numpy-facing; the compiled per-row functions below are the implementation) -
    def level_rate(
        self, level_m: np.ndarray, inflow_m3_s: np.ndarray, physical: np.ndarray
    ) -> np.ndarray:
        """dh/dt in m/s ``(B, 3)`` (order T1, T2, T3) from levels ``(B, 3)``, the pumps' actual
        inflows ``Q_1, Q_2`` ``(B, 2)`` in m^3/s and parameters ``(B, n_parameters)``."""
        level, inflow, physical = self._batch(level_m, inflow_m3_s, physical)
        rate = np.empty_like(level)
        _level_rate_kernel(rate, level, inflow, physical, self._physics)
        return rate

    def integrate(
        self,
        level_m: np.ndarray,
        inflow_m3_s: np.ndarray,
        physical: np.ndarray,
        duration_s: float | None = None,
        n_substeps: int | None = None,
    ) -> np.ndarray:
        """Levels ``(B, 3)`` after ``duration_s`` (default one sample) with constant inflows
        ``Q_1, Q_2`` ``(B, 2)`` and parameters: classical RK4 in ``n_substeps`` sub-steps
        (default the parameters'), each clipped to ``[0, tank_height_m]``."""
        p = self.parameters
        duration_s = p.sample_period_s if duration_s is None else float(duration_s)
        n_substeps = p.n_substeps if n_substeps is None else int(n_substeps)
        if n_substeps < 1:
            raise ValueError(f"n_substeps must be >= 1, got {n_substeps}")
        if not (np.isfinite(duration_s) and duration_s >= 0):
            raise ValueError(f"duration_s must be a finite number >= 0, got {duration_s!r}")
        level, inflow, physical = self._batch(level_m, inflow_m3_s, physical)
        level = np.ascontiguousarray(level.T)
        _integrate_columns(
            level[0],
            level[1],
            level[2],
            np.ascontiguousarray(inflow.T),
            np.ascontiguousarray(physical.T),
            duration_s / n_substeps,
            n_substeps,
            self._physics,
        )
        return np.ascontiguousarray(level.T)

    def _batch(self, level_m, inflow_m3_s, physical):
        level = np.array(level_m, dtype=np.float64, ndmin=2)
        if level.ndim != 2 or level.shape[1] != 3:
            raise ValueError(f"level_m must have shape (B, 3), got {np.shape(level_m)}")
        batch = level.shape[0]
        n = len(PARAMETERS)
        try:
            inflow = kernel_array(np.broadcast_to(inflow_m3_s, (batch, 2)))
            physical = kernel_array(np.broadcast_to(physical, (batch, n)))
        except ValueError:
            raise ValueError(
                f"inflow_m3_s must have shape (B, 2) and physical (B, {n}) with B = {batch}, "
                f"got {np.shape(inflow_m3_s)} and {np.shape(physical)}"
            ) from None
        return level, inflow, physical

    def compile_kernels(self) -> None:
        level = np.full((1, 3), 0.5 * self.parameters.tank_height_m)
        inflow = np.zeros((1, 2))
        physical = self.nominal_parameter_values[None, :]
        self.level_rate(level, inflow, physical)
        self.integrate(level, inflow, physical)


# -- compiled per-row physics (the one implementation) ----------------------------------------
@jit(inline=True)
def _rates(h1, h2, h3, q1, q2, row):
    """(dh1, dh2, dh3)/dt of one row in m/s with the pumps' inflows ``q1, q2`` and the row's
    :class:`ThreeTanksRow` coefficients.

    Branch-free (max, copysign), so that loops over rows that inline it vectorise."""
    k13, k32, k20 = row.k13, row.k32, row.k20
    # Guard the square roots: RK4 stages may probe slightly below zero.
    h1 = max(h1, 0.0)
    h2 = max(h2, 0.0)
    h3 = max(h3, 0.0)
    head13 = h1 - h3
    head32 = h3 - h2
    q13 = k13 * math.copysign(np.sqrt(abs(head13)), head13)
    q32 = k32 * math.copysign(np.sqrt(abs(head32)), head32)
    root1 = np.sqrt(h1)
    root2 = np.sqrt(h2)
    root3 = np.sqrt(h3)
    rate1 = (q1 - q13 - row.leak1 * root1) * row.inv_a1
    rate2 = (q2 + q32 - k20 * root2 - row.leak2 * root2) * row.inv_a2
    rate3 = (q13 - q32 - row.leak3 * root3) * row.inv_a3
    return rate1, rate2, rate3


@jit(inline=True)
def _row_coefficients(physical, i, physics):
    """Row ``i``'s :class:`ThreeTanksRow` from its parameters ``(n_parameters, B)`` as the
    faults left them (a clogged pipe's coefficient and a leak's section are floored at 0)."""
    pipe_root, root_two_g = physics.pipe_root, physics.root_two_g
    return ThreeTanksRow(
        max(physical[_C13, i], 0.0) * pipe_root,
        max(physical[_C32, i], 0.0) * pipe_root,
        max(physical[_C20, i], 0.0) * pipe_root,
        max(physical[_L1, i], 0.0) * root_two_g,
        max(physical[_L2, i], 0.0) * root_two_g,
        max(physical[_L3, i], 0.0) * root_two_g,
        1.0 / physical[_A1, i],
        1.0 / physical[_A2, i],
        1.0 / physical[_A3, i],
    )


@jit(inline=True)
def _rk4_substep(h1, h2, h3, q1, q2, row, h, tank_height_m):
    """One classical RK4 sub-step of length ``h`` for one row (see :func:`_rates`), clipped to
    the tanks."""
    half = 0.5 * h
    sixth = h / 6.0
    a1, a2, a3 = _rates(h1, h2, h3, q1, q2, row)
    b1, b2, b3 = _rates(h1 + half * a1, h2 + half * a2, h3 + half * a3, q1, q2, row)
    c1, c2, c3 = _rates(h1 + half * b1, h2 + half * b2, h3 + half * b3, q1, q2, row)
    d1, d2, d3 = _rates(h1 + h * c1, h2 + h * c2, h3 + h * c3, q1, q2, row)
    new1 = min(max(h1 + sixth * (a1 + 2.0 * b1 + 2.0 * c1 + d1), 0.0), tank_height_m)
    new2 = min(max(h2 + sixth * (a2 + 2.0 * b2 + 2.0 * c2 + d2), 0.0), tank_height_m)
    new3 = min(max(h3 + sixth * (a3 + 2.0 * b3 + 2.0 * c3 + d3), 0.0), tank_height_m)
    return new1, new2, new3


@jit
def _integrate_columns(level1, level2, level3, inflow, physical, h, n_substeps, physics):
    """In place: levels ``(B,)`` after ``n_substeps`` RK4 sub-steps of length ``h`` with the
    pumps' inflows ``(2, B)``, the parameters ``(n_parameters, B)`` and the
    :class:`ThreeTanksPhysics` (one column per row: the inner loop over rows is what LLVM
    vectorises).

    The rows' coefficients are computed once, in a loop of their own: their divisions carry
    numba's zero-divisor check, a branch that would keep the RK4 loop from vectorising (the
    same doubles: the coefficients do not change within a sample)."""
    batch = level1.shape[0]
    coefficients = np.empty((9, batch))
    for i in range(batch):
        (
            coefficients[0, i],
            coefficients[1, i],
            coefficients[2, i],
            coefficients[3, i],
            coefficients[4, i],
            coefficients[5, i],
            coefficients[6, i],
            coefficients[7, i],
            coefficients[8, i],
        ) = _row_coefficients(physical, i, physics)
    k13, k32, k20 = coefficients[0], coefficients[1], coefficients[2]
    leak1, leak2, leak3 = coefficients[3], coefficients[4], coefficients[5]
    inv_a1, inv_a2, inv_a3 = coefficients[6], coefficients[7], coefficients[8]
    tank_height_m = physics.tank_height_m
    for _ in range(n_substeps):
        for i in range(batch):
            row = ThreeTanksRow(
                k13[i],
                k32[i],
                k20[i],
                leak1[i],
                leak2[i],
                leak3[i],
                inv_a1[i],
                inv_a2[i],
                inv_a3[i],
            )
            level1[i], level2[i], level3[i] = _rk4_substep(
                level1[i],
                level2[i],
                level3[i],
                inflow[0, i],
                inflow[1, i],
                row,
                h,
                tank_height_m,
            )


@jit
def _level_rate_kernel(rate, level, inflow, physical, physics):
    columns = np.ascontiguousarray(physical.T)
    for i in range(level.shape[0]):
        row = _row_coefficients(columns, i, physics)
        rate[i, 0], rate[i, 1], rate[i, 2] = _rates(
            level[i, 0], level[i, 1], level[i, 2], inflow[i, 0], inflow[i, 1], row
        )


@jit(inline=True)
def draw_block(rng, out, carry, constants):
    """One episode's exogenous block into ``out`` ``(n_steps, 5)``. Per step: three standard
    normals for the sensors, then one per pump. ``carry`` (float64 ``(3,)``, updated in
    place) is the last pump disturbances and whether they started (1.0; a new episode draws
    its first values from the stationary distribution); ``constants`` is
    :meth:`ThreeTanksPlant.exogenous_constants`."""
    c = ThreeTanksExogenousConstants(*constants)
    noise_std, disturbance_std, pole, scale = c.noise_std, c.disturbance_std, c.pole, c.scale
    d1, d2, started = carry[0], carry[1], carry[2] != 0.0
    for k in range(out.shape[0]):
        out[k, 0] = rng.standard_normal() * noise_std
        out[k, 1] = rng.standard_normal() * noise_std
        out[k, 2] = rng.standard_normal() * noise_std
        n1 = rng.standard_normal() * disturbance_std
        n2 = rng.standard_normal() * disturbance_std
        if started:
            d1 = pole * d1 + scale * n1
            d2 = pole * d2 + scale * n2
        else:  # the first value from the stationary distribution
            d1 = n1
            d2 = n2
            started = True
        out[k, 3] = d1
        out[k, 4] = d2
    carry[0], carry[1], carry[2] = d1, d2, 1.0 if started else 0.0


@jit
def _draw_kernel(rng, out, carry, constants):
    draw_block(rng, out, carry, constants)


# -- the plant's three functions of the simulation step (fdi_gym.plants.base) -----------------
@jit(inline=True)
def measure(observation, state, exogenous, position, step, parameters, constants):
    """Every row's level readings (observation entries 0-2): the levels plus the sensor noise
    of the row's block step."""
    for i in range(observation.shape[0]):
        k = position[i]
        observation[i, 0] = state[_H1, i] + exogenous[k, i, 0]
        observation[i, 1] = state[_H2, i] + exogenous[k, i, 1]
        observation[i, 2] = state[_H3, i] + exogenous[k, i, 2]


@jit(inline=True)
def _pi(error, integral, kp, ki_times_period, pump_max):
    """(command, new integral) of one PI loop: saturated output, conditional integration."""
    unsaturated = kp * error + integral
    command = min(max(unsaturated, 0.0), pump_max)
    winding_up = (unsaturated > pump_max and error > 0.0) or (unsaturated < 0.0 and error < 0.0)
    if not winding_up:
        integral = integral + ki_times_period * error
    return command, integral


@jit(inline=True)
def control(observation, state, exogenous, position, step, parameters, constants):
    """The two PI loops on every row's reported ``h1`` and ``h2`` (observation entries 0, 1)
    -> the pump commands, entries 3 and 4; the row's pump disturbances of this sample go to its
    state for the integration."""
    c = ThreeTanksConstants(*constants)
    for i in range(observation.shape[0]):
        u1, state[_I1, i] = _pi(
            c.setpoint1 - observation[i, 0], state[_I1, i], c.kp, c.ki_times_period, c.pump_max
        )
        u2, state[_I2, i] = _pi(
            c.setpoint2 - observation[i, 1], state[_I2, i], c.kp, c.ki_times_period, c.pump_max
        )
        observation[i, 3] = u1
        observation[i, 4] = u2
        k = position[i]
        state[_D1, i] = exogenous[k, i, 3]
        state[_D2, i] = exogenous[k, i, 4]


@jit(inline=True)
def advance(state, applied, physical, constants):
    """Every row's levels to ``k + 1``: the pumps deliver gain x applied command + disturbance
    (never negative), held over the sample; RK4 over all rows at once."""
    c = ThreeTanksConstants(*constants)
    batch = applied.shape[1]
    inflow = np.empty((2, batch))
    for i in range(batch):
        inflow[0, i] = max(physical[_K1, i] * applied[0, i] + state[_D1, i], 0.0)
        inflow[1, i] = max(physical[_K2, i] * applied[1, i] + state[_D2, i], 0.0)
    _integrate_columns(
        state[_H1],
        state[_H2],
        state[_H3],
        inflow,
        physical,
        c.sample_period_s / c.n_substeps,
        c.n_substeps,
        ThreeTanksPhysics(c.pipe_root, c.root_two_g, c.tank_height_m),
    )
