"""The reference rows of the board: which detectors, on which envs.

``python -m leaderboard references`` submits each of them (every official env it supports,
dev and test split) into a store and prints the board; it is the README's main job. Without a
test-split secret (see ``leaderboard/README.md``) the test split runs on public seeds and its
rows are marked public.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Reference:
    """One reference row: its board name, its detector spec, the envs it supports (``None`` =
    every official env)."""

    name: str
    spec: str
    envs: tuple[str, ...] | None = None
    source: str = ""


REFERENCES: tuple[Reference, ...] = (
    Reference("always-alarm", "baselines.reference.trivial:always_alarm",
              source="floor: alarms with class 1 at every step"),
    Reference("never-alarm", "baselines.reference.trivial:never_alarm",
              source="floor: never alarms"),
    Reference("cusum-residual", "baselines.reference.cusum:cusum",
              ("TwoTanks-Fault-v0", "DCMotor-Fault-v0"),
              source="two-sided CUSUMs on physics-model residuals"),
    Reference("nnarx-messai2005", "baselines.nnarx:make_detector", ("TwoTanks-Fault-v0",),
              source="messai2005 NNARX residual detector (baselines/nnarx)"),
    Reference("dynamic-nn-patan2007", "baselines.dynamic_nn:make_detector",
              ("DCMotor-Fault-v0",),
              source="patan2007 dynamic neural network detector (baselines/dynamic_nn)"),
)


def references_for(env_id: str) -> list[Reference]:
    """The references that run on ``env_id``."""
    return [r for r in REFERENCES if r.envs is None or env_id in r.envs]
