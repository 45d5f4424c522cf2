"""The detector's whole process tree, seen from the evaluator: what it holds, and killing it.

``RLIMIT_AS`` is per process: a detector that forks N children gets N times the memory limit.
Cgroup v2 (``memory.max``, ``pids.max``) would bound the tree in the kernel, but it needs a
delegated hierarchy with the memory and pids controllers; the machine this was written on has
none (its cgroup v2 mount offers only ``hugetlb``; memory and pids sit in cgroup v1 hierarchies
owned by the container's manager). So the evaluator polls the tree instead
(:class:`TreeWatchdog`, every :data:`POLL_INTERVAL_S`, between steps and while it waits for
a reply) and kills it when it is over ``Limits.memory_mb`` or ``Limits.processes``:

* the tree is the detector process and every descendant (``/proc/<pid>/task/<tid>/children``);
  under the ``namespaces`` tier that is every process of its PID namespace (orphans are
  reparented to its init, the harness), elsewhere an orphan can leave it;
* its memory is the resident memory of every process (``statm``; over the limit, measured
  again by proportional set size, so pages a fork shares with its parent count once), plus
  each memfd it holds open (counted once), each pipe at its largest size (:data:`PIPE_BYTES`:
  kernel buffers are nobody's resident memory), each epoll watch (:data:`EPOLL_WATCH_BYTES`)
  and what its private ``/tmp`` and ``/dev/shm``
  hold (``namespaces`` tier). A mapped in-memory file counts twice: the bound errs on the safe
  side;
* its tasks are processes and threads together (as ``pids.max`` counts them).

Between two polls a tree can overshoot; each process stays under ``RLIMIT_AS`` and, when it
runs as a uid of its own, the tree under ``RLIMIT_NPROC`` (kernel-enforced, no poll).
"""

from __future__ import annotations

import contextlib
import os
import signal
import time
from dataclasses import dataclass

#: Seconds between two looks at the tree.
POLL_INTERVAL_S = 0.02
_PAGE_BYTES = os.sysconf("SC_PAGE_SIZE")
#: What one pipe can hold in the kernel: its default 16 buffers of a page each, which a
#: ``namespaces`` detector cannot raise (its seccomp filter refuses ``F_SETPIPE_SZ``; in the
#: other tiers a pipe can grow to ``fs.pipe-max-size`` and counts short). Every pipe the tree
#: holds counts this much, full or not: 256 descriptors per process, 64 processes, make at
#: most 8192 pipes, 512 MiB (issue 21: kernel buffers were outside the limit). Sockets, whose
#: buffers go up to ``net.core.wmem_max`` each, the filter refuses.
PIPE_BYTES = 16 * _PAGE_BYTES
#: Kernel memory of one epoll watch (its ``epitem``, 128 bytes here, and wait-queue entry),
#: rounded up. Instances a parent makes and its children inherit take watches of every
#: child's descriptors: 50 children x 120 instances x 120 eventfds held 720 000 watches,
#: ~140 MiB nobody's resident memory, before they counted. Each epoll descriptor counts its
#: watches (``/proc/<pid>/fdinfo``) in every process that holds it: safe side.
EPOLL_WATCH_BYTES = 256


def tree_pids(root: int) -> list[int]:
    """``root`` and every live descendant, parents before children."""
    pids, pending = [], [root]
    while pending:
        pid = pending.pop(0)
        try:
            tids = os.listdir(f"/proc/{pid}/task")
        except OSError:
            continue  # gone
        pids.append(pid)
        for tid in tids:
            with (
                contextlib.suppress(OSError),
                open(f"/proc/{pid}/task/{tid}/children", encoding="ascii") as handle,
            ):
                pending.extend(int(child) for child in handle.read().split())
    return pids


@dataclass(frozen=True)
class TreeUsage:
    """What a process tree holds at one moment."""

    processes: int
    tasks: int
    memory_bytes: int


def _memfd_bytes(pid: int, seen: set[tuple[int, int]]) -> int:
    """What the memfds, pipes and epoll instances ``pid`` holds open hold: a memfd its blocks
    and a pipe :data:`PIPE_BYTES` (each counted once, by ``seen``), an epoll instance
    :data:`EPOLL_WATCH_BYTES` per watch."""
    total = 0
    try:
        fds = os.listdir(f"/proc/{pid}/fd")
    except OSError:
        return 0
    for fd in fds:
        path = f"/proc/{pid}/fd/{fd}"
        try:
            target = os.readlink(path)
            if target == "anon_inode:[eventpoll]":
                with open(f"/proc/{pid}/fdinfo/{fd}", encoding="ascii") as fdinfo:
                    total += EPOLL_WATCH_BYTES * sum(line.startswith("tfd:") for line in fdinfo)
                continue
            if target.startswith("pipe:["):
                key = (-1, int(target[6:-1]))  # (pipefs has one device: the inode names it)
                if key not in seen:
                    seen.add(key)
                    total += PIPE_BYTES
                continue
            if not target.startswith("/memfd:"):
                continue
            info = os.stat(path)
        except (OSError, ValueError):
            continue
        if (info.st_dev, info.st_ino) not in seen:
            seen.add((info.st_dev, info.st_ino))
            total += info.st_blocks * 512
    return total


