"""The Minari export (fdi_gym.datasets.minari_export): minari.load_dataset gives back the
arrays byte for byte, the episodes are the native format's and replay in the env, and a bad
request changes nothing."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from fdi_gym.datasets import generate
from fdi_gym.datasets.__main__ import main
from fdi_gym.datasets.generate import plan

minari = pytest.importorskip("minari", reason="the [minari] extra (Python >= 3.11)")

from fdi_gym.datasets.minari_export import export_minari, run_episode  # noqa: E402

STEPS = 300


@pytest.fixture
def root(tmp_path, monkeypatch):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    return tmp_path


def _expected(name: str, **kwargs):
    """The episodes as the env gives them, run again independently of the export."""
    episodes = plan(name, 0, **kwargs)
    env = gym.make(episodes.plant_spec.registration_id(episodes.recipe.variation))
    return episodes, [run_episode(env, episodes, e) for e in range(episodes.n_episodes)]


def _same_bytes(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def test_load_dataset_gives_back_the_arrays_byte_for_byte(root):
    export_minari("dc_motor_faults", n_steps=STEPS, progress=False)
    episodes, expected = _expected("dc_motor_faults", n_steps=STEPS)
    dataset = minari.load_dataset("fdi-gym/dc_motor_faults-v2")
    assert dataset.total_episodes == episodes.n_episodes
    assert dataset.spec.env_spec.id == "DCMotor-Fault-Paper-v1"  # the papers' plant
    loaded = list(dataset.iterate_episodes())
    metadata = list(dataset.storage.get_episode_metadata(range(episodes.n_episodes)))
    for episode, want, meta in zip(loaded, expected, metadata, strict=True):
        for key in ("observations", "actions", "rewards", "terminations", "truncations"):
            assert _same_bytes(getattr(episode, key), want[key]), key
        for key, values in want["infos"].items():
            got = episode.infos[key]
            if isinstance(values, list):  # strings come back as UTF-8 bytes
                assert [v.decode() for v in got] == values, key
            else:
                assert _same_bytes(got, values), key
        assert meta["seed"] == want["seed"] and meta["options"] == want["options"]
    assert dataset.storage.metadata["fdi_gym"]["command"] == (
        "python -m fdi_gym.datasets export-minari dc_motor_faults --seed 0 --n-steps 300"
    )


def test_the_episodes_are_the_native_datasets_with_the_right_decisions(root):
    native = generate("two_tanks_identification", n_steps=STEPS, progress=False).arrays
    export_minari("two_tanks_identification", n_steps=STEPS, progress=False)
    dataset = minari.load_dataset("fdi-gym/two_tanks_identification-v1")
    (episode,) = dataset.iterate_episodes()
    (meta,) = dataset.storage.get_episode_metadata([0])
    # The same observations as the .npz (float64 there, the env's float32 here).
    assert _same_bytes(episode.observations[:STEPS], native["observations"][0].astype(np.float32))
    assert _same_bytes(episode.actions, native["active_fault_class"][0])
    assert episode.truncations[-1] and not episode.truncations[:-1].any()
    assert not episode.terminations.any()
    # The episode replays in the env from its seed and options, rewards included.
    env = gym.make("TwoTanks-Fault-Paper-v1")  # the recipe's (paper) plant
    observation, _ = env.reset(seed=int(meta["seed"]), options=meta["options"])
    observations, rewards = [observation], []
    for action in episode.actions:
        observation, reward, *_ = env.step(int(action))
        observations.append(observation)
        rewards.append(reward)
    assert _same_bytes(np.array(observations), episode.observations)
    assert _same_bytes(np.array(rewards), episode.rewards)


def test_faulty_episodes_act_with_the_fault_class_from_the_onset(root):
    export_minari("dc_motor_faults", progress=False)
    dataset = minari.load_dataset("fdi-gym/dc_motor_faults-v2")
    faulty = 0
    for episode in dataset.iterate_episodes():
        fault_class, onset = (
            int(episode.infos["fault_class"][0]),
            int(episode.infos["onset_step"][0]),
        )
        steps = np.arange(len(episode.actions))
        want = np.where((fault_class > 0) & (steps >= onset), fault_class, 0)
        assert np.array_equal(episode.actions, want)
        faulty += fault_class > 0
    assert faulty >= 10


def test_an_existing_dataset_is_refused_and_kept(root):
    export_minari("dc_motor_open_loop", n_steps=50, progress=False)
    files = {p: p.read_bytes() for p in root.rglob("*") if p.is_file()}
    with pytest.raises(ValueError, match="exists already"):
        export_minari("dc_motor_open_loop", n_steps=60, progress=False)
    assert {p: p.read_bytes() for p in root.rglob("*") if p.is_file()} == files


def test_bad_requests_name_the_problem(root, capsys):
    with pytest.raises(ValueError, match="longer than an episode of DCMotor-Fault-Paper-v1"):
        export_minari("dc_motor_open_loop", n_steps=6000, progress=False)
    assert main(["export-minari", "dc_motor_faults", "--seed", "-1", "--no-progress"]) == 2
    assert "seed must be an int >= 0" in capsys.readouterr().err
    assert not list(root.rglob("*.hdf5"))


def test_the_command_line_writes_where_it_is_told(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("MINARI_DATASETS_PATH", raising=False)
    out = tmp_path / "minari"
    assert (
        main(
            [
                "export-minari",
                "dc_motor_open_loop",
                "--n-steps",
                "40",
                "--out",
                str(out),
                "--dataset-id",
                "fdi-gym/quick-v0",
                "--no-progress",
            ]
        )
        == 0
    )
    printed = capsys.readouterr().out
    assert "fdi-gym/quick-v0" in printed and f"MINARI_DATASETS_PATH={out}" in printed
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(out))
    assert minari.load_dataset("fdi-gym/quick-v0").total_steps == 40
