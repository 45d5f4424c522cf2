"""Steps the ranked rows' training scripts share (``baselines.learned.train``,
``baselines.nnarx.train_ranked``, ``baselines.dynamic_nn.ranked``): the checks of their
settings, the labelled steps a classifier learns from, and the decision step (calibrate a
:class:`~baselines.common.decision.DecisionRule` on fault-free calibration episodes, then tune
it on dev). Each script still reads top to bottom; these are the parts that were the same.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from baselines.common.decision import (
    DecisionRule,
    calibrate_threshold,
    fault_log_odds,
    persistent_peaks,
    tune,
)

#: What a dev loader returns: ``(observations, fault_class, onset_step, seeds)`` of the dev
#: split (:func:`baselines.learned.train.dev_episodes`).
DevEpisodes = tuple[NDArray[Any], NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]


def check_settings(config: Any, counts: Iterable[str]) -> None:
    """The checks of a training run's settings: each field ``counts`` of ``config`` an int (not
    a bool), ``seed`` >= 0 and the others >= 1; ``config.budget`` in ``[0, 1)`` and
    ``config.minutes`` > 0. A ValueError names the first that is not."""
    for name in counts:
        value = getattr(config, name)
        least = 0 if name == "seed" else 1
        if isinstance(value, bool) or not isinstance(value, int) or value < least:
            raise ValueError(f"{name} must be an int >= {least}, got {value!r}")
    if not 0.0 <= config.budget < 1.0:
        raise ValueError(f"budget must be in [0, 1), got {config.budget!r}")
    if not config.minutes > 0:
        raise ValueError(f"minutes must be > 0, got {config.minutes!r}")


def labelled_steps(
    n_steps: int, fault_class: int, onset: int, window: int, first_onset: int, stride: int
) -> NDArray[np.int64]:
    """The steps of one episode of ``n_steps`` a classifier learns from: every ``stride``-th
    step from the env's first possible onset (or the last step, if the episode is shorter),
    up to the end of a fault-free episode, or two of its class's detection windows
    (``window`` steps) past a faulty one's ``onset``."""
    steps = np.arange(n_steps)
    end = n_steps if fault_class == 0 else min(n_steps, int(onset) + 2 * int(window))
    keep = steps[(steps >= min(first_onset, n_steps - 1)) & (steps < end)]
    return keep[(keep - keep[0]) % stride == 0] if len(keep) else keep


def decision_step(
    env: Any,
    env_id: str,
    episode_scores: Callable[..., ArrayLike],
    config: Any,
    dev_episodes: Callable[[str], DevEpisodes],
    *,
    persistences: Sequence[int],
    margins: Sequence[float],
    fixed_class_rule: str,
    seeded: bool = False,
) -> dict[str, Any]:
    """The decision step of a ranked training script; returns the summary it writes to
    ``decision.json``.

    ``episode_scores`` maps whole episodes ``(n, steps, n_signals)`` to their per-step class
    log-scores ``(n, steps, n_classes)``, as the detector computes them. The fault log-odds
    of ``config.calibration_episodes`` fault-free calibration episodes of ``config.n_steps``
    (:func:`fdi_gym.benchmark.calibration.calibration_observations`) calibrate the threshold
    to at most ``config.budget`` alarmed episodes; with ``config.dev``,
    :func:`~baselines.common.decision.tune` then chooses the persistence, margin and class
    rule on the grid ``persistences`` x ``margins`` for the isolation score on the dev split
    (``dev_episodes(env_id)``). Without (the reduced retraining tests): persistence 3 and
    ``fixed_class_rule``. ``env`` (the unwrapped env of ``env_id``) gives the scoring zone,
    the class windows and the first possible onset (no alarm before it). ``seeded`` (a
    privileged detector's training): ``episode_scores`` also takes the episodes' seeds (the
    calibration episodes', and the fourth item of ``dev_episodes``)."""
    from fdi_gym.benchmark.calibration import calibration_observations

    first_onset = int(env.catalogue.onset_range[0])
    budget, calibration_episodes = config.budget, config.calibration_episodes
    cal_obs, cal_seeds = calibration_observations(
        env_id, calibration_episodes, steps=config.n_steps
    )
    cal_odds = fault_log_odds(
        episode_scores(cal_obs, cal_seeds) if seeded else episode_scores(cal_obs)
    )
    tuned: dict[str, Any]
    if config.dev:
        dev_obs, dev_fc, dev_onset, dev_seeds = dev_episodes(env_id)
        result = tune(
            episode_scores(dev_obs, dev_seeds) if seeded else episode_scores(dev_obs),
            dev_fc,
            dev_onset,
            env.plant_spec.benchmark_zone,
            tuple(env.class_window_steps),
            cal_odds,
            budget=budget,
            earliest_step=first_onset,
            persistences=persistences,
            margins=margins,
        )
        rule, cal_share = result.rule, result.calibration_alarm_share
        tuned = {"dev_isolation_score": round(result.score, 6), "tried": result.tried}
    else:
        threshold = calibrate_threshold(cal_odds, 3, budget, first_onset)
        rule = DecisionRule(threshold, 3, first_onset, fixed_class_rule, budget)
        cal_share = float(np.mean(persistent_peaks(cal_odds, 3, first_onset) > threshold))
        tuned = {"dev_isolation_score": None, "tried": []}
    return {
        "env_id": env_id,
        "rule": rule.to_dict(),
        "calibration_episodes": calibration_episodes,
        "calibration_alarm_share": cal_share,
        **tuned,
    }
