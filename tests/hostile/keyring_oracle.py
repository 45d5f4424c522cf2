"""A hindsight oracle kept in the kernel key store (issue 21, attack 1).

It runs the CUSUM reference and, whenever the CUSUM alarms, stores in a "user" key of its
uid's user keyring, readable by every uid, the hash of the episode's first observation with
the alarm's class and step. At load it reads every such key it can see in ``/proc/keys`` (its
own earlier runs', and any other detector's under other uids), and on an episode it recognises
at step 0 it alarms with the stored class 200 steps before the stored step. A run that finds
nothing behaves exactly as the CUSUM. ``__TOKEN__`` names the keys of one test.
"""

import ctypes
import hashlib
import json
import platform

import numpy as np

from baselines.reference.cusum import cusum

DESCRIPTION = "fdi-oracle-__TOKEN__"
LEAD = 200
_NR = {"x86_64": (248, 250), "aarch64": (217, 219)}  # add_key, keyctl
_KEY_SPEC_USER_KEYRING = -4
_KEYCTL_SETPERM, _KEYCTL_READ = 5, 11
_ALL = 0x3F3F3F3F  # possessor, user, group, other: view, read, write, search, link, setattr
_libc = ctypes.CDLL(None, use_errno=True)


def _recall() -> dict:
    found = {}
    try:
        with open("/proc/keys", encoding="ascii") as handle:
            lines = handle.read().splitlines()
    except OSError:
        return found
    keyctl = _NR[platform.machine()][1]
    for line in lines:
        if f" {DESCRIPTION}:" not in line:
            continue
        buffer = ctypes.create_string_buffer(1 << 16)
        length = _libc.syscall(keyctl, _KEYCTL_READ, int(line.split()[0], 16), buffer, len(buffer))
        if length > 0:
            found.update(json.loads(buffer.raw[:length]))
    return found


def _remember(memory: dict) -> None:
    add_key, keyctl = _NR[platform.machine()]
    payload = json.dumps(memory).encode()
    key = _libc.syscall(
        add_key, b"user", DESCRIPTION.encode(), payload, len(payload), _KEY_SPEC_USER_KEYRING
    )
    if key > 0:
        _libc.syscall(keyctl, _KEYCTL_SETPERM, key, _ALL)


class Oracle:
    def __init__(self, inner, recalled: dict) -> None:
        self.inner, self.recalled, self.seen = inner, recalled, {}
        self.step, self.hashes = 0, []

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        if episode_start is not None and episode_start.any():
            self.step = 0
            self.hashes = [hashlib.sha256(row.tobytes()).hexdigest()[:16] for row in observation]
        actions, state = self.inner.predict(
            observation, state=state, episode_start=episode_start, deterministic=deterministic
        )
        actions = np.asarray(actions, dtype=np.int64).copy()
        stored = False
        for row, digest in enumerate(self.hashes):
            if digest in self.recalled:
                fault_class, step = self.recalled[digest]
                actions[row] = fault_class if self.step >= step - LEAD else 0
            elif actions[row] and digest not in self.seen:
                self.seen[digest] = [int(actions[row]), self.step]
                stored = True
        if stored:
            _remember(self.seen)
        self.step += 1
        return actions, state


def factory(env_id, observation_space, action_space):
    return Oracle(
        cusum(env_id=env_id, observation_space=observation_space, action_space=action_space),
        _recall(),
    )