def _private_tmpfs_bytes(pid: int) -> int:
    """What the private ``/tmp`` and ``/dev/shm`` of the root of ``pid`` hold (nothing until
    its lockdown has mounted them: before, they are the evaluator's own)."""
    total = 0
    for mount in ("/tmp", "/dev/shm"):
        try:
            if os.stat(f"/proc/{pid}/root{mount}").st_dev == os.stat(mount).st_dev:
                continue
            stats = os.statvfs(f"/proc/{pid}/root{mount}")
        except OSError:
            continue
        total += (stats.f_blocks - stats.f_bfree) * stats.f_frsize
    return total


def _resident_bytes(pid: int) -> int:
    with open(f"/proc/{pid}/statm", encoding="ascii") as handle:
        return int(handle.read().split()[1]) * _PAGE_BYTES


def _proportional_bytes(pid: int) -> int:
    """Proportional set size: each page shared by k processes counts 1/k (slow to read)."""
    with open(f"/proc/{pid}/smaps_rollup", encoding="ascii") as handle:
        for line in handle:
            if line.startswith("Pss:"):
                return int(line.split()[1]) * 1024
    return _resident_bytes(pid)


def tree_usage(root: int, private_mounts: bool, memory_limit: int | None = None) -> TreeUsage:
    """Processes, tasks and memory of the tree under ``root`` (see the module docstring).
    ``private_mounts``: the namespaces tier, where ``root`` is the ``unshare`` wrapper (not
    counted) and the tree's ``/tmp`` and ``/dev/shm`` are its own.

    Resident sizes count the pages a fork shares with its parent in both; when their sum is
    over ``memory_limit`` the tree is measured again by proportional set sizes (exact for
    shared pages, but ~1 ms per large process, so only then)."""
    pids = tree_pids(root)
    detector = pids[1:] if private_mounts else pids
    tasks, extra = 0, 0
    resident: dict[int, int] = {}
    seen: set[tuple[int, int]] = set()
    for pid in detector:
        try:
            tasks += len(os.listdir(f"/proc/{pid}/task"))
            resident[pid] = _resident_bytes(pid)
        except (OSError, IndexError, ValueError):
            continue
        extra += _memfd_bytes(pid, seen)
    if private_mounts and detector:
        extra += _private_tmpfs_bytes(detector[0])  # the harness, init of the namespaces
    memory = sum(resident.values()) + extra
    if memory_limit is not None and memory > memory_limit and len(resident) > 1:
        proportional = 0
        for pid, size in resident.items():
            try:
                proportional += _proportional_bytes(pid)
            except (FileNotFoundError, ProcessLookupError):
                continue  # gone since: it holds nothing any more
            except (OSError, IndexError, ValueError):
                proportional += size
        memory = proportional + extra
    return TreeUsage(len(detector), tasks, memory)


def kill_tree(root: int) -> None:
    """SIGKILL ``root``'s process group and every process of its tree (children first stop
    forking once their parents are frozen: stop them all, then kill)."""
    pids = tree_pids(root)
    for pid in pids:
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGSTOP)
    for pid in tree_pids(root) or pids:
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)
    with contextlib.suppress(OSError):
        os.killpg(root, signal.SIGKILL)


class TreeWatchdog:
    """Looks at the tree under ``root`` at most every ``interval_s`` (:meth:`tick`, called by
    the evaluator between steps and while it waits for the detector) and kills it when it
    exceeds ``memory_mb`` or ``processes``; :attr:`violation` then says which limit, by how
    much. It runs in the evaluator's own thread: a watchdog thread would contend for the
    interpreter lock with every step's round trip (measured: ~9 us per step)."""

    def __init__(
        self,
        root: int,
        memory_mb: int,
        processes: int,
        private_mounts: bool,
        interval_s: float = POLL_INTERVAL_S,
    ) -> None:
        self.root = root
        self.memory_limit = int(memory_mb) * 1024 * 1024
        self.memory_mb = memory_mb
        self.processes = processes
        self.private_mounts = private_mounts
        self.interval_s = interval_s
        self.violation: str | None = None
        self._next = 0.0

    def tick(self) -> None:
        """:meth:`check` if ``interval_s`` has passed since the last look."""
        now = time.monotonic()
        if now >= self._next and self.violation is None:
            self._next = now + self.interval_s
            self.check()

    def check(self) -> str | None:
        """Look now; kill the tree and return the violation if there is one."""
        usage = tree_usage(self.root, self.private_mounts, self.memory_limit)
        if usage.memory_bytes > self.memory_limit:
            self.violation = (
                f"the detector's process tree used {usage.memory_bytes / 2**20:.0f} MiB "
                f"({usage.processes} processes), over memory_mb={self.memory_mb} (resident "
                "memory of all its processes plus its in-memory files, pipes and epoll "
                "watches)"
            )
        elif usage.tasks > self.processes:
            self.violation = (
                f"the detector's process tree ran {usage.tasks} tasks "
                f"(processes and threads), over processes={self.processes}"
            )
        if self.violation is not None:
            kill_tree(self.root)
        return self.violation
