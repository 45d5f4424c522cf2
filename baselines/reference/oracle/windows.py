"""Per-class detection windows: the shortest window in which the privileged oracle earns half
of the isolation credit (issue 22, item 4).

    python -m baselines.reference.oracle.windows [--env ENV_ID ...] [--per-class N]
        [--json docs/class_windows.json] [--markdown docs/class_windows.md]

Some faults carry too little information in the env's detection window ``W``: a slow drift
that stays below the noise for ``W`` steps cannot be isolated in time by any detector, and its
class then only adds noise to the score. Per class this study runs the oracle (the board's
ceiling: the exact plant model with each episode's true parameters, its calibrated threshold)
on ``N`` episodes of the class, drawn like the official splits' but on seeds of their own
(``"fdi-gym/windows/<env_id>/<i>"`` under the public key: disjoint from dev, test and
calibration), and scores its isolation credit ``I`` for every window of a ladder ``W, 2W,
...`` up to the longest window that fits the zone after the last onset. A class keeps ``W``
when the oracle earns ``mean I >= 0.5`` with it; else it gets the shortest window of the
ladder that reaches 0.5; where none does, the class is marked *unearnable* with the credit
measured: with the longest window when that raises its credit by at least
:data:`SLOW_GAIN` over ``W`` (a slow fault: the information accumulates, the window lets it),
else with ``W`` (the class is confused with another, which no window cures). The oracle's
decisions do not depend on the window (it alarms once
its statistic crosses its threshold, whatever the score), so one run per class serves every
window.

The chosen windows are the spec's ``class_windows`` (``fdi_gym/specs/``); the JSON and the
Markdown table are published in ``docs/`` and ``tests/test_class_windows.py`` checks that the
specs hold what the JSON chose. The test split is never used.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils.seeding import np_random

from baselines.reference.oracle import SETTINGS, oracle
from fdi_gym.benchmark.privileged import episode_parameters
from fdi_gym.benchmark.splits import DEV_KEY, _seed, draw_scenario
from fdi_gym.faults.catalogue import Scenario
from fdi_gym.metrics.score import episode_terms
from fdi_gym.simulation import BatchSimulation

#: The oracle's mean isolation credit a class's window must reach.
EARNABLE_CREDIT = 0.5
#: The gain of the oracle's credit from ``W`` to the longest window that makes an unearnable
#: class a slow one (it gets the longest window; otherwise it keeps ``W``).
SLOW_GAIN = 0.1
#: Episodes per class (the default of ``--per-class``).
PER_CLASS = 24
REPO_ROOT = Path(__file__).resolve().parents[3]


def study_seeds(env_id: str, count: int) -> list[int]:
    """Seeds of the window study's episodes ``0 .. count - 1`` of ``env_id``."""
    return [_seed(DEV_KEY, f"fdi-gym/windows/{env_id}/{i}") for i in range(count)]


def oracle_actions(env_id: str, seeds: list[int], scenarios: list[Scenario]) -> np.ndarray:
    """``(n, steps)`` decisions of the oracle with its calibrated threshold on these episodes,
    run as the evaluator runs a privileged reference (one batch)."""
    env = gym.make(env_id).unwrapped
    sim = BatchSimulation(env.plant_spec, len(seeds), env.plant, env.catalogue)
    sim.reset_rows(np.arange(len(seeds)), [np_random(seed)[0] for seed in seeds], scenarios)
    detector = oracle(
        env_id=env_id,
        observation_space=env.observation_space,
        action_space=env.action_space,
        plant_parameters=episode_parameters(env.plant, sim.parameters),
    )
    actions = np.zeros((len(seeds), env.episode_steps), dtype=np.int64)
    for step in range(env.episode_steps):
        actions[:, step] = detector.predict(
            sim.tick().astype(np.float32), episode_start=np.full(len(seeds), step == 0)
        )[0]
    return actions


