"""SB3 zips are loaded without unpickling: the rebuilt policy predicts exactly what the original
model predicts, and a zip that needs code execution is refused."""

from __future__ import annotations

import base64
import io
import json
import pickle
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import fdi_gym  # noqa: F401 - registers the envs
from fdi_gym.detectors.sb3_safe import UnsafeModelError, load_sb3_detector, parse_plain_pickle
from leaderboard.evaluate import EvalOptions, evaluate
from leaderboard.sandbox import Limits

pytestmark = pytest.mark.extras
sb3 = pytest.importorskip("stable_baselines3")
torch = pytest.importorskip("torch")

ENV = "TwoTanks-Fault-v1"


@pytest.fixture(scope="module")
def models(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[object, Path]]:
    """A tiny PPO, A2C and DQN, each trained for about 100 steps and saved with model.save."""
    directory = tmp_path_factory.mktemp("sb3")
    env = gym.make(ENV)
    out = {}
    ppo = sb3.PPO(
        "MlpPolicy",
        env,
        n_steps=64,
        batch_size=32,
        n_epochs=1,
        seed=0,
        policy_kwargs={"net_arch": [16, 16]},
    )
    a2c = sb3.A2C(
        "MlpPolicy",
        env,
        n_steps=8,
        seed=0,
        policy_kwargs={"net_arch": {"pi": [8], "vf": [12]}, "activation_fn": torch.nn.ReLU},
    )
    dqn = sb3.DQN(
        "MlpPolicy",
        env,
        learning_starts=20,
        buffer_size=500,
        seed=0,
        policy_kwargs={"net_arch": [16]},
    )
    for name, model in (("ppo", ppo), ("a2c", a2c), ("dqn", dqn)):
        model.learn(128)
        path = directory / f"{name}.zip"
        model.save(path)
        out[name] = (model, path)
    return out


@pytest.mark.parametrize("name", ["ppo", "a2c", "dqn"])
def test_safe_loader_predicts_like_the_original(models, name: str) -> None:
    model, path = models[name]
    env = gym.make(ENV)
    detector = load_sb3_detector(path.read_bytes(), env.observation_space, env.action_space)
    rng = np.random.default_rng(1)
    random_obs = rng.uniform(
        env.observation_space.low, env.observation_space.high, size=(256, 8)
    ).astype(np.float32)
    env_obs = [env.reset(seed=2)[0]]
    for _ in range(200):
        env_obs.append(env.step(0)[0])
    for batch in (random_obs, np.stack(env_obs)):
        ours, _ = detector.predict(batch, deterministic=True)
        theirs, _ = model.predict(batch, deterministic=True)
        np.testing.assert_array_equal(ours, theirs)


def test_zip_runs_through_the_sandboxed_evaluator(models) -> None:
    _, path = models["ppo"]
    run = evaluate(
        str(path),
        ENV,
        EvalOptions(
            n_episodes=2,
            episode_steps=650,
            jobs=1,
            progress=False,
            limits=Limits(step_timeout_s=10, load_timeout_s=120),
        ),
    )
    assert run["status"] == "ok", run["message"]
    assert run["submission_kind"] == "sb3" and run["name"] == "ppo"


class _Exploit:
    def __reduce__(self):
        return (exec, ("open('/tmp/fdi-sb3-exploit-ran', 'w').write('x')",))


def _forged_zip(original: Path, field: str, value: object) -> bytes:
    with zipfile.ZipFile(original) as archive:
        members = {n: archive.read(n) for n in archive.namelist()}
    data = json.loads(members["data"])
    data[field] = {
        ":type:": "<class 'abc.ABCMeta'>",
        ":serialized:": base64.b64encode(pickle.dumps(value)).decode(),
    }
    members["data"] = json.dumps(data).encode()
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        for name, content in members.items():
            archive.writestr(name, content)
    return buffer.getvalue()


@pytest.mark.parametrize("field", ["policy_class", "policy_kwargs"])
def test_code_in_a_pickled_field_is_refused_not_run(models, field: str) -> None:
    marker = Path("/tmp/fdi-sb3-exploit-ran")
    marker.unlink(missing_ok=True)
    env = gym.make(ENV)
    blob = _forged_zip(models["ppo"][1], field, _Exploit())
    with pytest.raises(UnsafeModelError, match=r"REDUCE|opcode"):
        load_sb3_detector(blob, env.observation_space, env.action_space)
    assert not marker.exists()


def test_whitelists_are_enforced(models) -> None:
    env = gym.make(ENV)
    with zipfile.ZipFile(models["ppo"][1]) as archive:
        data = json.loads(archive.read("data"))
    # A class reference outside the whitelist is named in the error, and never imported.
    blob = _forged_zip(
        models["ppo"][1],
        "policy_class",
        pickle.loads(base64.b64decode(data["rollout_buffer_class"][":serialized:"])),
    )
    with pytest.raises(UnsafeModelError, match="not whitelisted"):
        load_sb3_detector(blob, env.observation_space, env.action_space)
    with pytest.raises(UnsafeModelError, match="not a zip"):
        load_sb3_detector(b"not a zip", env.observation_space, env.action_space)
    # The wrong observation size is a clear error.
    wider = gym.spaces.Box(-1.0, 2.0, shape=(16,), dtype=np.float32)
    with pytest.raises(UnsafeModelError, match="shape"):
        load_sb3_detector(models["ppo"][1].read_bytes(), wider, env.action_space)


def test_plain_pickle_parser_reads_literals_and_class_references() -> None:
    value = {
        "net_arch": [64, {"pi": (1, 2)}],
        "flag": True,
        "none": None,
        "x": 1.5,
        "big": 2**40,
        "cls": torch.nn.Tanh,
    }
    parsed = parse_plain_pickle(pickle.dumps(value, protocol=4))
    assert parsed["cls"] == ("torch.nn.modules.activation", "Tanh")
    parsed.pop("cls")
    value.pop("cls")
    assert parsed == value
