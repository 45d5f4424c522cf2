"""The Ray Tune sweep of the SB3 training script, at a smoke budget: every trial trains and is
scored on dev, the best one is re-scored by the official (sandboxed) evaluator, and the table
names every trial. Needs the baselines and distributed extras."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytestmark = pytest.mark.extras


def test_a_small_sweep_writes_its_table_and_rescores_the_best(tmp_path: Path, ray_instance):
    from baselines.sb3 import sweep

    out = tmp_path / "results"
    assert (
        sweep.main(
            [
                "--env-id",
                "DCMotor-Fault-v1",
                "--algo",
                "ppo",
                "--history",
                "2",
                "--learning-rate",
                "3e-4",
                "1e-3",
                "--total-timesteps",
                "512",
                "--num-envs",
                "4",
                "--work-dir",
                str(tmp_path / "work"),
                "--out",
                str(out),
            ]
        )
        == 0
    )
    result = json.loads((out / "sweep_dc_motor.json").read_text())
    assert [t["learning_rate"] for t in result["trials"]] != []
    assert sorted(t["learning_rate"] for t in result["trials"]) == [3e-4, 1e-3]
    scores = [t[sweep.METRIC] for t in result["trials"]]
    assert scores == sorted(scores, reverse=True)
    assert result["best"][sweep.METRIC] == scores[0]
    official = result["official_rescore"]
    assert official["official"] is True and official["isolation_tier"]
    # The official dev run and the in-process dev evaluation score the same decisions.
    assert official["macro"]["isolation_score"] == pytest.approx(scores[0], abs=1e-12)
    table = (out / "sweep_dc_motor.md").read_text()
    assert table.count("| ppo | 2 |") == 2 and "Re-scored by the official evaluator" in table
