"""Look-alike fault classes: the pairs the privileged oracle confuses (issue 26, item 6).

    python -m baselines.reference.oracle.confusion [--env ENV_ID ...] [--per-class N]
        [--json docs/confusable_pairs.json] [--markdown docs/confusable_pairs.md]

Some fault classes look alike in the observations for a while after their onset: on the two
tanks a pump stuck on and an inlet valve stuck closed both change tank 1's balance; on the three
tanks a leak and the degradation of the pump that fills the same tank both take water from it.
A detector can then trade one class of a pair for the other (name every episode of the pair
"pump stuck on"): it gains on one class and loses on the other, and a per-class win against
the ceiling says nothing about the detector. The board shows each pair's summed class terms
beside the per-class ones (``leaderboard/board.py``), so that a reader compares pair sums.

The pairs are measured, not asserted. Per class ``a`` this study runs the oracle (the
board's ceiling: the exact plant model with each episode's true parameters, its calibrated
threshold) on ``N`` episodes of ``a`` drawn like the official splits' on seeds of their own
(``"fdi-gym/confusion/<env_id>/<i>"`` under the public key: disjoint from dev, test,
calibration and the window study), and counts, over the alarmed steps of the class's
detection window after the onset, the share ``C[a, b]`` that names class ``b``. Two classes
are a look-alike pair when ``C[a, b]`` or ``C[b, a]`` is at least :data:`CONFUSED_SHARE`.
The spec's ``confusable_pairs`` (``fdi_gym/specs/``) hold what the JSON chose;
``tests/test_confusable_pairs.py`` checks it. The test split is never used.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from baselines.reference.oracle import SETTINGS
from baselines.reference.oracle.windows import per_class_run, publish
from fdi_gym.benchmark.splits import DEV_KEY, _seed

#: The share of a class's alarmed window steps naming the other class that makes two classes
#: a look-alike pair.
CONFUSED_SHARE = 0.2
#: Episodes per class (the default of ``--per-class``).
PER_CLASS = 12


def study_seeds(env_id: str, count: int) -> list[int]:
    """Seeds of the confusion study's episodes ``0 .. count - 1`` of ``env_id``."""
    return [_seed(DEV_KEY, f"fdi-gym/confusion/{env_id}/{i}") for i in range(count)]


def confusion_shares(
    actions: np.ndarray,
    classes: np.ndarray,
    onset: np.ndarray,
    windows: tuple[int, ...],
    n_classes: int,
) -> np.ndarray:
    """``C (n_classes + 1, n_classes + 1)``: row ``a``, the share of the alarmed steps in the
    detection windows (``windows[a]`` steps from the onset) of class-``a`` episodes whose
    decision names class ``b`` (pooled over the episodes; a row without alarmed steps is 0).

    Args:
        actions: ``(episodes, steps)`` decisions (0 = no alarm, ``c`` = alarm of class ``c``).
        classes: ``(episodes,)`` true class of each episode (>= 1).
        onset: ``(episodes,)`` onset step of each episode.
        windows: the class windows in steps, indexed by class id (the env's
            ``class_window_steps``).
        n_classes: the number of fault classes.
    """
    counts = np.zeros((n_classes + 1, n_classes + 1), dtype=np.int64)
    for row, (c, k0) in enumerate(zip(classes, onset, strict=True)):
        named = actions[row, int(k0) : int(k0) + windows[int(c)]]
        counts[int(c)] += np.bincount(named[named > 0], minlength=n_classes + 1)
    totals = counts.sum(axis=1, keepdims=True)
    return np.divide(counts, totals, out=np.zeros(counts.shape), where=totals > 0)


def pairs_of(shares: np.ndarray, names: tuple[str, ...]) -> list[tuple[str, str]]:
    """The look-alike pairs (class names, in class order) of a confusion matrix."""
    n = shares.shape[0]
    return [
        (names[a], names[b])
        for a in range(1, n)
        for b in range(a + 1, n)
        if max(shares[a, b], shares[b, a]) >= CONFUSED_SHARE
    ]


def study(env_id: str, per_class: int) -> dict[str, Any]:
    """The measurement of one env (see the module docstring), as a JSON-ready dict."""
    env = gym.make(env_id).unwrapped
    catalogue = env.catalogue
    started = time.perf_counter()
    n = catalogue.n_classes
    actions, classes, onset = per_class_run(env_id, study_seeds(env_id, n * per_class), per_class)
    shares = confusion_shares(actions, classes, onset, tuple(env.class_window_steps), n)
    names = tuple(catalogue.class_names)
    rows = [
        {
            "class_id": a,
            "class": names[a],
            "named": {
                names[b]: round(float(shares[a, b]), 4) for b in range(1, n + 1) if shares[a, b] > 0
            },
        }
        for a in range(1, n + 1)
    ]
    return {
        "env_id": env_id,
        "episodes_per_class": per_class,
        "confused_share": CONFUSED_SHARE,
        "oracle_threshold": SETTINGS[env_id][1],
        "classes": rows,
        "pairs": [list(p) for p in pairs_of(shares, names)],
        "wall_s": round(time.perf_counter() - started, 1),
    }


def pairs_from(result: dict[str, Any]) -> list[tuple[str, str]]:
    """The pairs a study's JSON chooses (a function of its shares)."""
    names = ("nominal", *(row["class"] for row in result["classes"]))
    index = {name: i for i, name in enumerate(names)}
    shares = np.zeros((len(names), len(names)))
    for row in result["classes"]:
        for other, share in row["named"].items():
            shares[row["class_id"], index[other]] = share
    return pairs_of(shares, names)


def markdown(results: list[dict[str, Any]]) -> str:
    """The published table (``docs/confusable_pairs.md``)."""
    lines = [
        "# Look-alike fault classes",
        "",
        "Generated by `python -m baselines.reference.oracle.confusion` (do not edit): per "
        "fault class, which classes the privileged oracle names on the alarmed steps of "
        f"the class's detection window, on {results[0]['episodes_per_class']} episodes per "
        "class drawn like the official splits on seeds of their own. Two classes are a "
        f"look-alike pair when either names the other on at least {CONFUSED_SHARE:.0%} of "
        "those steps; the board shows each pair's summed class terms, so that a win on "
        "one class of a pair is read together with the other. See the module docstring.",
        "",
    ]
    for result in results:
        lines += [
            f"## {result['env_id']} ({result['wall_s']:.0f} s)",
            "",
            "Pairs: " + (", ".join(f"{a} + {b}" for a, b in result["pairs"]) or "none"),
            "",
            "| class | named on its alarmed window steps (share) |",
            "|---|---|",
        ]
        for row in result["classes"]:
            named = sorted(row["named"].items(), key=lambda kv: -kv[1])
            cells = ", ".join(f"{name} {share:.2f}" for name, share in named) or "no alarm"
            lines.append(f"| {row['class_id']} {row['class']} | {cells} |")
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
        help="write the results as JSON here (e.g. docs/confusable_pairs.json)",
    )
    parser.add_argument(
        "--markdown",
        type=Path,
        default=None,
        help="write the table here (e.g. docs/confusable_pairs.md)",
    )
    args = parser.parse_args(argv)
    if args.per_class < 1:
        parser.error(f"--per-class must be >= 1, got {args.per_class}")
    results = []
    for env_id in args.env or list(SETTINGS):
        result = study(env_id, args.per_class)
        results.append(result)
        print(
            f"{env_id}: confusable_pairs = {pairs_from(result)} ({result['wall_s']:.0f} s)",
            flush=True,
        )
    publish(results, markdown(results), args.json, args.markdown)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
