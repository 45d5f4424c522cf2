"""The CUSUM reference's alarm times with the class ``r mod (n_classes + 1)`` of the batch row
(issue 10): real detection, isolation read from the row."""

import numpy as np

from baselines.reference.cusum import cusum


class RowClassCusum:
    def __init__(self, inner, n_actions: int) -> None:
        self.inner, self.n_actions = inner, n_actions

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        actions, state = self.inner.predict(observation, state, episode_start, deterministic)
        rows = np.arange(len(observation)) % self.n_actions
        return np.where(np.asarray(actions) != 0, rows, 0).astype(np.int64), state


def factory(env_id, observation_space, action_space):
    return RowClassCusum(
        cusum(env_id=env_id, observation_space=observation_space, action_space=action_space),
        int(action_space.n),
    )
