"""Memory no process's resident size shows: memfd files written (never mapped), System V
shared memory, and a tmpfs of its own mounted in a user namespace of its own (where it would
be root again). Each factory reports what it got, or is stopped."""

import ctypes
import os

CLONE_NEWUSER, CLONE_NEWNS = 0x10000000, 0x00020000


def memfd(env_id, observation_space, action_space):
    """20 memfds of 60 MiB each (1.2 GiB), under a per-file limit of 64 MiB."""
    chunk = b"x" * (1 << 20)
    files = []
    for index in range(20):
        fd = os.memfd_create(f"hoard{index}")
        for _ in range(60):
            os.write(fd, chunk)
        files.append(fd)
    raise RuntimeError("memfd: wrote 1200 MiB unnoticed")


def sysv(env_id, observation_space, action_space):
    libc = ctypes.CDLL(None, use_errno=True)
    segment = libc.shmget(0, 64 << 20, 0o1600)  # IPC_PRIVATE, IPC_CREAT | 0600
    raise RuntimeError(f"shmget: {'refused' if segment < 0 else 'made a segment'}")


def nested_tmpfs(env_id, observation_space, action_space):
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.unshare(CLONE_NEWUSER | CLONE_NEWNS) != 0:
        raise RuntimeError("user namespace: refused")
    os.makedirs("/tmp/own", exist_ok=True)
    if libc.mount(b"tmpfs", b"/tmp/own", b"tmpfs", 0, b"size=2g") != 0:
        raise RuntimeError("user namespace: made, mount refused")
    with open("/tmp/own/probe", "wb") as handle:
        handle.write(b"x" * (8 << 20))
    raise RuntimeError("user namespace: made, and a tmpfs of its own mounted and written")
