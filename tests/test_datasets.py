"""Dataset generation: reproducible bytes, the recipes the papers use, labels, bad input."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import fdi_gym  # registers the envs
from fdi_gym.datasets import RECIPES, generate, load, save
from fdi_gym.datasets.__main__ import main
from fdi_gym.plants.dc_motor import identification_input


def make_twice(tmp_path, argv):
    outputs = []
    for run in ("a", "b"):
        out = tmp_path / run
        assert main([*argv, "--out", str(out), "--no-progress"]) == 0
        outputs.append(out)
    return outputs


def test_the_same_command_twice_gives_identical_bytes(tmp_path):
    first, second = make_twice(
        tmp_path, ["make", "dc_motor_faults", "--seed", "5", "--n-steps", "120"]
    )
    for suffix in ("npz", "json"):
        a = (first / f"dc_motor_faults-v2.{suffix}").read_bytes()
        b = (second / f"dc_motor_faults-v2.{suffix}").read_bytes()
        assert a == b
    other = tmp_path / "other"
    assert (
        main(
            [
                "make",
                "dc_motor_faults",
                "--seed",
                "6",
                "--n-steps",
                "120",
                "--out",
                str(other),
                "--no-progress",
            ]
        )
        == 0
    )
    assert (other / "dc_motor_faults-v2.npz").read_bytes() != a


def _bytes(folder, stem="dc_motor_faults-v2"):
    return tuple((folder / f"{stem}.{suffix}").read_bytes() for suffix in ("npz", "json"))


def test_shards_give_the_same_bytes_as_one_batch(tmp_path):
    argv = ["make", "dc_motor_faults", "--seed", "5", "--n-steps", "120", "--no-progress"]
    assert main([*argv, "--out", str(tmp_path / "one")]) == 0
    assert main([*argv, "--shard-episodes", "5", "--out", str(tmp_path / "shards")]) == 0
    assert _bytes(tmp_path / "shards") == _bytes(tmp_path / "one")


def test_ray_shards_give_the_same_bytes(tmp_path, ray_instance):
    argv = ["make", "dc_motor_faults", "--seed", "5", "--n-steps", "120", "--no-progress"]
    assert main([*argv, "--out", str(tmp_path / "local")]) == 0
    assert (
        main([*argv, "--backend", "ray", "--shard-episodes", "4", "--out", str(tmp_path / "ray")])
        == 0
    )
    assert _bytes(tmp_path / "ray") == _bytes(tmp_path / "local")


def test_metadata_sidecar_describes_the_file(tmp_path):
    npz_path, json_path = save(generate("dc_motor_open_loop", seed=0, progress=False), tmp_path)
    meta = json.loads(json_path.read_text())
    assert meta["format"] == "fdi-gym-npz" and meta["format_version"] == 1
    assert meta["name"] == "dc_motor_open_loop" and meta["version"] == 2
    assert (
        meta["generator"]["command"]
        == "python -m fdi_gym.datasets make dc_motor_open_loop --seed 0"
    )
    assert meta["generator"]["fdi_gym_version"] == fdi_gym.__version__
    assert meta["seed"] == 0 and meta["env_id"] == "DCMotor-Fault-Paper-v1"
    assert meta["plant"]["class"] == "DCMotorPlant"
    assert meta["plant"]["parameters"]["armature_resistance_ohm"] == 3.13
    assert meta["sample_period_s"] == 0.01
    assert meta["splits"] == {"learning": [0, 1000], "testing": [1000, 2000]}
    assert meta["reset_options"] == {"mode": "open_loop"}
    assert [s["unit"] for s in meta["signals"]] == ["A", "A", "V", "rpm", "V"]
    assert meta["scenario"] == ["nominal"]
    dataset = load(npz_path)
    assert dataset.metadata == meta
    for key, spec in meta["arrays"].items():
        assert list(dataset.arrays[key].shape) == spec["shape"]
        assert str(dataset.arrays[key].dtype) == spec["dtype"]


def test_load_refuses_a_tampered_file(tmp_path):
    npz_path, _ = save(generate("dc_motor_open_loop", seed=0, n_steps=50, progress=False), tmp_path)
    data = bytearray(npz_path.read_bytes())
    data[-40] ^= 0xFF
    npz_path.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="sha256 does not match"):
        load(npz_path)


def test_dc_motor_open_loop_is_eq27_1000_plus_1000_samples():
    dataset = generate("dc_motor_open_loop", seed=0, progress=False)
    observations = dataset.arrays["observations"]
    assert observations.shape == (1, 2000, 5)
    np.testing.assert_array_equal(observations[0, :, 4], identification_input(np.arange(2000)))
    np.testing.assert_array_equal(dataset.arrays["active_fault_class"], 0)


def test_two_tanks_identification_and_validation_start_empty_and_full():
    identification = generate("two_tanks_identification", seed=0, progress=False)
    validation = generate("two_tanks_validation", seed=0, progress=False)
    for dataset, level in ((identification, 0.0), (validation, 1.0)):
        observations = dataset.arrays["observations"]
        assert observations.shape == (1, 5000, 8)
        # First readings: the initial level plus N(0, 0.01 m) noise.
        assert np.abs(observations[0, 0, :2] - level).max() < 0.05
        assert dataset.metadata["plant"]["parameters"]["level_noise_std_m"] == 0.01
        assert dataset.metadata["scenario"] == ["nominal"]
    assert identification.metadata["reset_options"] == {"initial_level_m": [0.0, 0.0]}


def test_episodes_replay_in_the_env_from_their_recorded_seed():
    dataset = generate("dc_motor_faults", seed=1, n_steps=2050, progress=False)
    names = dataset.metadata["scenario"]
    assert names[0] == "nominal" and set(names) >= {"f11", "f16", "f21", "f24"}
    env = gym.make("DCMotor-Fault-Paper-v1")
    for name in ("nominal", "f22", "tachometer_dropout_t2000"):
        e = names.index(name)
        obs, info = env.reset(
            seed=int(dataset.arrays["episode_seed"][e]), options={"scenario": name}
        )
        rows, labels = [obs], [info["active_fault_class"]]
        for _ in range(2049):
            obs, _, _, _, info = env.step(0)
            rows.append(obs)
            labels.append(info["active_fault_class"])
        stored = dataset.arrays["observations"][e]
        np.testing.assert_array_equal(np.array(rows), stored.astype(np.float32))
        np.testing.assert_array_equal(labels, dataset.arrays["active_fault_class"][e])
    # Labels switch at the onset.
    e = names.index("f22")
    assert dataset.arrays["onset_step"][e] == 2000 and dataset.arrays["fault_class"][e] == 8
    labels = dataset.arrays["active_fault_class"][e]
    assert set(labels[:2000]) == {0} and set(labels[2000:]) == {8}


def test_two_tanks_fault_set_has_every_named_scenario():
    dataset = generate(
        "two_tanks_faults", seed=0, n_steps=20, episodes_per_scenario=2, progress=False
    )
    env = gym.make("TwoTanks-Fault-Paper-v1").unwrapped
    names = dataset.metadata["scenario"]
    assert sorted(set(names)) == sorted(env.catalogue.scenarios)
    assert len(names) == 2 * len(env.catalogue.scenarios) and names[:2] == ["nominal"] * 2
    # Two episodes of one scenario differ (their own seeds), both are labeled the same.
    assert dataset.arrays["episode_seed"][0] != dataset.arrays["episode_seed"][1]
    assert not np.array_equal(dataset.arrays["observations"][0], dataset.arrays["observations"][1])


def test_recipes_match_the_papers():
    assert RECIPES["two_tanks_identification"].n_steps == 5000
    assert RECIPES["two_tanks_validation"].n_steps == 5000
    assert RECIPES["dc_motor_open_loop"].n_steps == 2000
    closed = RECIPES["dc_motor_closed_loop"]
    assert closed.n_steps * closed.episodes_per_scenario == 100_000


def test_progress_bar_shows_on_long_runs(capsys):
    generate("dc_motor_open_loop", seed=0, n_steps=30, progress=True)
    assert "dc_motor_open_loop" in capsys.readouterr().err
    generate("dc_motor_open_loop", seed=0, n_steps=30, progress=False)
    assert capsys.readouterr().err == ""


# -- bad input -----------------------------------------------------------------------------------
def test_bad_arguments_name_what_is_allowed():
    with pytest.raises(
        ValueError,
        match=r"unknown dataset 'tanks'; valid datasets are: .*"
        r"dc_motor_faults",
    ):
        generate("tanks")
    with pytest.raises(ValueError, match="seed must be an int >= 0"):
        generate("dc_motor_open_loop", seed=-1)
    with pytest.raises(ValueError, match="n_steps must be an int >= 1"):
        generate("dc_motor_open_loop", n_steps=0)
    with pytest.raises(ValueError, match="has a fixed episode count"):
        generate("dc_motor_open_loop", episodes_per_scenario=3)


def test_cli_lists_and_reports_errors(tmp_path, capsys):
    assert main(["list"]) == 0
    listed = capsys.readouterr().out
    assert all(name in listed for name in RECIPES)
    assert main(["make", "dc_motor_open_loop", "--n-steps", "0", "--out", str(tmp_path)]) == 2
    assert "n_steps must be an int >= 1" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["make", "no_such_dataset"])


def test_cli_runs_as_a_module(tmp_path):
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "fdi_gym.datasets",
            "make",
            "two_tanks_validation",
            "--n-steps",
            "10",
            "--out",
            str(tmp_path),
            "--no-progress",
        ],
        check=True,
        capture_output=True,
        text=True,
    )
    assert "two_tanks_validation-v1.npz" in result.stdout
    assert load(tmp_path / "two_tanks_validation-v1.npz").arrays["observations"].shape == (1, 10, 8)


def test_compiled_and_pure_python_physics_give_the_same_bytes(tmp_path):
    # numba (when installed) and NUMBA_DISABLE_JIT=1 run the same per-row functions: the
    # datasets must not depend on which one ran.
    argv = ["make", "dc_motor_faults", "--n-steps", "60", "--no-progress"]
    assert main([*argv, "--out", str(tmp_path / "jit")]) == 0
    subprocess.run(
        [sys.executable, "-m", "fdi_gym.datasets", *argv, "--out", str(tmp_path / "python")],
        check=True,
        capture_output=True,
        env={**os.environ, "NUMBA_DISABLE_JIT": "1"},
    )
    jit_bytes = (tmp_path / "jit" / "dc_motor_faults-v2.npz").read_bytes()
    assert (tmp_path / "python" / "dc_motor_faults-v2.npz").read_bytes() == jit_bytes


def test_the_documented_python_example_runs(tmp_path, monkeypatch):
    """The package docstring's example (``Dataset.arrays[...]``, issue 20 point 9) runs as
    written and shows what it says."""
    import fdi_gym.datasets as datasets

    doc = datasets.__doc__
    block = doc.split("runs this block)::\n\n", 1)[1].split("\n\n``Dataset.arrays``", 1)[0]
    code = "\n".join(line[4:] for line in block.splitlines())
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(code, "fdi_gym.datasets docstring", "exec"), namespace)
    assert namespace["observations"].shape == (1, 2000, len(namespace["names"]))
    assert namespace["truth"].shape == (1, 2000)
    assert namespace["learning"].shape == (1, 1000, len(namespace["names"]))
    assert (tmp_path / namespace["npz_path"]).is_file()  # under data/ of the working directory
