"""How many test episodes the official split needs: the standard error of the ranking score of
every recorded reference run, measured, and extrapolated to other split sizes.

    python scripts/measure_split_size.py --store STORE.sqlite

For every env, the latest official run of each row name on the largest split in the store
(the public test split after ``python -m leaderboard references --public-test``):

* ``SE bootstrap``: the standard deviation of the isolation score over the board's own
  stratified bootstrap (``BOOTSTRAP_RESAMPLES``);
* ``SE at N``: the stratified standard error for a split of ``N`` episodes with the same
  within-class spreads, ``sqrt(sum_c s_c^2 / (n^2 m_c) + s_0^2 / m_0)`` (``n`` fault classes,
  ``m_c = N / (n + 1)`` episodes per class, ``s_c`` the spread of the class's per-episode
  terms, fault-free ones weighted 1);
* ``interval drift``: the largest change of the interval's ends between 5 bootstrap seeds,
  with 2000 and with ``BOOTSTRAP_RESAMPLES`` resamples.

Prints Markdown. The choice of the official size is written down in leaderboard/README.md.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from fdi_gym.metrics import RANKING_METRIC
from fdi_gym.metrics.uncertainty import BOOTSTRAP_RESAMPLES, estimate, stratified_resamples
from leaderboard.store import Store

SIZES = (128, 256, 384, 512, 768, 1024)


def stratified_se(values: np.ndarray, fault_class: np.ndarray, n_episodes: int) -> float:
    classes = np.unique(fault_class)
    n_faulty = int(np.count_nonzero(classes >= 1))
    per_class = n_episodes / classes.size
    variance = 0.0
    for c in classes:
        spread = float(np.var(values[fault_class == c]))  # what the bootstrap resamples
        weight = 1.0 if c == 0 else 1.0 / n_faulty
        variance += weight**2 * spread / per_class
    return variance**0.5


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--store", type=Path, required=True)
    args = parser.parse_args(argv)
    latest: dict[tuple[str, str], dict] = {}
    for run in Store(args.store).runs():
        if run["status"] == "ok" and run["official"]:
            key = (run["env_id"], run["name"])
            if key not in latest or run["n_episodes"] >= latest[key]["n_episodes"]:
                latest[key] = run
    header = (
        ["env", "detector", "episodes", "score", "SE bootstrap"]
        + [f"SE at {n}" for n in SIZES]
        + [f"interval drift, {b} resamples" for b in (2000, BOOTSTRAP_RESAMPLES)]
    )
    print("| " + " | ".join(header) + " |")
    print("|" + "|".join("---" for _ in header) + "|")
    for (env_id, name), run in sorted(latest.items()):
        fault_class = np.array([r["fault_class"] for r in run["episodes"]])
        values = np.array([r[RANKING_METRIC.record_key] for r in run["episodes"]], float)
        drifts = []
        for resamples in (2000, BOOTSTRAP_RESAMPLES):
            estimates = [
                estimate(
                    RANKING_METRIC,
                    values,
                    fault_class,
                    stratified_resamples(fault_class, resamples, seed),
                )
                for seed in range(5)
            ]
            drifts.append(
                max(
                    max(e.low for e in estimates) - min(e.low for e in estimates),
                    max(e.high for e in estimates) - min(e.high for e in estimates),
                )
            )
        cells = [
            env_id,
            name,
            str(run["n_episodes"]),
            f"{estimates[0].value:.3f}",
            f"{estimates[0].standard_error:.4f}",
        ]
        cells += [f"{stratified_se(values, fault_class, n):.4f}" for n in SIZES]
        cells += [f"{drift:.4f}" for drift in drifts]
        print("| " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
