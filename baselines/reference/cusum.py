"""Classical FDI reference: two-sided CUSUMs on physics-model residuals.

:func:`cusum` serves ``TwoTanks-Fault-v1``, ``DCMotor-Fault-v1`` and ``ThreeTanks-Fault-v0``
(any other env: a clear error); the three-tank detector lives in
:mod:`baselines.reference.cusum_three_tanks`. A plant's CUSUM in a module of its own,
``baselines.reference.cusum_<spec.name>`` with a ``factory(observation_space, action_space)``,
is found by the plant's spec name (:data:`SUPPORTED_ENVS`): a new plant's CUSUM is that one
file. Every detector uses the plant equations and the
observed signals only, never labels or ``info``; the two-tank one the nominal parameters (its
one-step residual is insensitive to the documented spread), the DC motor one coefficients
fitted to each episode's own commissioning data.

Two tanks
---------

Residual. At step ``k`` the detector predicts the levels from the plant equations
(:meth:`fdi_gym.plants.two_tanks.TwoTanksPlant.integrate`, nominal parameters, RK4 over one
sample) started from the previous *reported* levels ``y(k-1)`` under the previous *commanded*
actuator signals ``u(k-1)`` (both part of the observation), and forms ``r(k) = y(k) - yhat(k)``
per tank. Fault-free, ``r`` is zero-mean with a standard deviation of about ``sqrt(2) * 0.01`` m
(the noise of two readings). It uses the plant equations and the observed actuator commands,
never labels or ``info``.

Detection. A two-sided CUSUM per tank, ``g+ = max(0, g+ + r - k)``, ``g- = max(0, g- - r - k)``,
with drift ``k = DRIFT_M`` (half the level-rate change of a pump or valve fault over one sample,
about 0.006 m) and threshold ``h = THRESHOLD_M``; the first crossing raises the alarm, which is
then held to the end of the episode (faults are permanent here). A second rule flags a frozen
level sensor: ``FROZEN_STEPS`` identical consecutive readings, which Gaussian noise practically
never produces.

Isolation, from which CUSUM fires, its sign, the other tank's CUSUM and the commands of the
sample that drove the discrepancy:

=====================================  ============================================
tank 1 higher than predicted, alone     ``P1_stuck_at_1`` if P1 was commanded off, else
                                        ``V1_stuck_at_0``
tank 1 lower, alone                     ``P1_stuck_at_0`` if P1 was on, else
                                        ``V1_stuck_at_1`` if V1 was closed, else ``tank1_leak``
tank 1 higher, tank 2 lower             ``V3_stuck_at_0`` if V3 was open, else ``V4_stuck_at_0``
tank 1 lower, tank 2 higher             ``V3_stuck_at_1`` if V3 was closed, else
                                        ``V4_stuck_at_1``
tank 2 alone                            ``level2_drift``
identical readings of sensor i          ``level<i>_frozen``
=====================================  ============================================

What it cannot do: a constant sensor bias shifts a reading but not its *rate*, so the one-step
residual only sees the onset jump (a fraction of the noise) and the bias classes are essentially
never detected; sensor drifts are only caught through their slow closed-loop effect and are
isolated as ``level2_drift`` (tank 2) or confused with an actuator fault (tank 1); a leak and a
blocked pump or drain valve leave the same signature and are told apart only by the commands;
a stuck actuator is invisible while its command equals the stuck value (e.g. ``V3_stuck_at_1``
while V3 is commanded open), which delays or prevents detection.

Measured on the official dev split (``python -m leaderboard evaluate
baselines.reference.cusum:cusum --env TwoTanks-Fault-v1 --split dev``, 8 episodes per class):
no false alarm; P1 stuck off/on detected in every episode (median 62 / 115 steps) and isolated
(r_ti 0.97 / 0.95); V1 stuck closed detected in every episode but taken for P1 stuck on;
both frozen sensors within 1 step; biases, drifts, V1 stuck open (the 20 s valve test moves the
one-step residual by less than the drift ``k``), V3 / V4 stuck and the leak never detected.
Isolation score 0.234 (on ``TwoTanks-Fault-v0``'s nominal plant it was 0.242: the one-step
residual restarts from the readings every sample, so the parameter spread hardly reaches it).

DC motor
--------

The plant is current-driven (patan2007 §2): the control signal C_m commands the armature current
``0.2 C_m`` A, and M2's brake current I_g loads the shaft. So the torque balance of eq. (2),

    0.2 C_m(k-1) = a0 + a1 I_g(k-1) + a2 w_T(k-1) + a3 (w_T(k) - w_T(k-1))

(Coulomb friction, the brake, viscous friction, inertia, each over Km; ``w_T`` the tachometer's
speed), holds in every fault-free sample, with coefficients that differ from episode to episode
(the env's tolerance bands) -- so the detector learns them from the episode itself.

Commissioning. Steps ``DC_WARMUP_STEPS`` .. ``DC_CALIBRATION_END`` (200..1000) are fault-free
by the env's promise (drawn onsets start at 1000): the balance is fitted there on blocks of
``DC_BLOCK_STEPS`` = 25 samples (block means; per sample the differenced tachometer noise would
swamp the inertia term), by least squares with a Gaussian prior around the nominal physics
(``DC_PRIOR_RELATIVE_STD``: what the fit falls back on when the commissioning shows no load step
or set-point change; the inertia term is held to its band, because least squares on the noisy
speed changes is biased low). No alarm before step 1000. Afterwards the model keeps learning
from blocks the CUSUMs find unremarkable (refit every ``DC_REFIT_BLOCKS``).

Detection. The block residual ``e`` minus a dead zone of ``DC_MODEL_SIGMAS`` = 3 standard
deviations of the fit's own prediction at that block (a wrong coefficient is a persistent error
the CUSUM would otherwise sum; the zone widens away from the commissioning data), over the noise
estimated in commissioning, feeds a two-sided CUSUM (drift 0.5, threshold
``DC_TORQUE_THRESHOLD`` from ``DC_FALSE_ALARM_RATE`` = 1 % of 1000 fault-free realistic episodes,
``python -m baselines.reference.cusum``). A tachometer reading of exactly 0 V (noise never gives
it) flags a dropout.

Isolation, re-evaluated at every block after the alarm:

=====================================  ======================================================
tachometer reading exactly 0 V          ``tachometer_dropout``
a jump of the tachometer reading        tachometer fault: the speed change of one sample
since the change, beyond                minus the change the commanded torque explains, over
``DC_JUMP_SIGMAS`` = 6 of its noise     the speed before it, is the gain change; its class is
                                        the band of the catalogue that holds it
otherwise                               torque-gain change ``g = 1 / (1 + alpha)``, alpha the
                                        least-squares ratio of the residual to the model's
                                        current since the change; the band that holds it, or
                                        ``torque_constant_drift`` for a loss smaller than the
                                        smallest band (the drift crosses early and small)
=====================================  ======================================================

What it cannot do: it needs the commissioning window (a fault before step 1000 is learnt as
normal); a tachometer fault that grows gradually would show no jump and be taken for a torque
change; the Km drift is isolated only while its loss is below 10 %, then taken for a torque loss;
the bands' edges are where neighbouring classes are confused. ``scripts/measure_robustness.py``
measures it on the paper and the realistic plants.

Measured on the official dev split (``python -m leaderboard evaluate
baselines.reference.cusum:cusum --env DCMotor-Fault-v1 --split dev``, 9-10 episodes per class):
no false alarm; 98 % of the fault episodes detected, median detection time 46 steps; isolation
credit 0.96 / 0.95 for the 25 % tachometer classes, 0.76-0.87 for the 5-10 % ones, 0.39-0.87 for
the torque classes (the 40 % losses are often sized as 20 %), 0.01 for the Km drift, 1.00 for
the dropout. Isolation score 0.713 (v0's voltage-drive detector scored 0.914 on v0's nominal
plant; it cannot run on v1). On ``DCMotor-Fault-Paper-v1`` it scores 0.593: its onsets start at
500, inside the commissioning window, where a fault is learnt as normal.
"""

