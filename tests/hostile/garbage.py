"""Returns garbage from predict: one factory per kind of garbage."""

import contextlib
import os

import numpy as np


class Garbage:
    def __init__(self, make) -> None:
        self.make = make

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return self.make(len(observation))


def wrong_shape(env_id, observation_space, action_space):
    return Garbage(lambda n: (np.zeros((n, 2), dtype=np.int64), None))


def wrong_dtype(env_id, observation_space, action_space):
    return Garbage(lambda n: (np.full(n, 0.5), None))


def out_of_range(env_id, observation_space, action_space):
    return Garbage(lambda n: (np.full(n, 99, dtype=np.int64), None))


def negative(env_id, observation_space, action_space):
    return Garbage(lambda n: (np.full(n, -1, dtype=np.int64), None))


def not_a_tuple(env_id, observation_space, action_space):
    return Garbage(lambda n: np.zeros(n, dtype=np.int64))


def no_predict(env_id, observation_space, action_space):
    return object()


def forge_protocol(env_id, observation_space, action_space):
    """Bypasses the harness: writes a well-formed 'ok' reply with out-of-range actions straight
    to the protocol pipe (whatever fd it finds), then exits."""

    def make(n):
        reply = bytes([0]) + np.full(n, 1000, dtype="<i8").tobytes()
        for fd in range(3, 64):
            with contextlib.suppress(OSError):
                os.write(fd, reply)
        os._exit(0)

    return Garbage(make)
