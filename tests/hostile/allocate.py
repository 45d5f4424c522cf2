"""Allocates memory without bound inside predict."""

import numpy as np


class Hog:
    def __init__(self) -> None:
        self.blocks = []

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        while True:
            self.blocks.append(np.ones(64 * 1024 * 1024 // 8))  # 64 MiB, touched


def factory(env_id, observation_space, action_space):
    return Hog()