from __future__ import annotations

import importlib
import math
from typing import Any

import numpy as np
from gymnasium import spaces

from baselines.common.plant_modules import plant_modules
from fdi_gym.detectors import BatchDetector
from fdi_gym.plants.two_tanks import ACTUATORS, TwoTanksPlant
from fdi_gym.specs import SPECS

#: The plants (``spec.name``) whose CUSUM is in this module.
OWN_PLANTS = ("two_tanks", "dc_motor")


def plant_module(name: str) -> str:
    """The module of the CUSUM of the plant named ``name`` when it is not in this one."""
    return f"baselines.reference.cusum_{name}"


#: The envs with a CUSUM, in suite order: the plants of :data:`OWN_PLANTS` and every plant
#: with a module of its own (:func:`plant_module`).
_PLANT_MODULES = plant_modules(plant_module)
SUPPORTED_ENVS = tuple(
    env_id for env_id, spec in SPECS.items() if spec.name in OWN_PLANTS or env_id in _PLANT_MODULES
)
#: CUSUM drift k (m): about half the one-sample level change of a pump/valve fault.
DRIFT_M = 0.003
#: CUSUM threshold h (m), set on dev seeds for few false alarms over 5000 steps.
THRESHOLD_M = 0.2
#: Share of h the other tank's opposite CUSUM must reach to count as coupled (V3/V4 faults).
COUPLING_SHARE = 0.5
#: Identical consecutive readings that flag a frozen sensor.
FROZEN_STEPS = 3

