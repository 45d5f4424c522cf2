"""Where a native vector env's step goes, stage by stage, at one batch size.

    python -m benchmarks.step_profile                      # every env, 1024 sub-envs
    python -m benchmarks.step_profile --env TwoTanks-Fault-v1 --num-envs 8192

For each env: the mean wall time per step of

* each stage of the compiled sample period (:func:`fdi_gym.simulation.simulate_step`), each
  compiled alone over the batch: the plant's ``measure``; the sensor faults; ``control``; the
  actuator faults; the parameter faults; ``advance`` (the integration); the transducer clip
  runs in the fused step only;
* the whole compiled step as the simulation calls it (the stages fused into one function),
  reading the exogenous blocks step by step as a run does;
* the exogenous refill (every row's next 500-step block in one compiled call), per step;
* ``BatchSimulation.tick`` (step, refill, the rest of the tick) and the vector env's ``step``
  (tick plus actions, rewards, infos, the float32 observation), per step.

The stages alone add up to more than the fused step (each stage is one pass over the batch,
and a call); what they show is each stage's share. The vector env runs ``no alarm`` actions
after 600 warm-up steps (every row past its reset, some past their fault onsets).
"""

from __future__ import annotations

import argparse
import importlib
import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np

import fdi_gym
from fdi_gym._jit import jit
from fdi_gym.faults import program as fault_stages
from fdi_gym.simulation import EXOGENOUS_BLOCK_STEPS, BatchSimulation

WARM_UP_STEPS = 600


def plant_stage_kernels(plant_module: object) -> dict[str, Callable[..., None]]:
    """The plant's three stages alone, compiled (they are inline functions: they need a
    compiled caller). The fault stages' own compiled wrappers are in
    :mod:`fdi_gym.faults.program`."""
    measure, control, advance = (plant_module.measure, plant_module.control, plant_module.advance)

    @jit
    def run_measure(observation, state, exogenous, position, step, parameters, constants):
        measure(observation, state, exogenous, position, step, parameters, constants)

    @jit
    def run_control(observation, state, exogenous, position, step, parameters, constants):
        control(observation, state, exogenous, position, step, parameters, constants)

    @jit
    def run_advance(state, applied, physical, constants):
        advance(state, applied, physical, constants)

    return {"measure": run_measure, "control": run_control, "advance": run_advance}


def mean_us(call: Callable[[], object], repeats: int) -> float:
    call()
    start = time.perf_counter()
    for _ in range(repeats):
        call()
    return (time.perf_counter() - start) / repeats * 1e6


def profile(env_id: str, num_envs: int, repeats: int) -> list[tuple[str, float]]:
    """``(part, microseconds per step)`` rows for ``env_id`` at ``num_envs`` sub-envs."""
    spec = fdi_gym.SPECS[env_id]
    env = gym.make_vec(env_id, num_envs, vectorization_mode="vector_entry_point")
    env.reset(seed=0)
    actions = np.zeros(num_envs, dtype=np.int64)
    for _ in range(WARM_UP_STEPS):
        env.step(actions)
    sim = next(v for v in vars(env.unwrapped).values() if isinstance(v, BatchSimulation))
    plant_module = importlib.import_module(type(sim.plant).__module__)
    kernels = plant_stage_kernels(plant_module)
    # Private copies: the stages below must not move the env's own episodes.
    state, parameters = sim.state.copy(), sim.parameters.copy()
    exogenous, program, constants = sim._exo, sim.faults.arrays, sim._constants
    n_sensors = sim._sensor_low.shape[0]
    step = sim.step_index.copy()
    position = np.minimum(sim._exo_position, EXOGENOUS_BLOCK_STEPS - 1).copy()
    observation = np.empty((num_envs, len(sim.plant.observation_names)))
    applied = np.empty((observation.shape[1] - n_sensors, num_envs))
    physical = np.empty_like(parameters)
    state_args = (observation, state, exogenous, position, step, parameters, constants)
    rows: list[tuple[str, float]] = [
        ("measure", mean_us(lambda: kernels["measure"](*state_args), repeats)),
        (
            "sensor faults",
            mean_us(lambda: fault_stages._sensors_kernel(observation, step, program), repeats),
        ),
        ("control", mean_us(lambda: kernels["control"](*state_args), repeats)),
        (
            "actuator faults",
            mean_us(
                lambda: fault_stages._actuators_kernel(observation, applied, step, program), repeats
            ),
        ),
        (
            "parameter faults",
            mean_us(
                lambda: fault_stages._parameters_kernel(parameters, physical, step, program),
                repeats,
            ),
        ),
    ]
    saved = state.copy()
    rows.append(
        (
            "advance (integrate)",
            mean_us(lambda: kernels["advance"](state, applied, physical, constants), repeats),
        )
    )
    state[:] = saved
    fused_position = position.copy()
    clock = [0]

    def fused() -> None:  # positions walk through the block as in a run, then wrap
        fused_position[:] = clock[0] % EXOGENOUS_BLOCK_STEPS
        clock[0] += 1
        spec.step(
            observation,
            state,
            exogenous,
            fused_position,
            step.copy(),
            parameters,
            program,
            sim._sensor_low,
            sim._sensor_high,
            constants,
        )

    rows.append(("compiled step (all stages, fused)", mean_us(fused, repeats)))
    every_row = np.arange(num_envs)
    refill_repeats = max(1, repeats // EXOGENOUS_BLOCK_STEPS)
    rows.append(
        (
            "exogenous refill, per step",
            mean_us(lambda: sim._refill(every_row), refill_repeats) / EXOGENOUS_BLOCK_STEPS,
        )
    )
    rows.append(("BatchSimulation.tick", mean_us(sim.tick, repeats)))
    rows.append(("vector env step", mean_us(lambda: env.step(actions), repeats)))
    env.close()
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--env",
        action="append",
        choices=sorted(fdi_gym.SPECS),
        help="env id (repeatable; default: every registered env)",
    )
    parser.add_argument("--num-envs", type=int, default=1024)
    parser.add_argument("--repeats", type=int, default=2000)
    args = parser.parse_args(argv)
    if args.num_envs < 1 or args.repeats < 1:
        parser.error("--num-envs and --repeats must be >= 1")
    print(f"fdi-gym step profile: {args.num_envs} sub-envs, mean of {args.repeats} calls\n")
    for env_id in args.env or list(fdi_gym.SPECS):
        print(f"| {env_id} | us per step |\n|---|---|")
        for part, value in profile(env_id, args.num_envs, args.repeats):
            print(f"| {part} | {value:.1f} |")
        print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
