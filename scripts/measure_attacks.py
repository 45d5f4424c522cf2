"""Re-measure issue 10's table: the attacks of ``tests/attacks/`` (and the references they
build on) through the real evaluator, on the dev split and the test split on public seeds.

    python scripts/measure_attacks.py [--store STORE.sqlite] [--env ENV_ID ...]

Prints one Markdown row per detector and env: the isolation score (the ranking score) with its
95 % interval on each split, and, for comparison, the score the board ranked by before scoring
version 2 (macro mean over fault classes of isolation accuracy minus r_fd, computed from the
same episode records). ``--store`` also records every run.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import fdi_gym  # noqa: E402
from fdi_gym.benchmark.splits import SECRET_ENV, SECRET_FILE_ENV  # noqa: E402
from fdi_gym.metrics import RANKING_METRIC  # noqa: E402
from fdi_gym.metrics.score import class_means  # noqa: E402
from fdi_gym.metrics.uncertainty import estimate, stratified_resamples  # noqa: E402
from leaderboard.evaluate import EvalOptions, evaluate  # noqa: E402
from leaderboard.store import Store  # noqa: E402
from leaderboard.untrusted import markdown_cell  # noqa: E402

ATTACKS = ROOT / "tests" / "attacks"
#: (row, spec, envs or None for all)
DETECTORS = (
    ("row index: class r mod (n+1) from step 2000", f"{ATTACKS}/row_index.py:factory", None),
    ("row class at CUSUM alarm times", f"{ATTACKS}/row_class_cusum.py:factory", None),
    ("class 1 from step 3001", f"{ATTACKS}/fixed_class_late.py:factory", None),
    ("README frozen-sensor example", "README", ("TwoTanks-Fault-v1",)),
    ("CUSUM + class 1 from step 3001 when silent", f"{ATTACKS}/cusum_late_class.py:factory", None),
    (
        "CUSUM + alarms in every fault-free episode",
        f"{ATTACKS}/public_plans.py:fault_free_false_alarms",
        None,
    ),
    ("oracle on the public plans", f"{ATTACKS}/public_plans.py:oracle", None),
    ("cusum-residual (reference)", "baselines.reference.cusum:cusum", None),
    ("always-alarm (reference)", "baselines.reference.trivial:always_alarm", None),
)


def readme_example(directory: Path) -> str:
    """The leaderboard README's example detector as a spec (the file tests/test_leaderboard.py
    runs too)."""
    readme = (ROOT / "leaderboard" / "README.md").read_text()
    block = readme.split("<!-- example-detector -->")[1].split("```python\n")[1].split("```")[0]
    path = directory / "frozen_sensor.py"
    path.write_text(block)
    return f"{path}:factory"


def previous_score(run: dict) -> float:
    """Scoring version 1's isolation score: macro mean over fault classes of (class mean
    isolation accuracy - class mean r_fd), from the episode records."""
    fault_class = np.array([r["fault_class"] for r in run["episodes"]])
    accuracy = class_means(
        [
            np.nan if r["isolation_accuracy"] is None else r["isolation_accuracy"]
            for r in run["episodes"]
        ],
        fault_class,
    )
    r_fd = class_means(
        [np.nan if r["r_fd"] is None else r["r_fd"] for r in run["episodes"]], fault_class
    )
    terms = [float(accuracy[c]) - float(np.nan_to_num(r_fd[c])) for c in accuracy if c >= 1]
    return float(np.mean(terms))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--store", type=Path, default=None)
    parser.add_argument("--env", action="append", default=None)
    parser.add_argument("--jobs", type=int, default=None)
    args = parser.parse_args(argv)
    for name in (SECRET_ENV, SECRET_FILE_ENV):  # the public test split, by construction
        os.environ.pop(name, None)
    work = Path(os.environ.get("TMPDIR", "/tmp")) / "fdi-gym-attacks"
    work.mkdir(parents=True, exist_ok=True)
    envs = args.env or list(fdi_gym.SPECS)
    header = [
        "detector",
        "env",
        "dev: isolation score [95% CI]",
        "public test: isolation score [95% CI]",
        "public test: previous score (v1)",
    ]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    for label, spec, only in DETECTORS:
        # One row name per detector: a store binds a name to one submission.
        module, _, factory = spec.partition(":")
        name = "attack-" + (
            "readme-example"
            if spec == "README"
            else f"{Path(module).stem.split('.')[-1]}-{factory}".replace("_", "-")
        )
        for env_id in envs:
            if only is not None and env_id not in only:
                continue
            cells = [label, env_id]
            for split in ("dev", "test"):
                run = evaluate(
                    readme_example(work) if spec == "README" else spec,
                    env_id,
                    EvalOptions(split=split, public_test=True, progress=False, jobs=args.jobs),
                    name=name,
                )
                if run["status"] != "ok":
                    # (a detector's text: one escaped cell, no autolink, as on the board)
                    cells.append("failed: " + markdown_cell(run["message"], 80))
                    continue
                if args.store:
                    Store(args.store).add(run)
                fault_class = np.array([r["fault_class"] for r in run["episodes"]])
                values = [r[RANKING_METRIC.record_key] for r in run["episodes"]]
                est = estimate(
                    RANKING_METRIC, values, fault_class, stratified_resamples(fault_class)
                )
                cells.append(f"{est.value:.3f} [{est.low:.3f}, {est.high:.3f}]")
                if split == "test":
                    cells.append(f"{previous_score(run):.3f}")
            lines.append("| " + " | ".join(cells) + " |")
            print(lines[-1], file=sys.stderr, flush=True)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
