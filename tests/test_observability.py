"""Every fault class is observable in the ranked (realistic) envs: after the onset, a faulty
run's observations differ from the fault-free run of the same seed (and before the onset they
are identical). Checked for every named scenario and a sample of drawn ones (the dev split's
episodes of each class), full length, in the native vector env. A class that fails this is
1 / n of the score nobody can earn. The paper-faithful variants are checked too, and their
unobservable classes are stated, not hidden (``PAPER_UNOBSERVABLE``)."""

from __future__ import annotations

from functools import cache

import gymnasium as gym
import numpy as np
import pytest

import fdi_gym
from fdi_gym.benchmark.splits import plan_split

DRAWN_PER_CLASS = 3
NAMED_SEED = 1000
#: Classes of the paper-faithful variants whose runs equal their fault-free twins: messai2005's
#: controller never commands V1 closed after the start-up, so V1 blocked open changes nothing
#: (the realistic mode's valve test is what makes it observable there).
PAPER_UNOBSERVABLE = {"TwoTanks-Fault-Paper-v1": {"V1_stuck_at_1"}, "DCMotor-Fault-Paper-v1": set()}


@cache
def runs(env_id: str) -> tuple[list, np.ndarray, np.ndarray]:
    """(scenarios, faulty observations, fault-free observations) of every checked episode:
    observations ``(n_scenarios, steps, obs_dim)``."""
    env = gym.make(env_id).unwrapped
    steps = fdi_gym.spec_of(env_id).episode_steps
    named = [s for name, s in sorted(env.catalogue.scenarios.items()) if s.fault_class]
    seeds = [NAMED_SEED + i for i in range(len(named))]
    scenarios = list(named)
    plan = plan_split(env_id, env.catalogue, "dev")
    for c in range(1, env.catalogue.n_classes + 1):
        drawn = [e for e in plan.episodes if e.scenario.fault_class == c][:DRAWN_PER_CLASS]
        scenarios += [e.scenario for e in drawn]
        seeds += [e.seed for e in drawn]
    nominal = env.catalogue.scenario("nominal")

    def observe(scenario_list: list) -> np.ndarray:
        vector = gym.make_vec(env_id, len(seeds), vectorization_mode="vector_entry_point")
        observation, _ = vector.reset(seed=seeds, options={"scenario": scenario_list})
        out = np.empty((len(seeds), steps, observation.shape[1]), dtype=np.float32)
        silent = np.zeros(len(seeds), dtype=np.int64)
        for k in range(steps):
            out[:, k] = observation
            if k < steps - 1:
                observation = vector.step(silent)[0]
        vector.close()
        return out

    return scenarios, observe(scenarios), observe([nominal] * len(seeds))


def _cases() -> list:
    cases = []
    for env_id in fdi_gym.SPECS:
        catalogue = gym.make(env_id).unwrapped.catalogue
        for fault in catalogue.classes:
            cases.append(pytest.param(env_id, fault.id, fault.name, id=f"{env_id}-{fault.name}"))
    return cases


def _unobservable(env_id: str, fault_class: int) -> list[str]:
    scenarios, faulty, fault_free = runs(env_id)
    rows = [i for i, s in enumerate(scenarios) if s.fault_class == fault_class]
    assert len(rows) >= DRAWN_PER_CLASS
    unobservable = []
    for row in rows:
        onset = scenarios[row].onset_step
        # The same seed, the same stream until the fault acts.
        np.testing.assert_array_equal(
            faulty[row, :onset], fault_free[row, :onset], err_msg=scenarios[row].name
        )
        if np.array_equal(faulty[row, onset:], fault_free[row, onset:]):
            unobservable.append(scenarios[row].name)
    return unobservable


@pytest.mark.slow
@pytest.mark.parametrize("env_id", sorted(PAPER_UNOBSERVABLE))
def test_the_paper_variants_unobservable_classes_are_the_documented_ones(env_id: str) -> None:
    catalogue = gym.make(env_id).unwrapped.catalogue
    never = {fault.name for fault in catalogue.classes if _unobservable(env_id, fault.id)}
    assert never == PAPER_UNOBSERVABLE[env_id]


@pytest.mark.parametrize(("env_id", "fault_class", "fault_name"), _cases())
def test_every_fault_class_shows_in_the_observations(
    env_id: str, fault_class: int, fault_name: str
) -> None:
    unobservable = _unobservable(env_id, fault_class)
    assert not unobservable, (
        f"{fault_name}: observations identical to the fault-free run "
        f"after the onset in {unobservable}"
    )