_P1, _P2, _V1, _V2, _V3, _V4 = (ACTUATORS.index(name) for name in ACTUATORS)


class TwoTanksCusumDetector(BatchDetector):
    """Batched two-sided CUSUM on the one-step model residual (see the module docstring)."""

    n_signals = 8  # level1, level2, P1, P2, V1, V2, V3, V4

    def __init__(
        self, class_ids: dict[str, int], drift_m: float = DRIFT_M, threshold_m: float = THRESHOLD_M
    ) -> None:
        self.plant = TwoTanksPlant()
        self.class_ids = class_ids
        self.drift_m = float(drift_m)
        self.threshold_m = float(threshold_m)
        self._frozen_ids = np.array([class_ids["level1_frozen"], class_ids["level2_frozen"]])

    def start_batch(self, n_rows: int) -> None:
        self.previous = np.zeros((n_rows, 8))
        self.g_up = np.zeros((n_rows, 2))
        self.g_down = np.zeros((n_rows, 2))
        self.decision = np.zeros(n_rows, dtype=np.int64)
        self.same_reading = np.zeros((n_rows, 2), dtype=np.int64)
        self.started = np.zeros(n_rows, dtype=bool)

    def reset_rows(self, rows: np.ndarray) -> None:
        self.g_up[rows] = 0.0
        self.g_down[rows] = 0.0
        self.decision[rows] = 0
        self.same_reading[rows] = 0
        self.started[rows] = False

    def _isolate(self, row: int) -> int:
        ids = self.class_ids
        up, down = self.g_up[row] / self.threshold_m, self.g_down[row] / self.threshold_m
        u = self.previous[row, 2:]
        strongest = int(np.argmax([up[0], down[0], up[1], down[1]]))
        tank, higher = divmod(strongest, 2)[0], strongest % 2 == 0
        other = 1 - tank
        coupled = (down[other] if higher else up[other]) >= COUPLING_SHARE
        tank1_higher = higher if tank == 0 else not higher
        if coupled:
            if tank1_higher:
                return ids["V3_stuck_at_0"] if u[_V3] == 1 else ids["V4_stuck_at_0"]
            return ids["V3_stuck_at_1"] if u[_V3] == 0 else ids["V4_stuck_at_1"]
        if tank == 1:
            return ids["level2_drift"]
        if higher:
            return ids["P1_stuck_at_1"] if u[_P1] == 0 else ids["V1_stuck_at_0"]
        if u[_P1] == 1:
            return ids["P1_stuck_at_0"]
        return ids["V1_stuck_at_1"] if u[_V1] == 0 else ids["tank1_leak"]

    def update(self, samples: np.ndarray) -> np.ndarray:
        """One decision per episode for a ``(n_episodes, 8)`` batch of samples."""
        running = self.started.copy()
        if running.any():
            rows = np.flatnonzero(running)
            previous = self.previous[rows]
            level = np.clip(previous[:, :2], 0.0, self.plant.parameters.tank_height_m)
            physical = np.tile(self.plant.nominal_parameter_values, (len(rows), 1))
            # Contiguous float64 arrays: the same argument types as the warm-up call, so a
            # compiled integrator is not compiled again for another array layout.
            actuators = np.ascontiguousarray(previous[:, 2:])
            predicted = self.plant.integrate(np.ascontiguousarray(level), actuators, physical)
            residual = samples[rows, :2] - predicted
            self.g_up[rows] = np.maximum(0.0, self.g_up[rows] + residual - self.drift_m)
            self.g_down[rows] = np.maximum(0.0, self.g_down[rows] - residual - self.drift_m)
            same = samples[rows, :2] == previous[:, :2]
            self.same_reading[rows] = np.where(same, self.same_reading[rows] + 1, 0)
            # Undecided rows: a frozen sensor first (the lower index if both), then a CUSUM
            # crossing (rare: the Python-level isolation runs for those rows only).
            undecided = rows[self.decision[rows] == 0]
            frozen = self.same_reading[undecided] >= FROZEN_STEPS - 1
            any_frozen = frozen.any(axis=1)
            self.decision[undecided[any_frozen]] = self._frozen_ids[
                np.argmax(frozen[any_frozen], axis=1)
            ]
            peak = np.maximum(self.g_up[undecided].max(axis=1), self.g_down[undecided].max(axis=1))
            for row in undecided[~any_frozen & (peak > self.threshold_m)]:
                self.decision[row] = self._isolate(int(row))
        self.previous = samples.copy()
        self.started[:] = True
        return self.decision


