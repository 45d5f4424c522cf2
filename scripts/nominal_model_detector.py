"""The exact-nominal-model detector of issue 13: what a detector that trusts the nominal plant
scores (``scripts/measure_robustness.py`` runs it; it is a measurement, not a reference row).

Two tanks only. The detector simulates the plant's own equations
(:meth:`fdi_gym.plants.two_tanks.TwoTanksPlant.integrate`) with the *nominal* parameters, open
loop, driven by the observed commands: the levels it expects, ``yhat``. For the first
``OBSERVER_STEPS`` steps (the benchmark zone starts there), and while tank 1 is cut off (all
its actuators closed), it corrects ``yhat`` toward the readings, which removes the initial-state
error; otherwise it never looks at the readings to predict. The residual ``r = y - yhat`` of
each tank is fault-free pure sensor noise if the plant is the nominal one -- which is what makes
this detector strong on the nominal plant and nothing else.

Detection: the mean of ``r`` over the last ``WINDOW`` steps beyond ``THRESHOLD_SIGMAS`` of its
noise (or ``FROZEN_STEPS`` identical readings: a frozen sensor). Isolation, a residual bank
re-evaluated every ``EVERY`` steps after the alarm: from the expected levels at the alarm's
window start, each fault hypothesis (bias or drift of a sensor, each actuator blocked at 0 or 1,
the leak) is simulated to the current step and the one with the least squared residual wins.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from fdi_gym.faults.two_tanks import two_tanks_catalogue
from fdi_gym.plants.two_tanks import ACTUATORS, TwoTanksPlant

OBSERVER_STEPS = 100
OBSERVER_GAIN = 0.05
WINDOW = 50
THRESHOLD_SIGMAS = 5.0
FROZEN_STEPS = 3
EVERY = 25
#: The longest stretch of the past a hypothesis is simulated over (steps).
HISTORY = 200
LEAK_FRACTION = 0.3


class NominalModelDetector:
    """Batched open-loop nominal-model residual detector with a hypothesis bank."""

    def __init__(self) -> None:
        self.plant = TwoTanksPlant()
        catalogue = two_tanks_catalogue(self.plant)
        self.ids = {name: i for i, name in enumerate(catalogue.class_names)}
        self.nominal = self.plant.nominal_parameter_values
        self.sigma = self.plant.parameters.level_noise_std_m
        self._batch = 0

    def _reset(self, batch: int) -> None:
        self._batch = batch
        self.step = 0
        self.expected = np.zeros((batch, 2))
        self.history_y = np.zeros((HISTORY, batch, 2))
        self.history_u = np.zeros((HISTORY, batch, 6))
        self.history_hat = np.zeros((HISTORY, batch, 2))
        self.decision = np.zeros(batch, dtype=np.int64)
        self.alarm_step = np.full(batch, -1)
        self.same = np.zeros((batch, 2), dtype=np.int64)
        self.previous = np.zeros((batch, 8))

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        y = np.asarray(observation, dtype=np.float64)
        batch = y.shape[0]
        if (episode_start is not None and np.any(episode_start)) or batch != self._batch:
            self._reset(batch)
        k = self.step
        if k == 0:
            self.expected = y[:, :2].copy()
        else:
            self.expected = self.plant.integrate(
                np.clip(self.expected, 0.0, 1.0),
                np.ascontiguousarray(self.previous[:, 2:]),
                np.tile(self.nominal, (batch, 1)),
            )
            # Observe while the benchmark zone has not started, and while tank 1 is cut off
            # (P1, V1, V3, V4 all closed: the paper mode's start-up), where its level cannot
            # change and an initial error would otherwise persist.
            isolated = (self.previous[:, [2, 4, 6, 7]] == 0).all(axis=1)
            gain = np.where((k < OBSERVER_STEPS) | isolated, OBSERVER_GAIN, 0.0)[:, None]
            self.expected += gain * (y[:, :2] - self.expected)
            self.same = np.where(y[:, :2] == self.previous[:, :2], self.same + 1, 0)
        slot = k % HISTORY
        self.history_y[slot], self.history_hat[slot] = y[:, :2], self.expected
        self.history_u[slot] = y[:, 2:]
        if k >= OBSERVER_STEPS + WINDOW:
            last = [(k - j) % HISTORY for j in range(WINDOW)]
            mean = (self.history_y[last] - self.history_hat[last]).mean(axis=0)
            fired = (np.abs(mean) > THRESHOLD_SIGMAS * self.sigma / np.sqrt(WINDOW)).any(axis=1)
            frozen = (self.same >= FROZEN_STEPS - 1).any(axis=1)
            new = (self.decision == 0) & (fired | frozen)
            self.alarm_step[new] = k
            for row in np.flatnonzero(new & frozen):
                self.decision[row] = self.ids[f"level{int(np.argmax(self.same[row])) + 1}_frozen"]
            due = (self.alarm_step >= 0) & ((k - self.alarm_step) % EVERY == 0)
            for row in np.flatnonzero(due & ~frozen):
                if "frozen" not in self._name(self.decision[row]):
                    self.decision[row] = self._isolate(row, k)
        self.previous = y.copy()
        self.step += 1
        return self.decision.copy(), state

    def _name(self, class_id: int) -> str:
        return next((n for n, i in self.ids.items() if i == class_id), "nominal")

    def _isolate(self, row: int, k: int) -> int:
        start = max(self.alarm_step[row] - WINDOW, k - HISTORY + 1, OBSERVER_STEPS)
        steps = [(j % HISTORY) for j in range(start, k + 1)]
        y = self.history_y[steps, row]
        u = self.history_u[steps, row]
        hat = self.history_hat[steps, row]
        r = y - hat
        scores: dict[str, float] = {}
        t = np.arange(len(steps), dtype=float)
        for sensor in (0, 1):
            other = 1 - sensor
            bias = r[:, sensor].mean()
            scores[f"level{sensor + 1}_bias"] = float(
                ((r[:, sensor] - bias) ** 2).sum() + (r[:, other] ** 2).sum()
            )
            slope = (t * r[:, sensor]).sum() / max((t * t).sum(), 1e-12)
            scores[f"level{sensor + 1}_drift"] = float(
                ((r[:, sensor] - slope * t) ** 2).sum() + (r[:, other] ** 2).sum()
            )
        hypotheses = [
            (f"{a}_stuck_at_{v}", ACTUATORS.index(a), float(v), 0.0)
            for a in ("P1", "V1", "V3", "V4")
            for v in (0, 1)
        ]
        hypotheses.append(("tank1_leak", -1, 0.0, LEAK_FRACTION))
        n = len(hypotheses)
        level = np.repeat(hat[:1], n, axis=0)
        physical = np.tile(self.nominal, (n, 1))
        physical[-1, self.plant.parameter_names.index("leak_section_tank1_m2")] = (
            LEAK_FRACTION * self.plant.parameters.pipe_section_m2
        )
        sse = np.zeros(n)
        for j in range(len(steps)):
            sse += ((y[j] - level) ** 2).sum(axis=1)
            if j + 1 < len(steps):
                applied = np.repeat(u[j][None, :], n, axis=0)
                for h, (_, index, value, _) in enumerate(hypotheses):
                    if index >= 0:
                        applied[h, index] = value
                level = self.plant.integrate(np.clip(level, 0.0, 1.0), applied, physical)
        for h, (name, _, _, _) in enumerate(hypotheses):
            scores[name] = float(sse[h])
        return self.ids[min(scores, key=scores.get)]


def factory(
    *, env_id: str, observation_space: spaces.Box, action_space: spaces.Discrete
) -> NominalModelDetector:
    """The detector for a two-tank env (any variation: it always assumes the nominal plant)."""
    if not env_id.startswith("TwoTanks-Fault"):
        raise ValueError(f"the nominal-model detector models the two tanks only, not {env_id!r}")
    if observation_space.shape != (8,):
        raise ValueError(f"needs the 8 signals of one sample, got {observation_space.shape}")
    return NominalModelDetector()
