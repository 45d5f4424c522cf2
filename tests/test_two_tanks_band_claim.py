"""The two-tank class docstring's figures on the control bands are measured, not typed (issue
20, point 9): they are what ``scripts/measure_plant_variation.py`` measures today."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import fdi_gym
from fdi_gym.envs import TwoTanksFaultEnv

SCRIPT = Path(__file__).resolve().parent.parent / "scripts" / "measure_plant_variation.py"
EPISODES = 64  # what the docstring says it measured over


def _percent(share: float) -> str:
    return f"{round(100 * share)}"


def test_the_docstring_quotes_the_measured_band_shares() -> None:
    spec = importlib.util.spec_from_file_location("measure_plant_variation", SCRIPT)
    assert spec is not None and spec.loader is not None
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    figures = script.two_tanks_figures(EPISODES)
    real, paper = figures["realistic"], figures["paper"]
    doc = " ".join(TwoTanksFaultEnv.__doc__.split())
    expected = (
        f"over {EPISODES} fault-free episodes the true h1 is outside it "
        f"{_percent(real['h1_out_of_band_share'])} % of the time in realistic mode "
        f"({_percent(real['h1_out_of_band_share_episode_min'])}-"
        f"{_percent(real['h1_out_of_band_share_episode_max'])} % per episode) and "
        f"{_percent(paper['h1_out_of_band_share'])} % in paper mode "
        f"({_percent(paper['h1_out_of_band_share_episode_min'])}-"
        f"{_percent(paper['h1_out_of_band_share_episode_max'])} %), while h2 is inside its band "
        f"{_percent(real['h2_in_band_share'])} % and {_percent(paper['h2_in_band_share'])} % "
        "of the time"
    )
    assert expected in doc
    assert "to keep 0.4 <= h1 <= 0.6 m" not in doc  # the old claim
    assert fdi_gym.SPECS["TwoTanks-Fault-v1"].docs.description.count("toward the bands") == 1
