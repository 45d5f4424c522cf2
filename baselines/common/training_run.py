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
import shlex
import time
from collections.abc import Iterable
from dataclasses import fields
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


class Laps:
    """The wall time of a training run's steps, for ``timings``: each call ``laps(name)`` adds
    the seconds since the previous call (or since this object was made) to ``timings[name]``
    (a step that runs several times sums). ``digits``: round each sum to that many decimals
    (``None``: unrounded)."""

    def __init__(self, digits: int | None = None) -> None:
        self.timings: dict[str, Any] = {}
        self.digits = digits
        self.started = self._clock = time.perf_counter()

    def __call__(self, name: str) -> None:
        now = time.perf_counter()
        total = self.timings.get(name, 0.0) + now - self._clock
        self.timings[name] = total if self.digits is None else round(total, self.digits)
        self._clock = now

    def total(self) -> float:
        """Seconds since this object was made."""
        return time.perf_counter() - self.started


def changed_options(args: Any, skip: Iterable[str] = ()) -> list[str]:
    """``--name value`` of each field of the dataclass ``args`` (but those in ``skip``) whose
    value differs from the default (``type(args)()``'s), in field order: the options of the
    command line that reproduces ``args``."""
    defaults = type(args)()
    return [
        f"--{f.name.replace('_', '-')} {getattr(args, f.name)}"
        for f in fields(args)
        if f.name not in skip and getattr(args, f.name) != getattr(defaults, f.name)
    ]


def command_without_out(program: str, argv: list[str]) -> str:
    """The training command ``program`` with the arguments ``argv`` minus ``--out`` (it only
    picks the folder the files are written to, not what they hold), shell-quoted."""
    kept: list[str] = []
    skip = False
    for arg in argv:
        if skip:
            skip = False
            continue
        if arg == "--out":
            skip = True
            continue
        if arg.startswith("--out="):
            continue
        kept.append(arg)
    return " ".join([program, *map(shlex.quote, kept)])
