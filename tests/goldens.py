"""Observation goldens: SHA-256 of whole 5000-step observation streams, recomputed and compared.

Every change to the dynamics shows in review as a changed fixture. The fixture
``tests/fixtures/observation_sha256.json`` is recorded by this module (``python
tests/goldens.py --write``) and checked by ``tests/test_goldens.py``, for every registered id --
the ranked envs (realistic variation) and their paper-faithful variants:

* every episode of each id's dev split as it was at recording (the (seed, scenario) pairs are
  frozen in the fixture: the split schedule may change, these episodes do not);
* every named scenario at one fixed seed;
* a few reset options (the DC motor's open loop, the tanks' initial levels) and ``history=3``.

The fixture also keeps, under ``v0_two_tanks``, the streams ``TwoTanks-Fault-v0`` produced
before v1 (recorded at commit 3fbe026): the paper variant of the two tanks must still produce
them bit for bit (v0's plant is the paper mode).

Each stream is the env's float32 observations of steps 0..4999 (reset, then 4999 steps of
action 0), hashed as C-ordered little-endian bytes. Re-record only for an intended change of the
physics, and say so in the commit.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import fdi_gym
from fdi_gym.faults.catalogue import Scenario

FIXTURE = Path(__file__).resolve().parent / "fixtures" / "observation_sha256.json"
#: Steps per stream (the official episode length of both envs).
N_STEPS = 5000
#: Seed of the named-scenario and option streams.
NAMED_SEED = 2024


def digest(observations: np.ndarray) -> str:
    """SHA-256 of a float32 observation array, C order, little endian."""
    array = np.ascontiguousarray(observations, dtype="<f4")
    return hashlib.sha256(array.tobytes()).hexdigest()


def scenario_of(record: dict[str, Any]) -> Scenario:
    return Scenario(
        record["name"],
        int(record["fault_class"]),
        int(record["onset_step"]),
        float(record["magnitude"]),
    )


def scenario_record(scenario: Scenario) -> dict[str, Any]:
    return {
        "name": scenario.name,
        "fault_class": int(scenario.fault_class),
        "onset_step": int(scenario.onset_step),
        "magnitude": float(scenario.magnitude),
    }


def single_env_stream(
    env_id: str, seed: int, options: dict[str, Any], history: int = 1
) -> np.ndarray:
    """Observations 0..N_STEPS-1 of ``gym.make(env_id)`` reset with ``seed`` and ``options``."""
    env = gym.make(env_id, history=history)
    observation, _ = env.reset(seed=seed, options=options)
    out = np.empty((N_STEPS, observation.shape[0]), dtype=np.float32)
    out[0] = observation
    for k in range(1, N_STEPS):
        out[k] = env.step(0)[0]
    env.close()
    return out


def vector_env_streams(
    env_id: str,
    seeds: list[int],
    scenarios: list[Any],
    options: dict[str, Any] | None = None,
    history: int = 1,
) -> np.ndarray:
    """Observations ``(n, N_STEPS, obs)`` of the native vector env, sub-env ``i`` reset with
    ``seeds[i]`` and ``scenarios[i]`` (one batch)."""
    env = gym.make_vec(env_id, len(seeds), vectorization_mode="vector_entry_point", history=history)
    observation, _ = env.reset(seed=seeds, options={**(options or {}), "scenario": scenarios})
    out = np.empty((len(seeds), N_STEPS, observation.shape[1]), dtype=np.float32)
    out[:, 0] = observation
    actions = np.zeros(len(seeds), dtype=np.int64)
    for k in range(1, N_STEPS):
        out[:, k] = env.step(actions)[0]
    env.close()
    return out


def option_cases(env_id: str) -> dict[str, dict[str, Any]]:
    """Named reset-option streams (beyond the scenario) of each env, at NAMED_SEED."""
    plant = fdi_gym.spec_of(env_id).name
    if plant == "dc_motor":
        return {
            "open_loop_nominal": {"scenario": "nominal", "mode": "open_loop"},
            "open_loop_f22": {"scenario": "f22", "mode": "open_loop"},
        }
    if plant == "three_tanks":
        return {"initial_level_low": {"scenario": "nominal", "initial_level_m": (0.2, 0.1, 0.15)}}
    return {
        "initial_level_0_0": {"scenario": "nominal", "initial_level_m": (0.0, 0.0)},
        "initial_level_1_1": {"scenario": "nominal", "initial_level_m": (1.0, 1.0)},
    }


#: Scenario of the ``history=3`` stream of each plant.
HISTORY_CASE = {
    "two_tanks": "level1_frozen_t1000",
    "dc_motor": "f13",
    "three_tanks": "tank1_leak_0.1Sn_t2000",
}
#: Every registered id: the ranked envs and their paper-faithful variants.
ENV_IDS = (*fdi_gym.SPECS, *fdi_gym.PAPER_SPECS)


def history_case(env_id: str) -> str:
    return HISTORY_CASE[fdi_gym.spec_of(env_id).name]


def dev_episodes(env_id: str, fixture: dict[str, Any] | None) -> list[tuple[int, int, Scenario]]:
    """The frozen dev episodes of ``env_id`` if the fixture has them; else (a new id, or a
    re-recording from scratch) the official dev split of this checkout."""
    if fixture is not None and env_id in fixture.get("envs", {}):
        return [
            (e["index"], e["seed"], scenario_of(e["scenario"]))
            for e in fixture["envs"][env_id]["dev_split"]
        ]
    from fdi_gym.benchmark.splits import plan_split

    env = gym.make(env_id).unwrapped
    plan = plan_split(env_id, env.catalogue, "dev")
    return [(e.index, e.seed, e.scenario) for e in plan.episodes]


def record(previous: dict[str, Any] | None, fresh: bool) -> dict[str, Any]:
    """Compute the whole fixture on the code of this checkout (the dev episodes frozen in
    ``previous`` unless ``fresh``; ``v0_two_tanks`` carried over)."""
    commit = subprocess.run(
        ["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=FIXTURE.parent, check=True
    ).stdout.strip()
    fixture: dict[str, Any] = {
        "recorded_at_commit": commit,
        "n_steps": N_STEPS,
        "named_seed": NAMED_SEED,
        "envs": {},
    }
    if previous is not None and "v0_two_tanks" in previous:
        fixture["v0_two_tanks"] = previous["v0_two_tanks"]
    for env_id in ENV_IDS:
        env = gym.make(env_id).unwrapped
        dev = []
        for index, seed, scenario in dev_episodes(env_id, None if fresh else previous):
            stream = single_env_stream(env_id, seed, {"scenario": scenario})
            dev.append(
                {
                    "index": index,
                    "seed": seed,
                    "scenario": scenario_record(scenario),
                    "sha256": digest(stream),
                }
            )
        named = {
            name: digest(single_env_stream(env_id, NAMED_SEED, {"scenario": name}))
            for name in env.catalogue.scenarios
        }
        options = {
            case: digest(single_env_stream(env_id, NAMED_SEED, opts))
            for case, opts in option_cases(env_id).items()
        }
        name = history_case(env_id)
        history = digest(single_env_stream(env_id, NAMED_SEED, {"scenario": name}, history=3))
        fixture["envs"][env_id] = {
            "dev_split": dev,
            "named": named,
            "options": options,
            "history3": {name: history},
        }
        print(f"{env_id}: {len(dev)} dev episodes, {len(named)} named scenarios", file=sys.stderr)
    return fixture


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--write", action="store_true", help=f"write {FIXTURE}")
    parser.add_argument(
        "--fresh",
        action="store_true",
        help="take each id's dev episodes from its current dev split",
    )
    args = parser.parse_args()
    previous = json.loads(FIXTURE.read_text(encoding="utf-8")) if FIXTURE.exists() else None
    fixture = record(previous, args.fresh)
    text = json.dumps(fixture, indent=1, sort_keys=True) + "\n"
    if args.write:
        FIXTURE.write_text(text, encoding="utf-8")
        print(f"wrote {FIXTURE}", file=sys.stderr)
    else:
        sys.stdout.write(text)


if __name__ == "__main__":
    main()
