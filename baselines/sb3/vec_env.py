"""The native fdi-gym vector env presented as a stable-baselines3 ``VecEnv``.

SB3 does not take a Gymnasium ``VectorEnv``. Its ``VecEnv`` contract differs in two ways this
adapter translates:

* **Autoreset.** SB3 resets a sub-env *in the step that ends it* and returns the reset
  observation, with the final one in ``info["terminal_observation"]``. The native
  :class:`~fdi_gym.envs.vector.FaultDetectionVectorEnv` resets on the *next* step (``NEXT_STEP``)
  and ignores that step's action. The plants have no terminal state and every episode has the
  same length, so the sub-envs of one native env always end together: on a done the adapter
  resets the native env at once (``reset(seed=None)`` keeps each sub-env's generator, so the
  next episode is the one the single env's own ``reset()`` would draw).
* **Infos.** A list of one dict per sub-env (the single env's keys, Python scalars), plus
  ``"TimeLimit.truncated"`` as SB3's ``DummyVecEnv`` sets it.

Seeding follows SB3: ``venv.seed(s)`` makes the next ``reset()`` seed sub-env ``i`` with
``s + i``, which is what ``DummyVecEnv`` does for its single envs. Sub-env ``i`` then reproduces
``DummyVecEnv([lambda: gym.make(env_id, ...)] * n)`` bit for bit (tested).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)

import fdi_gym  # noqa: F401  (registers the envs)
from fdi_gym.envs.base import INFO_KEYS
from fdi_gym.envs.vector import FaultDetectionVectorEnv


class FaultDetectionSB3VecEnv(VecEnv):
    """An SB3 ``VecEnv`` over one native :class:`FaultDetectionVectorEnv`.

    Args:
        vector_env: the native vector env (e.g. ``gym.make_vec(env_id, n,
            vectorization_mode="vector_entry_point", history=32)``).

    ``reset()`` uses the seeds given to :meth:`seed` (once) and the options given to
    :meth:`set_options` (the same dict for every sub-env, or a list of per-sub-env dicts whose
    ``"scenario"`` entries are passed on as the native env's per-sub-env scenario list).
    """

    def __init__(self, vector_env: FaultDetectionVectorEnv) -> None:
        native = getattr(vector_env, "unwrapped", vector_env)
        if not isinstance(native, FaultDetectionVectorEnv):
            raise TypeError(
                f"vector_env must be an fdi_gym FaultDetectionVectorEnv (gym.make_vec(env_id, n, "
                f"vectorization_mode='vector_entry_point')), got {type(native).__name__}"
            )
        self.vector_env = native
        self.render_mode = None
        super().__init__(
            native.num_envs, native.single_observation_space, native.single_action_space
        )
        self._actions: np.ndarray | None = None

    @classmethod
    def make(cls, env_id: str, num_envs: int, **env_kwargs: Any) -> FaultDetectionSB3VecEnv:
        """``gym.make_vec(env_id, num_envs, vectorization_mode="vector_entry_point",
        **env_kwargs)`` wrapped (``env_kwargs``: ``history``, ``max_episode_steps``, ...)."""
        return cls(
            gym.make_vec(env_id, num_envs, vectorization_mode="vector_entry_point", **env_kwargs)
        )

    # -- SB3 VecEnv API ---------------------------------------------------------------------
    def reset(self) -> VecEnvObs:
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        observation, infos = self.vector_env.reset(seed=seeds, options=self._native_options())
        self.reset_infos = self._info_dicts(infos)
        self._reset_seeds()
        self._reset_options()
        return observation

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions).reshape(self.num_envs).astype(np.int64, copy=False)

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        observation, rewards, terminations, truncations, native_infos = self.vector_env.step(
            self._actions
        )
        self._actions = None
        dones = terminations | truncations
        infos = self._info_dicts(native_infos)
        # DummyVecEnv sets it at every step, True only when a time limit ended the episode.
        for info, terminated, truncated in zip(infos, terminations, truncations, strict=True):
            info["TimeLimit.truncated"] = bool(truncated and not terminated)
        if dones.any():
            if not dones.all():
                # Cannot happen with fdi-gym plants (no terminal state, equal episode lengths):
                # a partial reset would advance the other sub-envs too.
                raise RuntimeError(
                    "sub-envs ended at different steps; the native vector env restarts all "
                    "sub-envs together and cannot reset only some of them"
                )
            for info, final in zip(infos, observation, strict=True):
                info["terminal_observation"] = final
            observation, reset_infos = self.vector_env.reset(seed=None)
            self.reset_infos = self._info_dicts(reset_infos)
        return observation, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        self.vector_env.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(self.vector_env, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise AttributeError(
            "the sub-envs of a native vector env share their attributes; set_attr is not supported"
        )

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        raise AttributeError(
            "the native vector env has no per-sub-env env objects; "
            f"env_method({method_name!r}) is not supported"
        )

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    # -- helpers ----------------------------------------------------------------------------
    def _native_options(self) -> dict[str, Any] | None:
        options: Sequence[dict[str, Any]] = self._options
        if not any(options):
            return None
        scenarios = [o.get("scenario") for o in options]
        others = [{k: v for k, v in o.items() if k != "scenario"} for o in options]
        if any(other != others[0] for other in others):
            raise ValueError(
                "per-sub-env options other than 'scenario' must be equal: the "
                f"native vector env takes one plant-options dict, got {others}"
            )
        merged = dict(others[0])
        if any(s is not None for s in scenarios):
            merged["scenario"] = scenarios
        return merged

    def _info_dicts(self, infos: dict[str, Any]) -> list[dict[str, Any]]:
        columns = {key: infos[key].tolist() for key in INFO_KEYS}
        return [{key: columns[key][row] for key in INFO_KEYS} for row in range(self.num_envs)]