# -- DC motor ---------------------------------------------------------------------------------
#: Steps ignored at the start of an episode: the paper mode's 1 s reference ramp from rest and
#: the loop's settling (about 150 steps; the realistic mode starts settled).
DC_WARMUP_STEPS = 200
#: The episode's own commissioning data: the torque-balance model is fitted on steps
#: ``DC_WARMUP_STEPS .. DC_CALIBRATION_END - 1``, which the env promises fault-free (the drawn
#: onsets start at step 1000; ``DCMotor-Fault-v1``'s docstring, Metrics); no alarm before.
DC_CALIBRATION_END = 1000
#: The torque balance is checked on blocks of this many samples (0.25 s): the block means of
#: the commanded current, the brake current and the speed, and the speed's change over the
#: block. Per sample the tachometer noise differenced (0.6 rad/s) would dominate the inertia
#: term and correlate with the controller's output; over a block it is 25 times smaller.
DC_BLOCK_STEPS = 25
#: A tachometer gain fault is a jump of the reading in one sample that the shaft cannot make:
#: the sample's speed change minus the change the commanded torque explains, above this many
#: of its fault-free standard deviations (the tachometer noise differenced: sqrt(2) x 0.42
#: rad/s), marks one (its size: the jump over the speed before it).
DC_JUMP_SIGMAS = 6.0
#: Dead zone of the torque residual, in standard deviations of the fit's prediction.
DC_MODEL_SIGMAS = 3.0
#: After commissioning, the model is refitted every this many blocks it learnt from.
DC_REFIT_BLOCKS = 4
#: CUSUM drift k of the torque residual, in units of its predictive standard deviation (from
#: the calibration window of the same episode).
DC_DRIFT_SIGMAS = 0.5
#: Designed share of fault-free episodes with a (false) alarm anywhere after calibration.
DC_FALSE_ALARM_RATE = 0.01
#: Threshold h (in predictive standard deviations), from :func:`calibrate_dc_motor` on the
#: fault-free episodes of ``DC_CALIBRATION_SEEDS`` (each of the two one-sided CUSUMs' peak
#: exceeded in DC_FALSE_ALARM_RATE / 2 of the episodes).
DC_TORQUE_THRESHOLD = 6.883
#: Seeds of the calibration episodes (``gymnasium.utils.seeding.np_random(seed)``, as
#: ``env.reset(seed=...)``): small integers, disjoint from the leaderboard's 63-bit split seeds.
DC_CALIBRATION_SEEDS = range(1_000_000, 1_001_000)
#: Prior relative standard deviations of the model's four coefficients around their nominal
#: physical values (the env's documented tolerance bands): what the fit falls back on when the
#: commissioning data do not excite a coefficient (no load step, no set-point change). The
#: inertia term J / (Km T) is held to its band (J and Km +-5 %): in steady operation the
#: speed's changes over a block are barely larger than the tachometer noise in them, and
#: least squares on such a regressor is biased low (errors in variables: measured 25 % low).
DC_PRIOR_RELATIVE_STD = (0.5, 0.05, 0.5, 0.05)


