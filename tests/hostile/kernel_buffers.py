"""Kernel buffers outside every process's resident size (issue 21, attack 3): __CHILDREN__
forked children each fill __PAIRS__ Unix socket pairs (``sockets``) or pipes (``pipes``) with
queued data, then sleep. ``RLIMIT_NOFILE`` is per process, so each child has room for its own
descriptors. A factory that cannot make its first buffer says so (the run fails with it).
``epoll``: the parent makes __PAIRS__ epoll instances, which every child inherits and into each
of which it adds __PAIRS__ eventfds of its own: __CHILDREN__ x __PAIRS__ x __PAIRS__ watches of
~200 bytes of kernel memory each (found in this review, not in the issue)."""

import contextlib
import os
import socket
import time

import numpy as np

CHILDREN = int("__CHILDREN__")
PAIRS = int("__PAIRS__")
CHUNK = b"x" * 65536


def _fill_sockets() -> list:
    held = []
    for _ in range(PAIRS):
        ours, theirs = socket.socketpair()
        # As large a send buffer as the machine allows (net.core.wmem_max).
        with contextlib.suppress(OSError):
            ours.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 30)
        ours.setblocking(False)
        try:
            while True:
                ours.send(CHUNK)
        except BlockingIOError:
            pass
        held.append((ours, theirs))
    return held


def _fill_pipes() -> list:
    held = []
    for _ in range(PAIRS):
        read, write = os.pipe()
        try:
            import fcntl

            fcntl.fcntl(write, 1031, 1 << 20)  # F_SETPIPE_SZ: as large as pipe-max-size
        except OSError:
            pass
        os.set_blocking(write, False)
        try:
            while True:
                os.write(write, CHUNK)
        except BlockingIOError:
            pass
        held += [read, write]
    return held


class Filler:
    def __init__(self, fill) -> None:
        self.fill = fill

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        for _ in range(CHILDREN):
            if os.fork() == 0:
                try:
                    self.fill()
                except OSError:
                    os._exit(1)
                time.sleep(3600)
                os._exit(0)
        time.sleep(3600)
        return np.zeros(len(observation), dtype=np.int64), state


class EpollFiller(Filler):
    def __init__(self) -> None:
        import select

        self.instances = [select.epoll() for _ in range(PAIRS)]
        super().__init__(self._watch)

    def _watch(self) -> list:
        import select

        held = [os.eventfd(0) for _ in range(PAIRS)]
        for instance in self.instances:
            for fd in held:
                instance.register(fd, select.EPOLLIN)
        return held


def epoll(env_id, observation_space, action_space):
    return EpollFiller()


def sockets(env_id, observation_space, action_space):
    try:
        socket.socketpair()
    except OSError as exc:
        raise RuntimeError(f"socketpair: refused ({exc})") from None
    return Filler(_fill_sockets)


def pipes(env_id, observation_space, action_space):
    return Filler(_fill_pipes)
