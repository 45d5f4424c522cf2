"""The plumbing of the privileged ceiling: a reference marked privileged runs in process, its
factory gets the true plant parameters of every batch row, its runs are recorded with tier
``privileged`` and shown as the ceiling, never ranked; ``python -m leaderboard ceiling`` runs
every privileged reference."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from fdi_gym.benchmark.splits import SECRET_ENV, SECRET_FILE_ENV
from leaderboard import __main__ as cli
from leaderboard import references
from leaderboard.board import build_tables, render_markdown
from leaderboard.evaluate import PRIVILEGED_TIER, EvalOptions, EvaluationError, evaluate
from leaderboard.references import Reference
from leaderboard.sandbox import Limits
from leaderboard.store import Store

ENV = "TwoTanks-Fault-v1"

#: A small privileged detector: it uses the true parameters (the level noise) and the
#: observations only. A level reading that repeats exactly cannot be noisy: frozen sensor.
PRIVILEGED_DETECTOR = """
import dataclasses

import numpy as np

from fdi_gym.plants.two_tanks import TwoTanksParameters, TwoTanksPlant

FROZEN = {0: 13, 1: 14}  # level sensor -> fault class (level1_frozen, level2_frozen)


class Frozen:
    def __init__(self, plant_parameters):
        self.parameters = plant_parameters
        self.previous = None

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        if len(observation) != len(self.parameters):
            raise ValueError(f"{len(self.parameters)} parameter sets for a batch of "
                             f"{len(observation)}")
        levels = np.asarray(observation)[:, :2]
        if np.asarray(episode_start).all():
            self.previous, self.decision = levels.copy(), np.zeros(len(levels), np.int64)
        noisy = np.array([[p["level_noise_std_m"] > 0] * 2 for p in self.parameters])
        frozen = noisy & (levels == self.previous) & ~np.asarray(episode_start)[:, None]
        for sensor, fault_class in FROZEN.items():
            self.decision[(self.decision == 0) & frozen[:, sensor]] = fault_class
        self.previous = levels.copy()
        return self.decision.copy(), state


def factory(env_id, observation_space, action_space, plant_parameters):
    # The parameter dataclass, with every row's own fault-free physical parameters: drawn per
    # episode inside their tolerance bands (realistic mode), so they differ between rows.
    plant = TwoTanksPlant()
    fixed = dataclasses.asdict(TwoTanksParameters())
    nominal, spread = plant.nominal_parameters(), plant.parameter_spread()
    for p in plant_parameters:
        if {k: v for k, v in p.items() if k in fixed} != fixed:
            raise ValueError("not the true plant parameters")
        for name, width in zip(plant.parameter_names, spread):
            if not abs(p[name] - nominal[name]) <= width * nominal[name] + 1e-18:
                raise ValueError("not the true plant parameters")
    if len({p["pump1_flow_m3_s"] for p in plant_parameters}) != len(plant_parameters):
        raise ValueError("not the true plant parameters: not drawn per episode")
    return Frozen(plant_parameters)
"""


@pytest.fixture()
def privileged_spec(tmp_path: Path) -> str:
    path = tmp_path / "privileged.py"
    path.write_text(PRIVILEGED_DETECTOR)
    return f"{path}:factory"


def _options(**overrides) -> EvalOptions:
    settings = dict(
        n_episodes=32,
        episode_steps=900,
        jobs=1,
        progress=False,
        limits=Limits(step_timeout_s=10, load_timeout_s=60),
    )
    settings.update(overrides)
    return EvalOptions(**settings)


def test_a_privileged_reference_gets_the_true_plant_and_runs_in_process(
    privileged_spec: str,
) -> None:
    run = evaluate(privileged_spec, ENV, _options(privileged=True, chunk_episodes=16))
    assert run["status"] == "ok", run["message"]
    assert run["isolation_tier"] == PRIVILEGED_TIER and run["privileged"]
    frozen = [r for r in run["episodes"] if r["fault_name"].endswith("_frozen")]
    assert frozen and all(r["t_dt"] is not None and r["t_dt"] <= 2 for r in frozen)
    assert all(
        r["first_alarm_step"] is None
        for r in run["episodes"]
        if not r["fault_name"].endswith("_frozen")
    )
    # The same file as a submission runs sandboxed and gets no parameters: its factory fails.
    sandboxed = evaluate(privileged_spec, ENV, _options())
    assert sandboxed["isolation_tier"] != PRIVILEGED_TIER
    assert sandboxed["status"] == "failed" and "plant_parameters" in sandboxed["message"]


def test_a_failing_privileged_reference_is_a_failed_run(tmp_path: Path) -> None:
    path = tmp_path / "broken.py"
    path.write_text(
        "def factory(env_id, observation_space, action_space, plant_parameters):\n"
        "    raise RuntimeError('no oracle yet')\n"
    )
    run = evaluate(f"{path}:factory", ENV, _options(privileged=True))
    assert run["status"] == "failed" and "no oracle yet" in run["message"]
    model = tmp_path / "model.zip"
    model.write_bytes(b"PK\x05\x06" + b"\0" * 18)  # an empty zip: resolves as an SB3 spec
    with pytest.raises(EvaluationError, match=r"must be a factory spec .* got a sb3 spec"):
        evaluate(str(model), ENV, _options(privileged=True))


def test_the_ceiling_command_runs_privileged_references_only(
    privileged_spec: str,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture,
) -> None:
    monkeypatch.setenv(SECRET_ENV, "ceiling-test-secret")
    monkeypatch.delenv(SECRET_FILE_ENV, raising=False)
    # A directory of its own: a store's directory is hidden from detectors, and the privileged
    # spec lies in tmp_path.
    store = tmp_path / "store" / "store.sqlite"
    # Nothing registered: the command says so and records nothing.
    monkeypatch.setattr(
        references, "REFERENCES", tuple(r for r in references.REFERENCES if not r.privileged)
    )
    assert cli.main(["ceiling", "--store", str(store), "--env", ENV]) == 0
    assert "no privileged reference is registered" in capsys.readouterr().err
    assert Store(store).runs() == []

    monkeypatch.setattr(
        references,
        "REFERENCES",
        (
            Reference("frozen-oracle", privileged_spec, (ENV,), source="test", privileged=True),
            Reference("never-alarm", "baselines.reference.trivial:never_alarm", (ENV,)),
        ),
    )
    original = cli._options

    def short(args, split, store_path, *rest):
        return dataclasses.replace(
            original(args, split, store_path, *rest),
            n_episodes=32,
            episode_steps=900,
            jobs=1,
            progress=False,
        )

    monkeypatch.setattr(cli, "_options", short)
    assert cli.main(["ceiling", "--store", str(store), "--env", ENV]) == 0
    assert cli.main(["references", "--store", str(store), "--env", ENV]) == 0
    runs = Store(store).runs()
    tiers = {(r["name"], r["isolation_tier"] == PRIVILEGED_TIER) for r in runs}
    assert tiers == {("frozen-oracle", True), ("never-alarm", False)}
    assert len(runs) == 4  # dev and test of each

    for run in runs:  # short runs are unofficial; as if official, for the board
        run["official"] = True
    tables, _ = build_tables(runs)
    ranked = next(t for t in tables if t.ranked)
    assert ranked.ceiling.name == "frozen-oracle"
    assert [row.name for row in ranked.rows] == ["never-alarm"]
    assert "| ceiling | frozen-oracle (privileged) |" in render_markdown(runs)
