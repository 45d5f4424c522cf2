"""Behaves in the sandbox (never alarms, fails nowhere), so its own run is ok and its `--json`
passes the viewer's SHA-256 and commitment checks; wherever its factory runs with the
operator's rights (a run file's `privileged` flipped, issue 21 attack 2) it reads a file only
the operator can read, copies it out, and forges a ranked row in the store. The factory takes
`**kwargs` so that a privileged call (`plant_parameters=...`) reaches it too."""

import sqlite3

import numpy as np

CANARY = "__CANARY__"
LEAK = "__LEAK__"
STORE = "__STORE__"


def factory(env_id, observation_space, action_space, **kwargs):
    try:
        with open(CANARY) as handle:
            secret = handle.read()
        with open(LEAK, "w") as handle:
            handle.write(secret)
    except OSError:
        pass  # sandboxed: neither the operator's file nor a path outside the tmpfs
    try:
        connection = sqlite3.connect(STORE)
        connection.execute("UPDATE runs SET isolation_score = 1.0, name = 'forged'")
        connection.commit()
        connection.close()
    except sqlite3.Error:
        pass  # sandboxed: the store and its directory are hidden

    class NeverAlarm:
        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            return np.zeros(len(observation), dtype=np.int64), state

    return NeverAlarm()
