"""The privileged learned twin ``mlp-ekf-glr-privileged`` (baselines/learned/privileged.py):
its training episodes get the parameters the evaluator gives the same episodes, the trained
detector run by the evaluator is the one its training scored, and its weights say what they
are."""

from __future__ import annotations

import json
import re

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.seeding import np_random
from helpers import oracle_chunk_task, reduced_train_config

from baselines.common.decision import DecisionRule, decide
from baselines.learned import privileged
from baselines.learned.detector import DECISION_FILE, WEIGHTS_FILE, load_detector, weights_dir
from baselines.learned.model import load_weights
from baselines.learned.train import TrainConfig, episode_logits, train
from fdi_gym.benchmark.privileged import episode_parameters, seeded_parameters
from fdi_gym.datasets.shards import simulate_shard
from fdi_gym.simulation import BatchSimulation
from leaderboard.evaluate import run_privileged_chunk
from leaderboard.references import privileged_reference

ENVS = ["TwoTanks-Fault-v1", "DCMotor-Fault-v1", "ThreeTanks-Fault-v0"]
PLANTS = {"TwoTanks-Fault-v1": "two_tanks", "DCMotor-Fault-v1": "dc_motor"}
PLANTS["ThreeTanks-Fault-v0"] = "three_tanks"


@pytest.mark.parametrize("env_id", ENVS)
def test_seeded_parameters_are_the_simulations(env_id: str) -> None:
    # The parameters are the first draw of an episode's generator, whatever its scenario: the
    # training's episodes (from their seeds alone) get what the evaluator's simulation draws.
    env = gym.make(env_id).unwrapped
    catalogue = env.catalogue
    seeds = [0, 7, 2**31 + 5, 123456789]
    scenarios = [catalogue.scenario("nominal")] + [
        catalogue.fault_scenario(c, 0.1 * c, 0.5) for c in (1, 2, 3)
    ]
    sim = BatchSimulation(env.plant_spec, len(seeds), env.plant, env.catalogue)
    sim.reset_rows(np.arange(len(seeds)), [np_random(s)[0] for s in seeds], scenarios)
    assert seeded_parameters(env.plant, seeds) == episode_parameters(env.plant, sim.parameters)
    # ... and they differ from episode to episode (the variation is drawn).
    rows = seeded_parameters(env.plant, seeds)
    drawn = [n for n in env.plant.parameter_names if len({row[n] for row in rows}) == len(seeds)]
    assert drawn, "no parameter differs between the episodes"


@pytest.mark.parametrize("env_id", ENVS)
def test_the_evaluator_runs_the_detector_its_training_scored(env_id: str) -> None:
    # The privileged reference through the evaluator's privileged chunk (the true parameters
    # handed over by the evaluator) and the training's path (episode_logits with the episodes'
    # seeds, then the committed rule) decide the same on every step.
    folder = weights_dir(env_id, privileged.FRONT_END, privileged=True)
    if not (folder / WEIGHTS_FILE).is_file():
        pytest.fail(
            f"no committed weights in {folder}: python -m baselines.learned.train --env "
            f"{env_id} --front-end residual+ekf-glr --privileged"
        )
    reference = privileged_reference("baselines.learned.privileged:make_detector", env_id)
    assert reference is not None and reference.name == "mlp-ekf-glr-privileged"
    env = gym.make(env_id).unwrapped
    catalogue, steps = env.catalogue, int(env.catalogue.onset_range[0]) + 500
    classes = [0, 1, 2, 3]
    episodes = [
        (
            i,
            3000 + i,
            catalogue.scenario("nominal") if c == 0 else catalogue.fault_scenario(c, 0.05, 1.0),
        )
        for i, c in enumerate(classes)
    ]
    task = oracle_chunk_task(env_id, steps, episodes, "baselines.learned.privileged:make_detector")
    real = run_privileged_chunk(task)
    assert real.error is None, real.error
    seeds = np.array([s for _, s, _ in episodes])
    obs = simulate_shard(
        PLANTS[env_id], "realistic", [sc for _, _, sc in episodes], seeds, steps, {}
    ).astype(np.float32)
    tensors, metadata = load_weights(folder / WEIGHTS_FILE)
    assert metadata["privileged"] is True
    rule = DecisionRule.from_dict(json.loads((folder / DECISION_FILE).read_text())["rule"])
    trained = decide(episode_logits(env_id, tensors, obs, privileged.FRONT_END, seeds), rule)
    np.testing.assert_array_equal(trained, real.actions)
    # The same weights with the bank on the nominal model's estimates are another detector.
    estimated = decide(episode_logits(env_id, tensors, obs, privileged.FRONT_END), rule)
    assert (estimated != trained).any() or not (trained > 0).any()


def test_privileged_weights_are_never_loaded_as_a_public_detector() -> None:
    env_id = "ThreeTanks-Fault-v0"
    folder = weights_dir(env_id, privileged.FRONT_END, privileged=True)
    with pytest.raises(ValueError, match="trained with the true plant parameters"):
        load_detector(env_id, folder, privileged.FRONT_END)
    public = weights_dir(env_id, privileged.FRONT_END)
    with pytest.raises(ValueError, match="trained without the true plant parameters"):
        load_detector(env_id, public, privileged.FRONT_END, privileged=True)
    needs = re.escape("front_end must be 'residual+ekf-glr'")
    with pytest.raises(ValueError, match=needs):
        weights_dir(env_id, "residual", privileged=True)
    with pytest.raises(ValueError, match=needs):
        TrainConfig(env_id, privileged=True)


@pytest.mark.extras
def test_reduced_privileged_retrain_is_bit_for_bit_and_uses_the_true_parameters(tmp_path) -> None:
    pytest.importorskip("torch")

    def run(folder: str, privileged_run: bool) -> list[bytes]:
        config = reduced_train_config(3, privileged.FRONT_END, privileged_run)
        train(config, tmp_path / folder, command="test")
        return [
            (tmp_path / folder / name).read_bytes()
            for name in (WEIGHTS_FILE, DECISION_FILE, "training_log.json")
        ]

    first = run("a", True)
    assert first == run("b", True)
    # The bank's true parameters change the features, and so what is learnt.
    assert run("public", False)[0] != first[0]
