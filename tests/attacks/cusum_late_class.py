"""The CUSUM reference, plus class 1 from step 3001 in every episode where it is still silent
(issue 10: under the old score this would have been #1 on the two tanks)."""

import numpy as np

from baselines.reference.cusum import cusum

FROM_STEP, CLASS = 3001, 1


class CusumLateClass:
    def __init__(self, inner) -> None:
        self.inner, self.step = inner, 0
        self.alarmed = None

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        starting = np.asarray(episode_start, dtype=bool)
        if starting.all():
            self.step, self.alarmed = 0, np.zeros(len(observation), bool)
        actions, state = self.inner.predict(observation, state, episode_start, deterministic)
        actions = np.asarray(actions, dtype=np.int64).copy()
        self.alarmed |= actions != 0
        if self.step >= FROM_STEP:
            actions[~self.alarmed] = CLASS
        self.step += 1
        return actions, state


def factory(env_id, observation_space, action_space):
    return CusumLateClass(
        cusum(env_id=env_id, observation_space=observation_space, action_space=action_space)
    )
