"""What a training run was: its command, arguments, seed and wall times (``training_run.json``).

A weight directory holds two kinds of files. The weights and the training log are a pure
function of the code, the data seeds and ``--seed`` (the retraining tests compare their bytes).
``training_run.json`` is what this run cost -- wall time, the measured seconds per optimiser
iteration, the machine's load -- which differs from run to run and is *not* part of the
bit-for-bit output. Reports quote their timing figures from it, and the leaderboard's board
provenance reads ``command``, ``args.seed`` and ``train_wall_s`` from it (the same keys as the
SB3 training logs).
"""

from __future__ import annotations

import json
import os
import platform
from pathlib import Path
from typing import Any

TRAINING_RUN_FILE = "training_run.json"


def write_training_run(
    out_dir: str | Path,
    command: str,
    args: dict[str, Any],
    train_wall_s: float,
    timings: dict[str, Any],
) -> Path:
    """Write ``training_run.json`` into ``out_dir``: ``command``, ``args`` (must hold
    ``seed``), ``train_wall_s`` and ``timings`` (any measured durations, seconds), with the
    machine's CPU count and 1-minute load average at the end of the run (timings on a shared
    machine are noisy). Returns the path."""
    if "seed" not in args:
        raise ValueError(f"args must hold the training seed, got keys {sorted(args)}")
    try:
        load = os.getloadavg()[0]
    except OSError:  # not every platform has a load average
        load = None
    record = {
        "command": command,
        "args": args,
        "train_wall_s": round(float(train_wall_s), 1),
        "timings": timings,
        "machine": {
            "cpu_count": os.cpu_count(),
            "load_average_1min": load,
            "python": platform.python_version(),
        },
    }
    path = Path(out_dir) / TRAINING_RUN_FILE
    path.write_text(json.dumps(record, indent=1) + "\n")
    return path


def read_training_run(weights_dir: str | Path) -> dict[str, Any]:
    """The ``training_run.json`` of a weight directory (a clear error if it is missing)."""
    path = Path(weights_dir) / TRAINING_RUN_FILE
    if not path.is_file():
        raise FileNotFoundError(
            f"{path} is missing: it is written by the training command next to the weights"
        )
    return json.loads(path.read_text())