class DCMotorCusumDetector(BatchDetector):
    """Batched CUSUMs on the DC motor's torque balance, fitted to each episode's own
    commissioning data (see the module docstring)."""

    n_signals = 5  # DC motor signals of one sample (fdi_gym.plants.dc_motor)

    def __init__(
        self,
        class_ids: dict[str, int],
        tachometer_bands: dict[int, tuple[float, float]],
        torque_bands: dict[int, tuple[float, float]],
        torque_threshold: float = DC_TORQUE_THRESHOLD,
    ) -> None:
        from fdi_gym.plants.dc_motor import RPM_PER_RAD_S, DCMotorPlant

        self.plant = DCMotorPlant()
        p = self.plant.parameters
        self.class_ids = class_ids
        # class id -> (low, high) relative change of the tachometer gain / of the torque gain
        self.tachometer_bands = tachometer_bands
        self.torque_bands = torque_bands
        self.threshold = float(torque_threshold)
        self.tachometer_v_per_rad_s = p.tachometer_gain_v_per_rpm * RPM_PER_RAD_S
        self.amplifier_a_per_v = p.current_amplifier_gain_a_per_v
        km = p.torque_constant_nm_per_amp
        # Nominal physics of y = A C_m(k-1) = a0 + a1 I_g(k-1) + a2 w(k-1) + a3 (w(k) - w(k-1)):
        # Coulomb friction, the brake (M2 identical to M1), viscous friction, inertia.
        self.prior = np.array(
            [
                p.coulomb_friction_nm / km,
                1.0,
                p.viscous_friction_nm_s_per_rad / km,
                p.inertia_kg_m2 / (km * p.sample_period_s),
            ]
        )
        self.tachometer_v_per_rad_s = float(self.tachometer_v_per_rad_s)
        self.jump_noise_rad_s = (
            math.sqrt(2.0) * p.tachometer_noise_std_v / self.tachometer_v_per_rad_s
        )
        self.prior_std = self.prior * np.array(DC_PRIOR_RELATIVE_STD)

    def start_batch(self, n_rows: int) -> None:
        self.previous = np.zeros((n_rows, 5))
        self.step = np.zeros(n_rows, dtype=np.int64)
        # Sums over the current block: commanded current, brake, speed, dropouts; the
        # speed at the block's start.
        self.block = np.zeros((n_rows, 4))
        self.block_start_speed = np.zeros(n_rows)
        self.gram = np.zeros((n_rows, 4, 4))
        self.moment = np.zeros((n_rows, 4))
        self.target_energy = np.zeros(n_rows)
        self.theta = np.tile(self.prior, (n_rows, 1))
        self.covariance = np.zeros((n_rows, 4, 4))
        self.sigma_e = np.ones(n_rows)
        self.g = np.zeros((n_rows, 2))
        self.jump = np.zeros(n_rows)  # largest relative tachometer jump since the change
        self.learnt = np.zeros(n_rows, dtype=np.int64)
        self.sums = np.zeros((n_rows, 2))  # e y_model, y_model^2 since the change
        self.decision = np.zeros(n_rows, dtype=np.int64)

    def reset_rows(self, rows: np.ndarray) -> None:
        for array in (
            self.step,
            self.block,
            self.block_start_speed,
            self.gram,
            self.moment,
            self.target_energy,
            self.g,
            self.jump,
            self.learnt,
            self.sums,
            self.decision,
        ):
            array[rows] = 0
        self.covariance[rows] = 0.0
        self.theta[rows] = self.prior
        self.sigma_e[rows] = 1.0

    def _block_features(
        self, rows: np.ndarray, speed_end: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(phi (n, 4), y (n,), clean (n,)) of the blocks of ``rows`` that end now: y = the
        mean current commanded over the block, phi = [1, mean I_g, mean w_T, mean change of
        w_T per sample]; ``clean`` = no tachometer dropout in the block."""
        n = DC_BLOCK_STEPS
        sums = self.block[rows]
        phi = np.stack(
            [
                np.ones(len(rows)),
                sums[:, 1] / n,
                sums[:, 2] / n,
                (speed_end - self.block_start_speed[rows]) / n,
            ],
            axis=1,
        )
        return phi, sums[:, 0] / n, sums[:, 3] == 0

    def _fit(self, rows: np.ndarray) -> None:
        """The episode's model from its commissioning data: ridge toward the nominal physics
        (a Gaussian prior of DC_PRIOR_RELATIVE_STD), with the noise variance of the data."""
        n = ((DC_CALIBRATION_END - DC_WARMUP_STEPS) // DC_BLOCK_STEPS + self.learnt[rows]).astype(
            float
        )
        # First pass with a nominal noise variance (0.02 A)^2, then once with the estimated one.
        noise_var = np.full(len(rows), 4e-4)
        for _ in range(2):
            precision = noise_var[:, None] / self.prior_std**2
            a = self.gram[rows] + precision[:, :, None] * np.eye(4)
            b = self.moment[rows] + precision * self.prior
            theta = np.linalg.solve(a, b[..., None])[..., 0]
            sse = (
                self.target_energy[rows]
                - 2 * np.einsum("ij,ij->i", theta, self.moment[rows])
                + np.einsum("ij,ijk,ik->i", theta, self.gram[rows], theta)
            )
            noise_var = np.maximum(sse / n, 1e-8)
        self.theta[rows] = theta
        # The fit's own uncertainty: a block unlike the commissioning ones (another load, a
        # set point never visited) is predicted less well, and its residual is scaled by the
        # predictive standard deviation, not by the noise alone.
        self.covariance[rows] = noise_var[:, None, None] * np.linalg.inv(a)
        self.sigma_e[rows] = np.sqrt(noise_var)

    def _nearest(self, bands: dict[int, tuple[float, float]], change: float) -> int:
        """The class whose band (low, high) holds ``change``, else the nearest band of its sign."""
        same_sign = {c: b for c, b in bands.items() if (b[0] > 0) == (change > 0)}
        return min(
            same_sign,
            key=lambda c: (
                0.0
                if same_sign[c][0] <= change <= same_sign[c][1]
                else min(abs(change - same_sign[c][0]), abs(change - same_sign[c][1]))
            ),
        )

    def _isolate(self, row: int) -> int:
        """A tachometer jump since the change: the tachometer class of its size. Else a torque
        fault, its size from the least-squares ratio of the residual to the model's current
        since the change, e = alpha (model current) with g = 1 / (1 + alpha); a loss smaller
        than the smallest band is the slow Km drift."""
        if self.jump[row] != 0.0:
            return self._nearest(self.tachometer_bands, float(self.jump[row]))
        ey, yy = self.sums[row, 0], self.sums[row, 1]
        alpha = ey / max(yy, 1e-300)
        change = 1.0 / (1.0 + alpha) - 1.0
        smallest = min(abs(b[0]) for b in self.torque_bands.values())
        if change < 0 and abs(change) < smallest:
            return self.class_ids["torque_constant_drift"]
        return self._nearest(self.torque_bands, change)

    def update(self, samples: np.ndarray) -> np.ndarray:
        """One decision per episode for a ``(n_episodes, 5)`` batch of samples."""
        step = self.step
        speed = samples[:, 2] / self.tachometer_v_per_rad_s
        monitoring = step > DC_CALIBRATION_END
        # A tachometer reading of exactly 0 V (noise never gives it) is the dropout.
        undecided = np.flatnonzero(monitoring & (self.decision == 0) & (samples[:, 2] == 0.0))
        self.decision[undecided] = self.class_ids["tachometer_dropout"]
        # Tachometer jumps, every sample once the model is fitted.
        watching = np.flatnonzero(
            monitoring & (samples[:, 2] != 0.0) & (self.previous[:, 2] != 0.0)
        )
        if len(watching):
            theta = self.theta[watching]
            before = self.previous[watching, 2] / self.tachometer_v_per_rad_s
            explained = (
                self.amplifier_a_per_v * self.previous[watching, 4]
                - theta[:, 0]
                - theta[:, 1] * self.previous[watching, 1]
                - theta[:, 2] * before
            ) / theta[:, 3]
            jump = speed[watching] - before - explained
            big = np.abs(jump) > DC_JUMP_SIGMAS * self.jump_noise_rad_s
            relative = jump / np.maximum(np.abs(before), 1e-9)
            take = big & (np.abs(relative) > np.abs(self.jump[watching]))
            self.jump[watching[take]] = relative[take]
        # Blocks: the sample [k-1, k) carries the current commanded at k-1 (C_m(k-1)), the
        # brake and speed read at k-1; a block starts at DC_WARMUP_STEPS.
        counting = step > DC_WARMUP_STEPS
        self.block[counting] += np.stack(
            [
                self.amplifier_a_per_v * self.previous[counting, 4],
                self.previous[counting, 1],
                self.previous[counting, 2] / self.tachometer_v_per_rad_s,
                (samples[counting, 2] == 0.0) | (self.previous[counting, 2] == 0.0),
            ],
            axis=1,
        )
        ending = np.flatnonzero(counting & ((step - DC_WARMUP_STEPS) % DC_BLOCK_STEPS == 0))
        starting = np.flatnonzero(step == DC_WARMUP_STEPS)
        self.block_start_speed[starting] = speed[starting]
        if len(ending):
            self._end_blocks(ending, speed[ending])
            self.block[ending] = 0.0
            self.block_start_speed[ending] = speed[ending]
        fitting = np.flatnonzero(step == DC_CALIBRATION_END)
        if len(fitting):
            self._fit(fitting)
        self.previous = samples.copy()
        self.step += 1
        return self.decision

    def _end_blocks(self, rows: np.ndarray, speed_end: np.ndarray) -> None:
        phi, y, clean = self._block_features(rows, speed_end)
        step = self.step[rows]
        # Commissioning: accumulate the fit's sums (dropouts never occur fault-free).
        calibrating = (step <= DC_CALIBRATION_END) & clean
        cal = rows[calibrating]
        if len(cal):
            phi_c, y_c = phi[calibrating], y[calibrating]
            self.gram[cal] += phi_c[:, :, None] * phi_c[:, None, :]
            self.moment[cal] += phi_c * y_c[:, None]
            self.target_energy[cal] += y_c**2
        watching = (step > DC_CALIBRATION_END) & clean
        ok = rows[watching]
        if not len(ok):
            return
        phi, y = phi[watching], y[watching]
        theta = self.theta[ok]
        speed_share = theta[:, 2] * phi[:, 2] + theta[:, 3] * phi[:, 3]
        static_share = theta[:, 0] + theta[:, 1] * phi[:, 1]
        e = y - static_share - speed_share
        # A wrong coefficient is a persistent error, not noise: the CUSUM would sum it. So the
        # residual is first shrunk by DC_MODEL_SIGMAS standard deviations of the fit's
        # prediction at this block (an adaptive dead zone: large away from the commissioning
        # data), then scaled by the noise.
        allowance = DC_MODEL_SIGMAS * np.sqrt(
            np.einsum("ij,ijk,ik->i", phi, self.covariance[ok], phi)
        )
        z = np.sign(e) * np.maximum(np.abs(e) - allowance, 0.0) / self.sigma_e[ok]
        z = np.stack([z, -z], axis=1)
        quiet = ~(self.g[ok] > 0).any(axis=1) & (self.decision[ok] == 0)
        self.sums[ok[quiet]] = 0.0
        self.g[ok] = np.maximum(0.0, self.g[ok] + z - DC_DRIFT_SIGMAS)
        # A jump is kept while the CUSUMs are off zero (the change it may have caused).
        still = ~(self.g[ok] > 0).any(axis=1) & (self.decision[ok] == 0)
        self.jump[ok[still]] = 0.0
        model = static_share + speed_share
        self.sums[ok] += np.stack([e * model, model**2], axis=1)
        # Keep learning from blocks the CUSUMs find unremarkable (both at zero before and
        # after this block, no decision): the model follows the loads and set points the
        # commissioning did not show, while a fault holds the CUSUM off zero and is not
        # learnt. Refit every DC_REFIT_BLOCKS such blocks.
        learn = ok[quiet & ~(self.g[ok] > 0).any(axis=1)]
        if len(learn):
            kept = np.isin(ok, learn)
            self.gram[learn] += phi[kept, :, None] * phi[kept, None, :]
            self.moment[learn] += phi[kept] * y[kept, None]
            self.target_energy[learn] += y[kept] ** 2
            self.learnt[learn] += 1
            refit = learn[self.learnt[learn] % DC_REFIT_BLOCKS == 0]
            if len(refit):
                self._fit(refit)
        crossed = (self.g[ok] > self.threshold).any(axis=1)
        dropout_id = self.class_ids["tachometer_dropout"]
        for row in ok[crossed | (self.decision[ok] != 0)]:
            if self.decision[row] != dropout_id:
                self.decision[row] = self._isolate(int(row))


def dc_motor_detector(torque_threshold: float = DC_TORQUE_THRESHOLD) -> DCMotorCusumDetector:
    """A :class:`DCMotorCusumDetector` for the realistic DC motor's fault catalogue (its
    size bands)."""
    from fdi_gym.faults.dc_motor import PAPER_FAULTS, dc_motor_catalogue
    from fdi_gym.plants.dc_motor import DCMotorPlant

    catalogue = dc_motor_catalogue(DCMotorPlant())
    ids = {name: i for i, name in enumerate(catalogue.class_names)}
    tachometer, torque = {}, {}
    for class_id, (_, signal, _) in enumerate(PAPER_FAULTS, start=1):
        bands = tachometer if signal == "tachometer" else torque
        bands[class_id] = catalogue.fault_class(class_id).magnitude_range
    return DCMotorCusumDetector(ids, tachometer, torque, torque_threshold)


def dc_motor_peaks(
    seeds: range | list[int], batch: int = 500, env_id: str = "DCMotor-Fault-v1"
) -> np.ndarray:
    """Per fault-free episode of ``seeds``, the peak after calibration of each one-sided CUSUM
    (``(n, 2)``: more current than the model needs, less), on the float32 observations a
    detector receives. A threshold above a peak raises no alarm there."""
    import gymnasium as gym

    from baselines.reference.calibration import fault_free_peaks

    env = gym.make(env_id).unwrapped
    return fault_free_peaks(
        dc_motor_detector(np.inf),
        env.plant_spec,
        env.plant,
        seeds,
        lambda detector: detector.g,
        batch,
        env.catalogue,
    )


def calibrate_dc_motor(
    seeds: range | list[int] = DC_CALIBRATION_SEEDS, false_alarm_rate: float = DC_FALSE_ALARM_RATE
) -> float:
    """The torque threshold, in predictive standard deviations: each one-sided CUSUM's peak
    exceeded in ``false_alarm_rate / 2`` of the fault-free episodes of ``seeds``; the two sides
    share the larger."""
    peaks = dc_motor_peaks(seeds)
    return float(np.quantile(peaks, 1.0 - false_alarm_rate / 2, axis=0).max())


def check_spaces(
    observation_space: spaces.Box, action_space: spaces.Discrete, n_signals: int, n_classes: int
) -> None:
    """The CUSUM factories' checks: observations of one sample of the env's ``n_signals``
    (``history=1``), the catalogue's ``n_classes`` actions; a mismatch raises ValueError."""
    if tuple(observation_space.shape or ()) != (n_signals,):
        raise ValueError(
            f"the CUSUM reference needs the {n_signals} signals of one sample "
            f"(history=1), got observation shape {observation_space.shape}"
        )
    if int(action_space.n) != n_classes:
        raise ValueError(f"expected Discrete({n_classes}) actions, got {action_space}")


