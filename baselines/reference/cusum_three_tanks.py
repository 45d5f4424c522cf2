"""CUSUM reference for ``ThreeTanks-Fault-v0``: one-step flow-balance residuals of the three tanks,
re-centred on each episode's commissioning zone, two-sided CUSUMs, isolation by signature.

Residuals. At step ``k`` the detector predicts the three levels from the plant equations
(:meth:`fdi_gym.plants.three_tanks.ThreeTanksPlant.integrate`, nominal parameters, RK4 over one
sample) started from the previous *reported* levels ``y(k-1)`` under the previous *commanded*
pump flows ``u(k-1)``, and forms ``r(k) = y(k) - yhat(k)`` per tank. Every episode is a
slightly different rig (outflow coefficients +-5 %, pump gains +-3 %): at the regulated operating
point that shifts each residual's mean by up to about 2e-4 m per step, as much as a small leak.
So the detector *commissions* each episode: over the fault-free steps ``t_on .. first onset - 1``
(200..999, public protocol: the catalogue's onset range) it averages ``r`` and from then on
monitors ``r - mean``. Fault-free, that residual has a standard deviation of about
``sqrt(2) x 0.002`` m per step but its sum stays within a few millimetres (the noise of the
readings telescopes), so small persistent flow imbalances accumulate clearly.

Detection. A two-sided CUSUM per tank, ``g+ = max(0, g+ + r - k)``, ``g- = max(0, g- - r - k)``,
drift ``k = DRIFT_M``; the first crossing of a threshold raises the alarm, which is then held
to the end of the episode (faults are permanent here). Thresholds: from fault-free episodes
(``CALIBRATION_SEEDS``, small integers, disjoint from the leaderboard's 63-bit split seeds),
each of the six one-sided CUSUMs' peak over the monitored steps exceeded in a sixth of
``FALSE_ALARM_RATE`` (1 %) of them, the two sides of a tank sharing the larger;
``python -m baselines.reference.cusum_three_tanks`` recomputes them. A level sensor whose
report repeats exactly (``FROZEN_STEPS`` in a row; noise never does) is flagged frozen at once.

Isolation, re-evaluated at a few fixed delays after the alarm so the class sharpens as data
accumulates. On the cumulative residual ``z = sum(r - mean)`` of the last ``HISTORY_STEPS``
steps the detector fits a line before and a parabola after a change time ``tau`` chosen for the
least squared error over the three tanks (a two-phase regression; the parabola follows the
closed loop's settling and a drift's growth). The mean change of slope after ``tau`` (the
fault's residual per step, one number per tank) is matched with the signatures of the classes,
derived from the plant equations at the nominal operating point (a leak or a worn pump lowers
its tank's balance; a clogged pipe moves flow from one tank's balance to the other's; a biased
level sensor makes the model's flows wrong, e.g. level 1 reading high looks like more flow
T1 -> T3 than there is). Classes with the same signature are told apart by shape: a sensor bias
makes ``z`` *jump* at ``tau`` (the reading steps, the model does not; measured by local fits on
either side, beyond what a ``tau`` off by ``CHANGE_TIME_STEPS`` would make of a steep ramp), a
drift makes the residual *grow* (``z`` bends upward) and stays smaller than the smallest clog's
residual, a clogged pipe does neither.

==========================================  =============================================
signature (residual change, T1 T2 T3)       class
==========================================  =============================================
``- 0 0``                                   ``tank1_leak`` (a worn pump 1 looks the same)
``0 - 0``                                   ``tank2_leak`` (a worn pump 2 looks the same)
``0 0 -``                                   ``tank3_leak``
``+ 0 -``                                   ``level1_bias`` if ``z1`` jumps, ``level1_drift``
                                            if it bends or is below half the smallest
                                            clog's residual, else ``pipe13_clog``
``0 - +``                                   ``pipe32_clog``
level 2 reads high: ``0 + -``               ``level2_bias`` if ``z2`` jumps, else ``level2_drift``
level 3 reads high: ``- - +``               ``level3_bias`` if ``z3`` jumps, else ``level3_drift``
identical readings of sensor i              ``level<i>_frozen``
==========================================  =============================================

What it cannot do: a leak in T1 and a gain loss of pump 1 (likewise T2 and pump 2) change the
balance of their tank alike at the regulated operating point, so the pump faults are reported
as leaks; small sensor drifts stay below the CUSUM drift for hundreds of steps; a small bias
(5 mm, 2.5 noise sigmas) jumps too little to be told from a clog reliably; it assumes the
default plant parameters and set points.

Measured on the official dev split (``python -m leaderboard evaluate
baselines.reference.cusum:cusum --env ThreeTanks-Fault-v0``): see ``docs/three_tanks.md``
(section "The CUSUM reference"), which also records the calibration run.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np

from fdi_gym.detectors import BatchDetector

#: The env this detector serves.
ENV_ID = "ThreeTanks-Fault-v0"
#: CUSUM drift k (m per step) of every tank's centred residual: three times the error of the
#: commissioning mean (about 1e-5 m per step after 800 steps) and a fifth of the smallest leak's
#: residual (2e-4 m per step).
DRIFT_M = 4e-5
#: Designed share of fault-free episodes with a (false) alarm after the commissioning zone.
FALSE_ALARM_RATE = 0.01
#: Thresholds h per tank (m), from :func:`calibrate` on the fault-free episodes of
#: ``CALIBRATION_SEEDS`` (each one-sided CUSUM's per-episode peak exceeded in
#: FALSE_ALARM_RATE / 6 of the episodes; a tank's two sides share the larger).
THRESHOLDS_M = (0.01554, 0.01593, 0.01513)
#: Seeds of the calibration episodes (``gymnasium.utils.seeding.np_random(seed)``, as
#: ``env.reset(seed=...)``): small integers, disjoint from the leaderboard's 63-bit split seeds.
CALIBRATION_SEEDS = range(2_000_000, 2_003_000)
#: Identical consecutive readings that flag a frozen sensor.
FROZEN_STEPS = 3
#: Steps of cumulative residual kept for the change-time fit.
HISTORY_STEPS = 1024
#: Fewest steps on either side of a candidate change time.
SEGMENT_MIN_STEPS = 10
#: Delays after the alarm (steps) at which the class is re-evaluated.
REISOLATE_AFTER_STEPS = (0, 10, 25, 50, 100, 200, 400, 800)
#: ``_REISOLATE[d]``: whether ``d`` (clipped to -1 .. its last entry, both False) is one of
#: REISOLATE_AFTER_STEPS (a table look-up instead of ``np.isin`` on every step).
_REISOLATE = np.zeros(max(REISOLATE_AFTER_STEPS) + 2, dtype=bool)
_REISOLATE[list(REISOLATE_AFTER_STEPS)] = True
#: A jump of ``z`` at the change time above this (m) marks a sensor bias (the smallest bias is
#: 0.005 m; the noise of the jump's estimate is about 0.001 m).
JUMP_M = 0.003
#: Steps on either side of the change time of the local fits whose gap is the jump.
JUMP_FIT_STEPS = 60
#: How many steps the fitted change time may be off (at 2 mm noise a ramp of 1.5 mm per step
#: is not resolved better): a ramp's apparent jump, this many steps of its slope, is allowed.
CHANGE_TIME_STEPS = 5
#: A post-change residual that grows by more than this share over the post-change segment
#: (from the quadratic fit's start to its end) marks a drift.
BEND_SHARE = 0.6
#: A change of slope below this share of the smallest clog's (the catalogue's lowest clog times
#: the nominal flow T1 -> T3) is too small for a clog: a level-1 drift.
CLOG_SHARE = 0.5


@dataclass(frozen=True)
class Signature:
    """One isolable signature: the residual change per unit fault (T1, T2, T3) and the classes
    that share it, by shape (``step`` for a plain change of slope, ``jump`` for a jump of the
    cumulative residual of tank ``sensor``, ``bend``; a slope change below ``step_min`` along
    the unit direction, in m per step, is ``bend``'s)."""

    direction: np.ndarray
    step: str
    jump: str | None = None
    bend: str | None = None
    step_min: float = 0.0
    sensor: int = 0


class ThreeTanksCusumDetector(BatchDetector):
    """Batched two-sided CUSUM on the commissioned one-step flow residuals (see the module
    docstring)."""

    n_signals = 5  # level1, level2, level3, pump 1, pump 2

    def __init__(
        self,
        class_ids: dict[str, int],
        thresholds_m: tuple[float, float, float] = THRESHOLDS_M,
        drift_m: float = DRIFT_M,
    ) -> None:
        import fdi_gym
        from fdi_gym.faults.three_tanks import three_tanks_catalogue
        from fdi_gym.plants.three_tanks import ThreeTanksPlant

        spec = fdi_gym.SPECS[ENV_ID]
        self.plant = ThreeTanksPlant()
        self.class_ids = class_ids
        self.thresholds = np.asarray(thresholds_m, dtype=np.float64)
        self.drift_m = float(drift_m)
        catalogue = three_tanks_catalogue(self.plant)
        self.catalogue = catalogue
        #: Commissioning zone: the scored fault-free steps before the first possible onset.
        self.commission = (spec.benchmark_zone.t_on, catalogue.onset_range[0])
        self.nominal = self.plant.nominal_parameter_values
        self._nominal_rows: dict[int, np.ndarray] = {}
        self.tank_height_m = self.plant.parameters.tank_height_m
        self.signatures = self._signatures()
        self._frozen_ids = np.array([class_ids[f"level{i}_frozen"] for i in (1, 2, 3)])

    # -- the signatures, from the plant equations ---------------------------------------------
    def _signatures(self) -> list[Signature]:
        """Residual change per unit fault at the nominal operating point, from the model: a
        flow fault changes one balance (or moves flow between two), a biased sensor ``i`` gives
        ``-(yhat(y + e_i) - yhat(y)) / 1`` (the model's one-step prediction from a level that
        reads high)."""
        levels, commands = self.plant.steady_state(self.nominal)
        step = 1e-4
        base = self._predict(levels[None, :], commands[None, :])[0]
        bias = []
        for i in range(3):
            moved = levels.copy()
            moved[i] += step
            bias.append(
                -(self._predict(moved[None, :], commands[None, :])[0] - base - np.eye(3)[i] * step)
                / step
            )
        unit = np.eye(3)
        # The smallest clog of T1 -> T3 takes its share of the nominal flow from both balances.
        p = self.plant.parameters
        clog = next(c for c in self.catalogue.classes if c.name == "pipe13_clog")
        pipe_root = p.pipe_section_m2 * np.sqrt(2.0 * p.gravity_m_s2)
        flow13 = p.outflow_coefficient_13 * pipe_root * np.sqrt(levels[0] - levels[2])
        clog_min = CLOG_SHARE * clog.magnitude_range[0] * flow13 / p.tank_section_m2 * np.sqrt(2)
        signatures = [
            Signature(-unit[0], "tank1_leak"),
            Signature(-unit[1], "tank2_leak"),
            Signature(-unit[2], "tank3_leak"),
            Signature(bias[0], "pipe13_clog", "level1_bias", "level1_drift", clog_min, 0),
            Signature(np.array([0.0, -1.0, 1.0]), "pipe32_clog"),
            Signature(bias[1], "level2_drift", "level2_bias", "level2_drift", sensor=1),
            Signature(bias[2], "level3_drift", "level3_bias", "level3_drift", sensor=2),
        ]
        named = {n for s in signatures for n in (s.step, s.jump, s.bend) if n is not None}
        missing = sorted(named - set(self.class_ids))
        if missing:
            raise ValueError(
                f"the three-tank CUSUM needs the classes {missing}, which the "
                f"catalogue {sorted(self.class_ids)} does not have"
            )
        return signatures

    def _predict(self, levels: np.ndarray, commands: np.ndarray) -> np.ndarray:
        levels = np.ascontiguousarray(np.clip(levels, 0.0, self.tank_height_m))
        physical = self._nominal_rows.get(len(levels))
        if physical is None:  # one (B, n) array per batch size, not a copy per step
            physical = np.repeat(self.nominal[None, :], len(levels), axis=0)
            self._nominal_rows[len(levels)] = physical
        return self.plant.integrate(levels, np.ascontiguousarray(commands), physical)

    # -- per-row state (fdi_gym.detectors.BatchDetector) --------------------------------------
    def start_batch(self, n_rows: int) -> None:
        self.previous = np.zeros((n_rows, 5))
        self.steps = np.zeros(n_rows, dtype=np.int64)
        self.residual_sum = np.zeros((n_rows, 3))
        self.residual_count = np.zeros(n_rows)
        self.offset = np.zeros((n_rows, 3))
        self.z = np.zeros((n_rows, 3))
        self.history = np.zeros((n_rows, HISTORY_STEPS, 3))
        self.monitored = np.zeros(n_rows, dtype=np.int64)
        self.g_up = np.zeros((n_rows, 3))
        self.g_down = np.zeros((n_rows, 3))
        self.same_reading = np.zeros((n_rows, 3), dtype=np.int64)
        self.alarm_step = np.full(n_rows, -1, dtype=np.int64)
        self.frozen = np.zeros(n_rows, dtype=bool)
        self.decision = np.zeros(n_rows, dtype=np.int64)

    def reset_rows(self, rows: np.ndarray) -> None:
        for array in (
            self.steps,
            self.residual_sum,
            self.residual_count,
            self.offset,
            self.z,
            self.monitored,
            self.g_up,
            self.g_down,
            self.same_reading,
            self.decision,
        ):
            array[rows] = 0
        self.alarm_step[rows] = -1
        self.frozen[rows] = False

    def update(self, samples: np.ndarray) -> np.ndarray:
        """One decision per episode for a ``(n_episodes, 5)`` batch of samples."""
        rows = np.flatnonzero(self.steps >= 1)
        if len(rows):
            self._advance(rows, samples[rows])
        self.previous = samples.copy()
        self.steps += 1
        return self.decision

    def _advance(self, rows: np.ndarray, observation: np.ndarray) -> None:
        previous = self.previous[rows]
        residual = observation[:, :3] - self._predict(previous[:, :3], previous[:, 3:5])
        step = self.steps[rows]
        first, end = self.commission
        commissioning = (step >= first) & (step < end)
        self.residual_sum[rows[commissioning]] += residual[commissioning]
        self.residual_count[rows[commissioning]] += 1
        starting = rows[step == end]
        if len(starting):
            count = np.maximum(self.residual_count[starting], 1.0)[:, None]
            self.offset[starting] = self.residual_sum[starting] / count
        # Frozen sensors, from any step on (a repeated float report is no noise).
        same = observation[:, :3] == previous[:, :3]
        self.same_reading[rows] = np.where(same, self.same_reading[rows] + 1, 0)
        frozen = (self.same_reading[rows] >= FROZEN_STEPS - 1) & ~self.frozen[rows, None]
        newly = frozen.any(axis=1)
        if newly.any():
            hit = rows[newly]
            self.frozen[hit] = True
            self.decision[hit] = self._frozen_ids[np.argmax(frozen[newly], axis=1)]
        # The cumulative raw residual of every step (the change fit is the same for it and for
        # the centred one: they differ by a line).
        self.z[rows] += residual
        self.history[rows, step % HISTORY_STEPS] = self.z[rows]
        monitoring = step >= end
        if not monitoring.any():
            return
        mrows = rows[monitoring]
        centred = residual[monitoring] - self.offset[mrows]
        self.monitored[mrows] += 1
        self.g_up[mrows] = np.maximum(0.0, self.g_up[mrows] + centred - self.drift_m)
        self.g_down[mrows] = np.maximum(0.0, self.g_down[mrows] - centred - self.drift_m)
        crossed = np.maximum(self.g_up[mrows], self.g_down[mrows]) > self.thresholds
        new_alarm = crossed.any(axis=1) & (self.alarm_step[mrows] < 0)
        self.alarm_step[mrows[new_alarm]] = self.monitored[mrows[new_alarm]]
        since = self.monitored[mrows] - self.alarm_step[mrows]
        due = (
            (self.alarm_step[mrows] >= 0)
            & ~self.frozen[mrows]
            & _REISOLATE[np.clip(since, -1, len(_REISOLATE) - 1)]
        )
        for row in mrows[due]:
            self.decision[row] = self.class_ids[self.isolate(int(row))]

    # -- isolation ----------------------------------------------------------------------------
    @staticmethod
    @functools.lru_cache(maxsize=8)
    def _design(n: int) -> tuple[np.ndarray, ...]:
        """What :meth:`change_fit` computes from the length ``n`` alone (the same arrays as
        before, computed once per length: the history is mostly full, ``n = HISTORY_STEPS``):
        the scaled time's powers, the candidate change times, the line fits' moments on
        ``[0, tau)`` and the parabola fits' moment matrices on ``[tau, n)``."""
        # Scaled time: the moment matrices stay well conditioned.
        t = np.arange(n, dtype=np.float64) / n
        powers = t[:, None] ** np.arange(5)
        moments = np.concatenate([np.zeros((1, 5)), np.cumsum(powers, axis=0)])
        taus = np.arange(SEGMENT_MIN_STEPS, n - SEGMENT_MIN_STEPS + 1)
        zero, full = np.zeros_like(taus), np.full_like(taus, n)
        line = moments[taus] - moments[zero]
        count, st, stt = line[:, :1], line[:, 1:2], line[:, 2:3]
        spread = stt - st * st / count
        after = moments[full] - moments[taus]
        matrix = np.stack([after[:, j : j + 3] for j in range(3)], axis=1)
        design = (powers, taus, zero, full, count, st, spread, matrix)
        for array in design:
            array.flags.writeable = False
        return design

    @staticmethod
    def change_fit(z: np.ndarray) -> dict[str, Any]:
        """Two-phase regression on a cumulative residual ``z`` ``(n, 3)``: the change time
        ``tau`` (index into ``z``) with the least squared error, over the three tanks, of a
        line per tank before it and a parabola after it (the closed loop bends the faulty
        residual as it settles, a drift bends it for good), and per tank the mean slope change
        over the post-change segment and the jump of ``z`` at ``tau``."""
        n = len(z)
        powers, taus, zero, full, count, st, spread, matrix = ThreeTanksCusumDetector._design(n)
        weighted = np.concatenate(
            [np.zeros((1, 3, 3)), np.cumsum(powers[:, :3, None] * z[:, None, :], axis=0)]
        )
        squares = np.concatenate([np.zeros((1, 3)), np.cumsum(z * z, axis=0)])
        # The least squared error per candidate and tank of a line on [0, tau) ...
        v = weighted[taus] - weighted[zero]
        sz, stz = v[:, 0], v[:, 1]
        line_sse = (
            (squares[taus] - squares[zero])
            - sz * sz / count
            - (stz - st * sz / count) ** 2 / spread
        )
        # ... and of a parabola on [tau, n): sum z^2 - v^T M^-1 v with the moments M and v.
        v = weighted[full] - weighted[taus]
        parabola_sse = (squares[full] - squares[taus]) - (v * np.linalg.solve(matrix, v)).sum(
            axis=1
        )
        total = (line_sse + parabola_sse).sum(axis=1)
        tau = int(taus[np.argmin(total)])
        steps = np.arange(n, dtype=np.float64) - tau
        before = np.polyfit(steps[:tau], z[:tau], 1)
        after = np.polyfit(steps[tau:], z[tau:], 2)
        length = n - tau
        # The jump from local fits on either side: far from tau the parabola follows the
        # closed loop's slower bends, not the change.
        pre, post = slice(max(0, tau - JUMP_FIT_STEPS), tau), slice(tau, tau + JUMP_FIT_STEPS)
        near_before = np.polyfit(steps[pre], z[pre], 1)
        degree = 2 if len(steps[post]) >= 3 * SEGMENT_MIN_STEPS else 1
        near_after = np.polyfit(steps[post], z[post], degree)
        return {
            "tau": tau,
            "slope_change": after[1] + after[0] * (length - 1) - before[0],
            "jump": near_after[-1] - near_before[-1],
            "bend": 2.0 * after[0] * (length - 1),
            "final_slope_change": after[1] + 2.0 * after[0] * (length - 1) - before[0],
        }

    def isolate(self, row: int) -> str:
        """The class name for an alarmed ``row`` (see the module docstring's table)."""
        last = int(self.steps[row])
        n = int(min(last - self.commission[0] + 1, HISTORY_STEPS))
        steps = np.arange(last - n + 1, last + 1)
        # Centred on the commissioning mean (for the bend test; the fit does not need it).
        z = self.history[row, steps % HISTORY_STEPS] - steps[:, None] * self.offset[row]
        if n < 2 * SEGMENT_MIN_STEPS + 1:
            return self.signatures[0].step
        fit = self.change_fit(z)
        change = fit["slope_change"]
        scores = [
            float(change @ s.direction) / (np.linalg.norm(s.direction) + 1e-300)
            for s in self.signatures
        ]
        index = int(np.argmax(scores))
        best = self.signatures[index]
        # A biased sensor's reading (and so its tank's cumulative residual) jumps upwards; a
        # change time a few steps off turns a steep ramp into an apparent jump too.
        sensor = best.sensor
        if best.jump is not None and fit["jump"][sensor] > JUMP_M + CHANGE_TIME_STEPS * abs(
            change[sensor]
        ):
            return best.jump
        if best.bend is not None and (
            scores[index] < best.step_min or self._bends(fit, best.direction)
        ):
            return best.bend
        return best.step

    @staticmethod
    def _bends(fit: dict[str, Any], direction: np.ndarray) -> bool:
        """Whether the post-change residual along ``direction`` grows: the parabola's rise of
        slope over the segment exceeds ``BEND_SHARE`` of its final slope change."""
        unit = direction / np.linalg.norm(direction)
        bend = float(fit["bend"] @ unit)
        final = float(fit["final_slope_change"] @ unit)
        return final > 0 and bend > BEND_SHARE * final


def three_tanks_detector(
    thresholds_m: tuple[float, float, float] = THRESHOLDS_M, drift_m: float = DRIFT_M
) -> ThreeTanksCusumDetector:
    """A :class:`ThreeTanksCusumDetector` for the env's fault catalogue."""
    from fdi_gym.faults.three_tanks import three_tanks_catalogue
    from fdi_gym.plants.three_tanks import ThreeTanksPlant

    names = three_tanks_catalogue(ThreeTanksPlant()).class_names
    return ThreeTanksCusumDetector({name: i for i, name in enumerate(names)}, thresholds_m, drift_m)


def three_tanks_factory(observation_space: Any, action_space: Any) -> ThreeTanksCusumDetector:
    """The detector for the leaderboard (through :func:`baselines.reference.cusum.cusum`):
    checks the spaces (one sample of the five signals, the catalogue's classes) and warms up
    the compiled integrator inside the load time limit."""
    from baselines.reference.cusum import check_spaces

    detector = three_tanks_detector()
    check_spaces(observation_space, action_space, 5, len(detector.class_ids))
    detector.predict(np.zeros((1, 5), dtype=np.float32), episode_start=np.array([True]))
    detector.predict(np.zeros((1, 5), dtype=np.float32), episode_start=np.array([False]))
    detector.change_fit(np.random.default_rng(0).normal(size=(4 * SEGMENT_MIN_STEPS, 3)))
    return detector


#: The factory :func:`baselines.reference.cusum.cusum` finds by the plant's spec name.
factory = three_tanks_factory


def cusum_peaks(seeds: range | list[int], batch: int = 500, drift_m: float = DRIFT_M) -> np.ndarray:
    """Per fault-free episode of ``seeds``, the peak over the monitored steps of each
    one-sided CUSUM (``(n, 6)``: up then down, tanks 1-3), on the float32 observations a
    detector receives. Thresholds above a peak raise no alarm in that episode."""
    import fdi_gym
    from baselines.reference.calibration import fault_free_peaks

    detector = three_tanks_detector((np.inf,) * 3, drift_m)
    return fault_free_peaks(
        detector,
        fdi_gym.SPECS[ENV_ID],
        detector.plant,
        seeds,
        lambda d: np.hstack([d.g_up, d.g_down]),
        batch,
    )


def calibrate(
    seeds: range | list[int] = CALIBRATION_SEEDS, false_alarm_rate: float = FALSE_ALARM_RATE
) -> tuple[float, float, float]:
    """Thresholds (m) per tank: each one-sided CUSUM's peak exceeded in ``false_alarm_rate /
    6`` of the fault-free episodes of ``seeds``, a tank's two sides sharing the larger."""
    quantile = np.quantile(cusum_peaks(seeds), 1.0 - false_alarm_rate / 6, axis=0)
    return tuple(float(max(quantile[i], quantile[i + 3])) for i in range(3))


if __name__ == "__main__":
    # python -m baselines.reference.cusum_three_tanks: recompute the thresholds (minutes).
    thresholds = calibrate()
    print("THRESHOLDS_M = (" + ", ".join(f"{h:.4g}" for h in thresholds) + ")")
