"""Raises: in predict at step 3, in the factory, at import, or exits the process."""

import os

import numpy as np


class Raiser:
    def __init__(self) -> None:
        self.calls = 0

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        self.calls += 1
        if self.calls == 4:
            raise ValueError("boom at the fourth call")
        return np.zeros(len(observation), dtype=np.int64), state


def in_predict(env_id, observation_space, action_space):
    return Raiser()


def in_factory(env_id, observation_space, action_space):
    raise RuntimeError("the factory refuses")


def hard_exit(env_id, observation_space, action_space):
    class Exiter:
        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            os._exit(3)

    return Exiter()


def segfault(env_id, observation_space, action_space):
    import ctypes

    class Crasher:
        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            ctypes.string_at(0)

    return Crasher()