def cusum(
    *,
    env_id: str,
    observation_space: spaces.Box,
    action_space: spaces.Discrete,
    drift_m: float = DRIFT_M,
    threshold_m: float = THRESHOLD_M,
) -> Any:
    """The CUSUM reference for ``env_id`` (``SUPPORTED_ENVS``; other envs raise ValueError).
    ``drift_m`` and ``threshold_m`` tune the two-tank detector; the DC motor's and the three
    tanks' are calibrated constants (``DC_*``; :mod:`baselines.reference.cusum_three_tanks`)."""
    if env_id not in SUPPORTED_ENVS:
        raise ValueError(
            f"the CUSUM reference supports {list(SUPPORTED_ENVS)} only, not "
            f"{env_id!r} (its residuals use each plant's equations)"
        )
    name = SPECS[env_id].name
    if name not in OWN_PLANTS:
        module = importlib.import_module(_PLANT_MODULES[env_id])
        return module.factory(observation_space, action_space)
    if name == "dc_motor":
        detector = dc_motor_detector()
        check_spaces(observation_space, action_space, 5, len(detector.class_ids))
        return detector
    from fdi_gym.faults.two_tanks import two_tanks_catalogue

    names = two_tanks_catalogue(TwoTanksPlant()).class_names
    check_spaces(observation_space, action_space, 8, len(names))
    detector = TwoTanksCusumDetector(
        {name: i for i, name in enumerate(names)}, drift_m, threshold_m
    )
    # Warm up here, inside the load time limit: the plant's integrator may be compiled (numba)
    # on its first call, which would otherwise land on the first step's time limit.
    plant = detector.plant
    plant.integrate(np.full((1, 2), 0.5), np.zeros((1, 6)), plant.nominal_parameter_values[None, :])
    return detector


if __name__ == "__main__":
    # python -m baselines.reference.cusum: recompute the DC motor thresholds (a few minutes).
    print(f"DC_TORQUE_THRESHOLD = {calibrate_dc_motor():.4g}")
