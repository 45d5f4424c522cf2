"""Sleeps forever: in predict at step 2 (``in_predict``) or while loading (``in_factory``)."""

import time

import numpy as np


class Sleeper:
    def __init__(self) -> None:
        self.calls = 0

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        self.calls += 1
        if self.calls == 3:
            while True:
                time.sleep(3600)
        return np.zeros(len(observation), dtype=np.int64), state


def in_predict(env_id, observation_space, action_space):
    return Sleeper()


def in_factory(env_id, observation_space, action_space):
    while True:
        time.sleep(3600)
