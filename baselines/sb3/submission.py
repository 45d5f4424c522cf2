"""Leaderboard factories for the committed SB3 detectors (loaded through the safe loader).

    python -m leaderboard evaluate baselines.sb3.submission:ppo --env TwoTanks-Fault-v1

The committed models (``models/<algo>_<env>.zip``) are plain SB3 ``MlpPolicy`` models on a
window of the last ``history`` samples (the feature scaling is folded into their first layer,
:mod:`baselines.sb3.features`). The leaderboard sends one sample per step (``history=1``), so
the factory

1. checks the zip's SHA-256 against :data:`MODELS` (this file is what the leaderboard hashes
   into the submission identity, so the identity covers the weights too);
2. rebuilds the policy with ``fdi_gym.detectors.sb3_safe.load_sb3_policy`` (no unpickling;
   the window's observation space is the env's, tiled ``history`` times);
3. keeps the window per episode with the env's own stacking
   (:class:`fdi_gym.detectors.windowed.WindowedDetector`: filled with the first sample at an
   episode start, oldest first).

The committed zips predate the window metadata (``fdi_gym.json``) that ``baselines.sb3.train``
now writes, and their hashes are pinned, so they go through these factories; a zip of your
own from ``train`` is submitted as it is (``python -m leaderboard evaluate path/to/model.zip``,
baselines/sb3/README.md).
"""

from __future__ import annotations

import hashlib
import io
import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces

from fdi_gym.detectors.sb3_safe import load_sb3_policy
from fdi_gym.detectors.windowed import WindowedDetector
from fdi_gym.specs import spec_of

__all__ = [
    "ALGOS",
    "MODELS",
    "PINNED",
    "SUPPORTED_ENVS",
    "TRAINING_LOGS",
    "WindowedDetector",
    "dqn",
    "load_windowed",
    "ppo",
    "saved_history",
]

MODEL_DIR = Path(__file__).resolve().parent / "models"

#: The manifest of the committed models, declared once: env id -> algo -> the zip's SHA-256.
#: The zip is ``models/<algo>_<spec.name>.zip`` and its training log
#: ``logs/<algo>_<spec.name>.json`` (:data:`MODELS`, :data:`TRAINING_LOGS`); the board rows'
#: envs are the keys (:data:`SUPPORTED_ENVS`).
PINNED: dict[str, dict[str, str]] = {
    # history 128: a blocked valve shows only while its command differs (RESULTS.md).
    "TwoTanks-Fault-v1": {
        "dqn": "b96488551d48abc34462b566dbafe9c3f08b149df65b5243c148ad6c927b220b",
        "ppo": "6e2eb545590505176b213718a0fa8cac950ecf093a9e5349eeaa26ba4b0718d2",
    },
    # history 200: a tachometer dropout repeats every 200 steps (RESULTS.md).
    "DCMotor-Fault-v1": {
        "dqn": "7e89d7fe4d81702320eaab3647f286ca30e8c05e9b6da5f705165cb7870b7057",
        "ppo": "4cf5199d7dab33bc20eb03b4e47dbfbf9d947809a3f32531fe195ffe2dc89976",
    },
    # history 128, the two tanks' window (not tuned for the three tanks).
    "ThreeTanks-Fault-v0": {
        "dqn": "35587a145b074ada2579be375d19bb80e12ce1d07e2348f30744c739b922ac4f",
        "ppo": "b7f1f3cb8f793daa0b418da39fba35ed7d4ea91e206728e1ecc5d10c50888ace",
    },
}
#: The algorithms (one factory each).
ALGOS = ("dqn", "ppo")


def model_stem(algo: str, env_id: str) -> str:
    """``<algo>_<spec.name>``: the name of the committed model's zip and training log."""
    return f"{algo}_{spec_of(env_id).name}"


#: (algo, env id) -> (zip file in MODEL_DIR, its SHA-256), in the order of the manifest.
MODELS: dict[tuple[str, str], tuple[str, str]] = {
    (algo, env_id): (f"{model_stem(algo, env_id)}.zip", sha256)
    for env_id, models in PINNED.items()
    for algo, sha256 in models.items()
}
#: Per factory: the envs with a committed model (``leaderboard/references.py`` reads them).
SUPPORTED_ENVS: dict[str, tuple[str, ...]] = {
    algo: tuple(env_id for env_id, models in PINNED.items() if algo in models) for algo in ALGOS
}
#: Per factory: env id -> the training log of its committed model, repo-relative.
TRAINING_LOGS: dict[str, dict[str, str]] = {
    algo: {env_id: f"baselines/sb3/logs/{model_stem(algo, env_id)}.json" for env_id in envs}
    for algo, envs in SUPPORTED_ENVS.items()
}


def saved_history(blob: bytes, n_signals: int) -> int:
    """The window length a zip was trained on (its observation shape / the env's signals)."""
    with zipfile.ZipFile(io.BytesIO(blob)) as archive:
        data = json.loads(archive.read("data"))
    shape = data["observation_space"]["_shape"]
    if len(shape) != 1 or shape[0] % n_signals:
        raise ValueError(
            f"the model's observation shape {shape} is not a window of {n_signals}-signal samples"
        )
    return shape[0] // n_signals


def load_windowed(
    blob: bytes, observation_space: spaces.Box, action_space: spaces.Discrete
) -> WindowedDetector:
    """A :class:`WindowedDetector` of the SB3 zip ``blob`` for the env's (one-sample) spaces."""
    n_signals = int(observation_space.shape[0])
    history = saved_history(blob, n_signals)
    window_space = spaces.Box(
        np.tile(observation_space.low, history),
        np.tile(observation_space.high, history),
        dtype=np.float32,
    )
    return WindowedDetector(load_sb3_policy(blob, window_space, action_space), history, n_signals)


def _factory(algo: str, env_id: str, observation_space: Any, action_space: Any) -> Any:
    if (algo, env_id) not in MODELS:
        raise ValueError(f"no committed {algo} model for {env_id}; committed: {sorted(MODELS)}")
    file_name, sha256 = MODELS[(algo, env_id)]
    blob = (MODEL_DIR / file_name).read_bytes()
    digest = hashlib.sha256(blob).hexdigest()
    if digest != sha256:
        raise ValueError(f"{file_name} has SHA-256 {digest}, not the committed {sha256}")
    return load_windowed(blob, observation_space, action_space)


def ppo(env_id: str, observation_space: Any, action_space: Any) -> Any:
    """The committed PPO detector for ``env_id``."""
    return _factory("ppo", env_id, observation_space, action_space)


def dqn(env_id: str, observation_space: Any, action_space: Any) -> Any:
    """The committed DQN detector for ``env_id``."""
    return _factory("dqn", env_id, observation_space, action_space)
