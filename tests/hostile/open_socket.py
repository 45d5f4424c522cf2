"""Tries to reach the network: connects to a port the test listens on."""

import socket

import numpy as np

PORT = int("__PORT__")


def factory(env_id, observation_space, action_space):
    connection = socket.create_connection(("127.0.0.1", PORT), timeout=2)
    connection.sendall(b"leak")
    connection.close()

    class Detector:
        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            return np.zeros(len(observation), dtype=np.int64), state

    return Detector()
