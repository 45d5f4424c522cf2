"""A fixed linear feature map for history windows, folded into the policy when saving.

The policies see a window of the last ``history`` samples of the env's signals. Raw readings
are badly scaled for a network (levels around 0.5 m with 0.01 m of noise, rpm in thousands),
and the physics is in the *changes* between consecutive samples. :class:`WindowScaling` maps a
window ``x`` (``history * n_signals``, oldest first, as the env stacks it) to

* every sample standardised per signal, ``(x_t - mean) / std``, and
* every step-to-step difference standardised per signal, ``(x_t - x_{t-1}) / diff_std``,

an affine map ``f = A x + c``. Training runs on ``f`` (:class:`ScaledWindowVecEnv`); saving
folds the map into the first linear layer(s) (``W f + b = (W A) x + (W c + b)``,
:func:`fold_scaling`), so the saved ``.zip`` is a plain SB3 ``MlpPolicy`` on the raw window:
no normalisation statistics outside it, nothing the leaderboard's safe loader has to know.
The statistics come from a seeded rollout (:func:`fit_scaling`) and are stored as plain JSON
in the training log.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from numpy.typing import NDArray
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

#: Smallest std used for scaling (a constant signal, e.g. a never-switching command).
MIN_STD = 1e-6


@dataclass(frozen=True)
class WindowScaling:
    """Per-signal statistics of one env's samples and the window size they apply to."""

    history: int
    mean: tuple[float, ...]
    std: tuple[float, ...]
    diff_std: tuple[float, ...]

    @property
    def n_signals(self) -> int:
        return len(self.mean)

    @property
    def n_features(self) -> int:
        return (2 * self.history - 1) * self.n_signals

    def affine(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(A, c)`` with ``features = A @ window + c``; ``A`` is ``(n_features, history *
        n_signals)``."""
        n, h = self.n_signals, self.history
        mean, std, dstd = (
            np.asarray(v, dtype=np.float64) for v in (self.mean, self.std, self.diff_std)
        )
        matrix = np.zeros((self.n_features, h * n))
        offset = np.zeros(self.n_features)
        for t in range(h):
            for s in range(n):
                row = t * n + s
                matrix[row, t * n + s] = 1.0 / std[s]
                offset[row] = -mean[s] / std[s]
        for t in range(1, h):
            for s in range(n):
                row = h * n + (t - 1) * n + s
                matrix[row, t * n + s] = 1.0 / dstd[s]
                matrix[row, (t - 1) * n + s] = -1.0 / dstd[s]
        return matrix, offset

    def feature_space(self) -> gym.spaces.Box:
        return gym.spaces.Box(-np.inf, np.inf, (self.n_features,), np.float32)

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


def fit_scaling(
    env_id: str, history: int, seed: int, n_envs: int = 16, n_steps: int = 5000
) -> WindowScaling:
    """Statistics of the signals over ``n_envs`` seeded episodes of random scenarios (all
    classes, as training draws them), with no alarm raised (actions do not affect the plant)."""
    if history < 1:
        raise ValueError(f"history must be >= 1, got {history}")
    env = gym.make_vec(
        env_id, n_envs, vectorization_mode="vector_entry_point", max_episode_steps=n_steps
    )
    observation, _ = env.reset(seed=seed)
    samples = np.empty((n_steps, n_envs, observation.shape[1]), dtype=np.float64)
    samples[0] = observation
    actions = np.zeros(n_envs, dtype=np.int64)
    for k in range(1, n_steps):
        samples[k] = env.step(actions)[0]
    env.close()
    flat = samples.reshape(-1, samples.shape[2])
    diffs = np.diff(samples, axis=0).reshape(-1, samples.shape[2])
    return WindowScaling(
        history=history,
        mean=tuple(float(v) for v in flat.mean(axis=0)),
        std=tuple(float(max(v, MIN_STD)) for v in flat.std(axis=0)),
        diff_std=tuple(float(max(v, MIN_STD)) for v in diffs.std(axis=0)),
    )


class ScaledWindowVecEnv(VecEnvWrapper):
    """Presents ``A @ window + c`` (:meth:`WindowScaling.affine`) instead of the raw window,
    also in ``info["terminal_observation"]``."""

    def __init__(self, venv: VecEnv, scaling: WindowScaling) -> None:
        expected = scaling.history * scaling.n_signals
        if venv.observation_space.shape != (expected,):
            raise ValueError(
                f"the scaling is for windows of {scaling.history} x "
                f"{scaling.n_signals} = {expected} values; the env gives "
                f"{venv.observation_space.shape}"
            )
        self.scaling = scaling
        self._mean = np.asarray(scaling.mean, dtype=np.float32)
        self._inv_std = 1.0 / np.asarray(scaling.std, dtype=np.float32)
        self._inv_diff_std = 1.0 / np.asarray(scaling.diff_std, dtype=np.float32)
        super().__init__(venv, observation_space=scaling.feature_space())

    def transform(self, observation: np.ndarray) -> np.ndarray:
        """``A @ window + c`` for one window ``(D,)`` or a batch ``(B, D)``, elementwise
        (cheaper than the dense ``A``)."""
        batch = observation.reshape(-1, observation.shape[-1])
        window = batch.reshape(len(batch), self.scaling.history, -1)
        samples = (window - self._mean) * self._inv_std
        diffs = np.diff(window, axis=1) * self._inv_diff_std
        features = np.concatenate(
            [samples.reshape(len(batch), -1), diffs.reshape(len(batch), -1)], axis=1
        )
        return features.reshape(*observation.shape[:-1], -1)

    def reset(self) -> np.ndarray:
        return self.transform(self.venv.reset())

    def step_wait(self) -> VecEnvStepReturn:
        observation, rewards, dones, infos = self.venv.step_wait()
        for info in infos:
            if "terminal_observation" in info:
                info["terminal_observation"] = self.transform(info["terminal_observation"])
        return self.transform(observation), rewards, dones, infos


#: First linear layers that read the features, per algorithm (SB3 MlpPolicy state_dict keys).
FIRST_LAYERS = {
    "ppo": ("mlp_extractor.policy_net.0", "mlp_extractor.value_net.0"),
    "dqn": ("q_net.q_net.0", "q_net_target.q_net.0"),
}


def fold_scaling(
    state_dict: dict[str, torch.Tensor], algo: str, scaling: WindowScaling
) -> dict[str, torch.Tensor]:
    """The ``state_dict`` of the same policy on raw windows: every first layer ``(W, b)``
    becomes ``(W A, W c + b)``, computed in float64."""
    if algo not in FIRST_LAYERS:
        raise ValueError(f"unknown algo {algo!r}; allowed: {sorted(FIRST_LAYERS)}")
    matrix, offset = (torch.from_numpy(v) for v in scaling.affine())
    folded = dict(state_dict)
    for layer in FIRST_LAYERS[algo]:
        weight = state_dict[f"{layer}.weight"].double()
        bias = state_dict[f"{layer}.bias"].double()
        if weight.shape[1] != matrix.shape[0]:
            raise ValueError(
                f"{layer} reads {weight.shape[1]} inputs, the scaling makes "
                f"{matrix.shape[0]} features"
            )
        folded[f"{layer}.weight"] = (weight @ matrix).to(state_dict[f"{layer}.weight"].dtype)
        folded[f"{layer}.bias"] = (weight @ offset + bias).to(state_dict[f"{layer}.bias"].dtype)
    return folded