def per_class_run(
    env_id: str, seeds: list[int], per_class: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(actions (n, steps), classes (n,), onset (n,))`` of the oracle on ``per_class``
    episodes of every fault class, class by class, drawn like the official splits' on
    ``seeds`` (one per episode: the study's own)."""
    catalogue = gym.make(env_id).unwrapped.catalogue
    classes = np.repeat(np.arange(1, catalogue.n_classes + 1), per_class)
    scenarios = [
        draw_scenario(catalogue, seed, int(c)) for seed, c in zip(seeds, classes, strict=True)
    ]
    onset = np.array([s.onset_step for s in scenarios])
    return oracle_actions(env_id, seeds, scenarios), classes, onset


def publish(
    results: list[dict[str, Any]], text: str, json_path: Path | None, markdown_path: Path | None
) -> None:
    """Write a study's results as JSON and its table as Markdown where asked; print the table
    when no Markdown file is asked for."""
    if json_path:
        json_path.write_text(json.dumps(results, indent=1) + "\n")
    if markdown_path:
        markdown_path.write_text(text)
    else:
        print(text)


def ladder(env_id: str) -> list[int]:
    """The candidate windows: multiples of the env's ``W`` up to the longest that fits the
    zone after the last onset (that one included)."""
    env = gym.make(env_id).unwrapped
    base = env.plant_spec.detection_window_steps
    longest = env.benchmark_zone.t_hor - env.catalogue.onset_range[1] + 1
    return sorted({*range(base, longest + 1, base), longest})


def study(env_id: str, per_class: int) -> dict[str, Any]:
    """The measurement of one env (see the module docstring), as a JSON-ready dict."""
    env = gym.make(env_id).unwrapped
    catalogue, zone = env.catalogue, env.benchmark_zone
    started = time.perf_counter()
    n = catalogue.n_classes
    actions, classes, onset = per_class_run(env_id, study_seeds(env_id, n * per_class), per_class)
    windows = ladder(env_id)
    credit = np.array(
        [episode_terms(actions, classes, onset, zone, w)["isolation_credit"] for w in windows]
    )  # (windows, episodes)
    rows = []
    for c in range(1, n + 1):
        mean = credit[:, classes == c].mean(axis=1)
        row = {
            "class_id": c,
            "class": catalogue.class_names[c],
            "credit": {str(w): round(float(v), 4) for w, v in zip(windows, mean, strict=True)},
        }
        rows.append(row | choose(row["credit"]))
    return {
        "env_id": env_id,
        "detection_window_steps": windows[0],
        "ladder": windows,
        "episodes_per_class": per_class,
        "earnable_credit": EARNABLE_CREDIT,
        "oracle_threshold": SETTINGS[env_id][1],
        "classes": rows,
        "wall_s": round(time.perf_counter() - started, 1),
    }


def choose(credit: dict[str, float]) -> dict[str, Any]:
    """``{"window_steps", "earnable"}`` of a class from the oracle's mean credit per candidate
    window (``{str(steps): credit}``, shortest first; see the module docstring)."""
    windows = [int(w) for w in credit]
    reached = [w for w in windows if credit[str(w)] >= EARNABLE_CREDIT]
    if reached:
        return {"window_steps": reached[0], "earnable": True}
    slow = credit[str(windows[-1])] - credit[str(windows[0])] >= SLOW_GAIN
    return {"window_steps": windows[-1] if slow else windows[0], "earnable": False}


def class_windows(result: dict[str, Any]) -> dict[str, int]:
    """The spec's ``class_windows`` from a study: the classes whose window is longer than
    ``W``."""
    base = result["detection_window_steps"]
    return {
        row["class"]: row["window_steps"] for row in result["classes"] if row["window_steps"] > base
    }


def markdown(results: list[dict[str, Any]]) -> str:
    """The published table (``docs/class_windows.md``)."""
    lines = [
        "# Detection windows per fault class",
        "",
        "Generated by `python -m baselines.reference.oracle.windows` (do not edit): the "
        "privileged oracle's mean isolation credit per class for each candidate window, "
        f"on {results[0]['episodes_per_class']} episodes per class drawn like the "
        "official splits on seeds of their own. A class keeps the env's window `W` when "
        f"the oracle earns at least {EARNABLE_CREDIT} in it, else it gets the shortest "
        "candidate that reaches it; where none does, the longest, and the class is "
        "marked unearnable (its credit is still scored: a detector may beat the oracle "
        "on it). See `fdi_gym.metrics.score` for the windows' role in the score.",
        "",
    ]
    for result in results:
        ladder_ = result["ladder"]
        lines += [
            f"## {result['env_id']} (W = {result['detection_window_steps']} steps; "
            f"{result['wall_s']:.0f} s)",
            "",
            "| class | "
            + " | ".join(f"credit, {w} steps" for w in ladder_)
            + " | window (steps) | earnable |",
            "|---|" + "---|" * len(ladder_) + "---|---|",
        ]
        for row in result["classes"]:
            cells = [f"{row['credit'][str(w)]:.3f}" for w in ladder_]
            lines.append(
                f"| {row['class_id']} {row['class']} | "
                + " | ".join(cells)
                + f" | {row['window_steps']} | "
                + ("yes" if row["earnable"] else "**no**")
                + " |"
            )
        lines.append("")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--env",
        nargs="+",
        action="extend",
        default=None,
        choices=list(SETTINGS),
        help="envs to study (default: all)",
    )
    parser.add_argument(
        "--per-class", type=int, default=PER_CLASS, help=f"episodes per class (default {PER_CLASS})"
    )
    parser.add_argument(
        "--json",
        type=Path,
        default=None,
        help="write the results as JSON here (e.g. docs/class_windows.json)",
    )
    parser.add_argument(
        "--markdown",
        type=Path,
        default=None,
        help="write the table here (e.g. docs/class_windows.md)",
    )
    parser.add_argument(
        "--from-json",
        type=Path,
        default=None,
        help="choose the windows again from the credits of an earlier run's "
        "JSON instead of running the oracle (the choice is a function of "
        "them)",
    )
    args = parser.parse_args(argv)
    results = []
    if args.from_json:
        earlier = json.loads(args.from_json.read_text())
        for result in earlier:
            result["classes"] = [row | choose(row["credit"]) for row in result["classes"]]
    for env_id in args.env or list(SETTINGS):
        if args.from_json:
            result = next(r for r in earlier if r["env_id"] == env_id)
        else:
            result = study(env_id, args.per_class)
        results.append(result)
        print(
            f"{env_id}: class_windows = {class_windows(result)} ({result['wall_s']:.0f} s)",
            flush=True,
        )
    publish(results, markdown(results), args.json, args.markdown)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
