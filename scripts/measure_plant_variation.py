"""Measure what the plants' variation modes do (the figures of docs/two_tanks.md and
docs/dc_motor.md come from this script; nothing there is typed by hand).

    python scripts/measure_plant_variation.py [--episodes 64] [--json out.json]

Two tanks, per mode, fault-free episodes of the env (seeds 0..n-1): the share of time each
*true* level spends inside its Table 1 band and its extremes; the start-up mode (the controlled
commands still as at step 0: the all-closed start of the paper mode) -- the median step at which
it ends and the share of episodes still in it at the 300 s and 600 s onsets; the share of steps
with V1 commanded closed. DC motor, paper mode, one episode per paper fault at seed 0: the mean
control signal C_m and motor current over steps 4000-4999 relative to the fault-free run (the
consequence of the current drive the issue names: torque faults move C_m by 1/g - 1).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from fdi_gym.plants.dc_motor import RPM_PER_RAD_S
from fdi_gym.simulation import BatchSimulation
from fdi_gym.specs import dc_motor, two_tanks


def run(
    spec,
    variation: str,
    seeds: list[int],
    scenarios: list[str],
    steps: int,
    options: dict | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(observations (B, steps, n_obs), state (B, steps, n_state)) of one batch."""
    plant = spec.make_plant(variation=variation)
    sim = BatchSimulation(spec, len(seeds), plant)
    sim.reset_rows(
        range(len(seeds)),
        [np.random.default_rng(s) for s in seeds],
        [sim.catalogue.scenario(name) for name in scenarios],
        options,
    )
    observations = np.empty((len(seeds), steps, len(plant.observation_names)))
    states = np.empty((len(seeds), steps, len(plant.state_names)))
    for k in range(steps):
        states[:, k] = sim.state.T
        observations[:, k] = sim.tick()
    return observations, states


def two_tanks_figures(n_episodes: int) -> dict:
    spec = two_tanks.SPEC
    p = spec.make_plant().parameters
    out = {}
    for variation in ("paper", "realistic"):
        observations, states = run(
            spec, variation, list(range(n_episodes)), ["nominal"] * n_episodes, spec.episode_steps
        )
        h1, h2 = states[..., 0], states[..., 1]
        commands = observations[:, :, [2, 4, 6, 7]]  # P1, V1, V3, V4 as commanded
        changed = np.any(commands != commands[:, :1], axis=2)
        exit_step = np.where(changed.any(axis=1), changed.argmax(axis=1), spec.episode_steps)
        (m1, big_m1), (m2, big_m2) = p.band_tank1_m, p.band_tank2_m
        h1_out = 1.0 - np.mean((h1 >= m1) & (h1 <= big_m1), axis=1)  # per episode
        out[variation] = {
            "h1_in_band_share": float(np.mean((h1 >= m1) & (h1 <= big_m1))),
            # The env's class docstring quotes these (tests/test_two_tanks_band_claim.py).
            "h1_out_of_band_share": float(h1_out.mean()),
            "h1_out_of_band_share_episode_min": float(h1_out.min()),
            "h1_out_of_band_share_episode_max": float(h1_out.max()),
            "h2_in_band_share": float(np.mean((h2 >= m2) & (h2 <= big_m2))),
            "h1_min_m": float(h1.min()),
            "h1_max_m": float(h1.max()),
            "h2_min_m": float(h2.min()),
            "h2_max_m": float(h2.max()),
            "startup_exit_median_step": float(np.median(exit_step)),
            "startup_share_at_300": float(np.mean(exit_step > 300)),
            "startup_share_at_600": float(np.mean(exit_step > 600)),
            "v1_closed_share": float(np.mean(observations[:, :, 4] == 0.0)),
        }
    return out


def dc_motor_figures() -> dict:
    spec = dc_motor.SPEC
    names = ["nominal", *spec.paper_scenarios]
    observations, states = run(spec, "paper", [0] * len(names), names, spec.episode_steps)
    late = slice(4000, 5000)
    control = observations[:, late, 4].mean(axis=1)
    current = observations[:, late, 0].mean(axis=1)
    speed = states[:, late, 1].mean(axis=1) * RPM_PER_RAD_S
    return {
        name: {
            "control_signal_change": float(control[i] / control[0] - 1.0),
            "motor_current_change": float(current[i] / current[0] - 1.0),
            "true_speed_rpm": float(speed[i]),
        }
        for i, name in enumerate(names)
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--episodes",
        type=int,
        default=64,
        help="fault-free two-tank episodes per mode (default: %(default)s)",
    )
    parser.add_argument("--json", type=Path, help="also write the figures to this JSON file")
    args = parser.parse_args()
    figures = {"two_tanks": two_tanks_figures(args.episodes), "dc_motor": dc_motor_figures()}
    text = json.dumps(figures, indent=1)
    print(text)
    if args.json:
        args.json.write_text(text + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
