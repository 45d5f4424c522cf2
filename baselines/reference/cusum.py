"""Classical FDI reference: two-sided CUSUM on a one-step physics-model residual.

Two tanks (``TwoTanks-Fault-v0``) only, for now: :func:`cusum` raises a clear error for
any other env.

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
baselines.reference.cusum:cusum --env TwoTanks-Fault-v0``, 4 episodes per class): no false
alarm in any pre-fault zone or fault-free episode; P1 stuck off/on detected in every episode
(median 59 / 92 steps) and isolated (r_ti 1.0); V1 stuck closed detected in every episode but
isolated in one of four (taken for P1 stuck on); both frozen sensors detected within 1 step and
isolated; biases, drifts, V1 stuck open, V3 / V4 stuck and the leak never detected (this
controller keeps V1, V3 and V4 open most of the time, so their stuck-open faults hardly show,
and the stuck-closed and leak residuals stay below the drift ``k``). Isolation score 0.278,
detection score 0.327.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from fdi_gym.plants.two_tanks import ACTUATORS, TwoTanksPlant

SUPPORTED_ENVS = ("TwoTanks-Fault-v0",)
#: CUSUM drift k (m): about half the one-sample level change of a pump/valve fault.
DRIFT_M = 0.003
#: CUSUM threshold h (m), set on dev seeds for few false alarms over 5000 steps.
THRESHOLD_M = 0.2
#: Share of h the other tank's opposite CUSUM must reach to count as coupled (V3/V4 faults).
COUPLING_SHARE = 0.5
#: Identical consecutive readings that flag a frozen sensor.
FROZEN_STEPS = 3

_P1, _P2, _V1, _V2, _V3, _V4 = (ACTUATORS.index(name) for name in ACTUATORS)


class TwoTanksCusumDetector:
    """Batched two-sided CUSUM on the one-step model residual (see the module docstring)."""

    def __init__(self, class_ids: dict[str, int], drift_m: float = DRIFT_M,
                 threshold_m: float = THRESHOLD_M) -> None:
        self.plant = TwoTanksPlant()
        self.class_ids = class_ids
        self.drift_m = float(drift_m)
        self.threshold_m = float(threshold_m)
        self._batch = 0

    def _reset(self, rows: np.ndarray, batch: int) -> None:
        if batch != self._batch:
            self._batch = batch
            self.previous = np.zeros((batch, 8))
            self.g_up = np.zeros((batch, 2))
            self.g_down = np.zeros((batch, 2))
            self.decision = np.zeros(batch, dtype=np.int64)
            self.same_reading = np.zeros((batch, 2), dtype=np.int64)
            self.started = np.zeros(batch, dtype=bool)
            rows = np.arange(batch)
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

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """One decision per episode for a ``(n_episodes, 8)`` batch of observations."""
        observation = np.asarray(observation, dtype=np.float64)
        batch = observation.shape[0]
        if episode_start is None:
            episode_start = np.zeros(batch, dtype=bool)
        starting = np.flatnonzero(np.asarray(episode_start, dtype=bool))
        if batch != self._batch or len(starting):
            self._reset(starting, batch)
        running = self.started.copy()
        if running.any():
            rows = np.flatnonzero(running)
            previous = self.previous[rows]
            level = np.clip(previous[:, :2], 0.0, self.plant.parameters.tank_height_m)
            physical = np.tile(self.plant._nominal, (len(rows), 1))
            # Contiguous float64 arrays: the same argument types as the warm-up call, so a
            # compiled integrator is not compiled again for another array layout.
            actuators = np.ascontiguousarray(previous[:, 2:])
            predicted = self.plant.integrate(np.ascontiguousarray(level), actuators, physical)
            residual = observation[rows, :2] - predicted
            self.g_up[rows] = np.maximum(0.0, self.g_up[rows] + residual - self.drift_m)
            self.g_down[rows] = np.maximum(0.0, self.g_down[rows] - residual - self.drift_m)
            same = observation[rows, :2] == previous[:, :2]
            self.same_reading[rows] = np.where(same, self.same_reading[rows] + 1, 0)
            for row in rows[self.decision[rows] == 0]:
                frozen = np.flatnonzero(self.same_reading[row] >= FROZEN_STEPS - 1)
                if len(frozen):
                    self.decision[row] = self.class_ids[f"level{frozen[0] + 1}_frozen"]
                elif max(self.g_up[row].max(), self.g_down[row].max()) > self.threshold_m:
                    self.decision[row] = self._isolate(int(row))
        self.previous = observation.copy()
        self.started[:] = True
        return self.decision.copy(), state


def cusum(*, env_id: str, observation_space: spaces.Box,
                  action_space: spaces.Discrete, drift_m: float = DRIFT_M,
                  threshold_m: float = THRESHOLD_M) -> TwoTanksCusumDetector:
    """The CUSUM reference for ``env_id`` (two tanks only; other envs raise ValueError)."""
    if env_id not in SUPPORTED_ENVS:
        raise ValueError(f"the CUSUM reference supports {list(SUPPORTED_ENVS)} only, not "
                         f"{env_id!r} (its residual uses that plant's equations)")
    if observation_space.shape != (8,):
        raise ValueError(f"the CUSUM reference needs the 8 signals of one sample (history=1), "
                         f"got observation shape {observation_space.shape}")
    from fdi_gym.faults.two_tanks import two_tanks_catalogue

    names = two_tanks_catalogue(TwoTanksPlant()).class_names
    if int(action_space.n) != len(names):
        raise ValueError(f"expected Discrete({len(names)}) actions, got {action_space}")
    detector = TwoTanksCusumDetector({name: i for i, name in enumerate(names)}, drift_m,
                                     threshold_m)
    # Warm up here, inside the load time limit: the plant's integrator may be compiled (numba)
    # on its first call, which would otherwise land on the first step's time limit.
    plant = detector.plant
    plant.integrate(np.full((1, 2), 0.5), np.zeros((1, 6)), plant._nominal[None, :].copy())
    return detector
