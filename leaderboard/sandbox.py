"""Isolation of the detector process: namespaces, a root file system of its own, an
unprivileged uid, no capabilities, resource limits.

Isolation tiers, strongest first (the evaluator uses the strongest one that works here, prints
it and records it with every run):

``namespaces``
    The detector runs under ``unshare --net --pid --ipc --mount --fork --kill-child
    --mount-proc`` (plus ``--user --map-root-user`` when the evaluator is not root). Before any
    submitted code is loaded the harness (:func:`lockdown`) builds a new root file system on an
    empty tmpfs and ``pivot_root``\\ s into it. The new root holds, read-only and ``nodev``,
    only the system directories (:data:`SYSTEM_PATHS`), the interpreter with its packages and
    the repository's packages (:data:`REPO_PACKAGES`, not the rest of the repository); a fresh
    ``/dev`` with :data:`DEVICES` only; the PID namespace's ``/proc`` (read-only); and a private
    writable tmpfs on ``/tmp`` and ``/dev/shm``. Every other file of the machine -- home
    directories, the store, the test secret, the repository's other files, block devices -- is
    not in it. Hidden paths that fall inside a kept directory (the store, its directory, the
    secret; :func:`lockdown`'s ``hide_*``) are covered. The IPC namespace gets no System V or
    POSIX message queues, shared memory or semaphore sets (their memory would escape the
    accounting below). When the evaluator is root, the detector then switches to a uid and gid
    of its own (:data:`DETECTOR_UID_BASE` + the pid of its ``unshare``: unique while it runs,
    owner of nothing on the machine), which also bounds its tasks (``RLIMIT_NPROC``); it drops
    every capability (bounding set included), sets ``no_new_privs`` and loads a seccomp
    allowlist (:data:`ALLOWED_SYSCALLS`). The machine-wide files of ``/proc``
    (:data:`PROC_MASKED`: keys, locks) are covered.
``netns``
    ``unshare --net`` only (when mount namespaces are not available): no network; the store is
    only protected by being opened in the evaluator alone and by file permissions.
``process``
    A plain child process: the evaluator still owns envs, seeds and ground truth, and the limits
    below hold, but the process runs as the evaluator's user. Fine for your own code; not a
    sandbox for untrusted submissions.

In every tier: the detector sees only observations and episode starts over a pipe (see
:mod:`leaderboard.protocol`), its environment is scrubbed (no secret, no store path), it starts in
an empty working directory, ``RLIMIT_AS`` caps each of its processes, ``RLIMIT_FSIZE`` its file
writes, and the evaluator enforces the time limits and the limits of the whole process tree
(:mod:`leaderboard.process_tree`) by killing it.
"""

from __future__ import annotations

import ctypes
import functools
import json
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

TIERS = ("namespaces", "netns", "process")
#: The device nodes of the detector's ``/dev`` (a fresh tmpfs): nothing else.
DEVICES = ("null", "zero", "full", "random", "urandom")
#: System directories the detector process sees, read-only (when they exist; symlinks such
#: as a merged-usr ``/lib`` are recreated as symlinks). ``/etc`` holds the dynamic loader's
#: cache and the locale set-up; ``/sys/devices/system/cpu`` the CPU topology numerical
#: libraries read.
SYSTEM_PATHS = (
    "/usr",
    "/bin",
    "/sbin",
    "/lib",
    "/lib32",
    "/lib64",
    "/libx32",
    "/etc",
    "/sys/devices/system/cpu",
)
REPO_ROOT = Path(__file__).resolve().parent.parent
#: The repository's Python packages (pyproject's ``[tool.setuptools.packages.find] include``,
#: tested): the only part of the repository the detector process sees, so that files an
#: operator keeps in the checkout (run JSONs, stores) stay out of its reach.
REPO_PACKAGES = ("fdi_gym", "baselines", "leaderboard")
#: The detector's uid and gid when the evaluator is root: this plus the pid of its
#: ``unshare`` process (below 2**22), far above any real or container-mapped account.
DETECTOR_UID_BASE = 2_000_000_000
#: Sizes of the detector's writable tmpfs mounts, MiB (they count towards ``memory_mb``).
SCRATCH_MB = 256
SHM_MB = 64
#: Most open file descriptors of a detector process (``RLIMIT_NOFILE``). Kernel buffers of
#: pipes are nobody's resident memory: the tree's memory counts each pipe it holds at its
#: largest size (:mod:`leaderboard.process_tree`), and the seccomp filter refuses sockets and
#: growing a pipe. A detector with torch loaded holds 7.
OPEN_FILES = 256

_MS_RDONLY = 1
_MS_NOSUID = 2
_MS_NODEV = 4
_MS_NOEXEC = 8
_MS_REMOUNT = 32
_MS_BIND = 4096
_MS_REC = 16384
_MS_PRIVATE = 1 << 18
_MS_NOATIME = 1024
_MS_NODIRATIME = 2048
_MS_RELATIME = 1 << 21
_MS_STRICTATIME = 1 << 24
_MNT_DETACH = 2
# Flags of a mount that a remount must keep: in a user namespace they are locked, and a
# remount that drops one is refused.
_KEPT_MOUNT_FLAGS = (
    ("nosuid", _MS_NOSUID),
    ("nodev", _MS_NODEV),
    ("noexec", _MS_NOEXEC),
    ("noatime", _MS_NOATIME),
    ("nodiratime", _MS_NODIRATIME),
    ("relatime", _MS_RELATIME),
    ("strictatime", _MS_STRICTATIME),
)
_PR_CAPBSET_DROP = 24
_PR_SET_NO_NEW_PRIVS = 38
_LINUX_CAPABILITY_VERSION_3 = 0x20080522
#: pivot_root(2) has no libc wrapper: its syscall number per architecture.
_SYS_PIVOT_ROOT = {"x86_64": 155, "aarch64": 41, "riscv64": 41, "ppc64le": 203, "s390x": 217}
#: Seccomp: the audit arch of each architecture the filter supports (its syscall numbers:
#: :mod:`leaderboard.syscalls`).
_AUDIT_ARCH = {"x86_64": 0xC000003E, "aarch64": 0xC00000B7}
_CLONE_NEWUSER = 0x10000000
_PR_SET_SECCOMP = 22
_SECCOMP_MODE_FILTER = 2
#: IPC namespace limits set to zero: no System V shared memory, message queues or semaphore
#: sets, no POSIX message queues (POSIX shared memory and semaphores live on /dev/shm).
#: Files of the PID namespace's ``/proc`` that show the whole machine's kernel objects (not
#: namespaced): covered with an unreadable empty file. ``keys``/``key-users``: every key and
#: every uid holding keys; ``locks``: every file lock on the machine (the store's included);
#: the timer list and the scheduler's debug view name other processes.
PROC_MASKED = ("keys", "key-users", "locks", "timer_list", "sched_debug")
_IPC_SYSCTLS = (
    ("kernel/shmmni", "0"),
    ("kernel/msgmni", "0"),
    ("kernel/sem", "0 0 0 0"),
    ("fs/mqueue/queues_max", "0"),
)


@dataclass(frozen=True)
class Limits:
    """Resource limits of one detector (its whole process tree).

    Attributes:
        step_timeout_s: wall time for one ``predict`` call, per
            ``leaderboard.chunk.LIMIT_EPISODES`` episodes of the batch.
        load_timeout_s: wall time to start the process and build the detector.
        run_timeout_s: total wall time the detector may spend in ``predict`` over the run,
            per ``LIMIT_EPISODES`` episodes of the batch.
        memory_mb: memory of the detector's whole process tree, MiB: resident memory of all
            its processes plus its in-memory files (memfd, the private ``/tmp`` and
            ``/dev/shm``), pipes and epoll watches; also each process's address space
            (``RLIMIT_AS``).
        file_size_mb: largest file the process may write (``RLIMIT_FSIZE``), MiB.
        processes: most tasks (processes and threads together) of the process tree.
    """

    step_timeout_s: float = 5.0
    load_timeout_s: float = 120.0
    run_timeout_s: float = 3600.0
    memory_mb: int = 4096
    file_size_mb: int = 64
    processes: int = 64

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not value > 0:
                raise ValueError(f"Limits.{name} must be > 0, got {value!r}")

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


class LockdownError(RuntimeError):
    """The sandbox could not be set up as the tier promises."""


# -- evaluator side ---------------------------------------------------------------------------
def tier_command(tier: str) -> list[str]:
    """The command prefix that starts a detector process in ``tier``."""
    if tier not in TIERS:
        raise ValueError(f"unknown isolation tier {tier!r}; allowed: {TIERS}")
    if tier == "process":
        return []
    unshare = shutil.which("unshare")
    if unshare is None:
        raise LockdownError("unshare(1) not found")
    user = [] if os.geteuid() == 0 else ["--user", "--map-root-user"]
    if tier == "netns":
        return [unshare, *user, "--net"]
    return [
        unshare,
        *user,
        "--net",
        "--pid",
        "--ipc",
        "--mount",
        "--fork",
        "--kill-child",
        "--mount-proc",
    ]


def detector_uid(tier: str, unshare_pid: int) -> int | None:
    """The uid (= gid) the detector switches to, or None where it keeps the evaluator's: only
    a root evaluator can give it one of its own, and only the namespaces tier sets it up."""
    if tier != "namespaces" or os.geteuid() != 0:
        return None
    return DETECTOR_UID_BASE + unshare_pid


def harness_command(code: str) -> list[str]:
    """The detector interpreter running ``code``: isolated mode (no PYTHONPATH, no working
    directory on sys.path), importing this very copy of the repository first. The detector
    process (:func:`leaderboard.chunk.child_command`) and the probes here run in it."""
    return [
        sys.executable,
        "-I",
        "-c",
        f"import sys; sys.path.insert(0, {str(REPO_ROOT)!r}); {code}",
    ]


_PROBED: dict[str, str] = {}


def strongest_tier() -> tuple[str, str]:
    """``(tier, note)``: the strongest tier that works on this machine (probed once)."""
    if "tier" in _PROBED:
        return _PROBED["tier"], _PROBED["note"]
    notes = []
    for tier in TIERS[:-1]:
        workdir = tempfile.mkdtemp(prefix="fdi-probe-")
        try:
            uid = detector_uid(tier, os.getpid())
            command = [
                *tier_command(tier),
                *harness_command(
                    f"from leaderboard.sandbox import probe; probe({tier!r}, {uid!r})"
                ),
            ]
            done = subprocess.run(
                command,
                capture_output=True,
                timeout=60,
                text=True,
                cwd=workdir,
                env=child_environment(workdir),
            )
        except (LockdownError, OSError, subprocess.TimeoutExpired) as exc:
            notes.append(f"{tier}: {exc}")
            continue
        finally:
            shutil.rmtree(workdir, ignore_errors=True)
        if done.returncode == 0 and done.stdout.strip() == "isolated":
            _PROBED.update(tier=tier, note="; ".join(notes))
            return tier, _PROBED["note"]
        notes.append(f"{tier}: {(done.stderr or done.stdout).strip().splitlines()[-1:]}")
    _PROBED.update(tier="process", note="; ".join(notes))
    return "process", _PROBED["note"]


@functools.lru_cache(maxsize=1)
def detector_paths() -> dict[str, list[str]]:
    """What the detector interpreter reads, asked of it once: ``{"sys_path": its sys.path
    (absolute directories), "keep": the real paths its lockdown keeps}``. The evaluator finds
    module specs on that ``sys_path`` (not its own, which may hold the working directory)."""
    done = subprocess.run(
        harness_command(
            "import json; from leaderboard.sandbox import paths_to_keep; "
            "print(json.dumps({'sys_path': sys.path, 'keep': paths_to_keep()}))"
        ),
        capture_output=True,
        text=True,
        timeout=60,
        cwd="/",
        env=child_environment("/"),
        check=True,
    )
    found = json.loads(done.stdout)
    found["sys_path"] = [p for p in found["sys_path"] if os.path.isabs(p) and os.path.isdir(p)]
    return found


def cover_conflict(directory: str, keep: list[str]) -> str | None:
    """Why ``directory`` cannot be hidden from the detector by covering it with an empty
    tmpfs (it is, or holds, a path the detector keeps), or None: it is out of the detector's
    view, or it can be covered."""
    directory = os.path.realpath(directory)
    if not any(_is_within(directory, k) for k in keep):
        return None  # not in the detector's root file system at all
    inside = [k for k in keep if _is_within(k, directory)]
    if inside:
        return f"it holds {inside[0]}, which the detector process must read"
    return None


def paths_to_cover(paths: list[str], keep: list[str]) -> list[str]:
    """The real paths among ``paths`` that a kept directory brings into the detector's root
    (only those need covering: :func:`lockdown`'s ``hide_*``). The rest is not in its root at
    all, and is not sent to it: a detector needs no host path (issue 21)."""
    real = (os.path.realpath(p) for p in paths)
    return sorted({p for p in real if any(_is_within(p, k) for k in keep)})


def child_environment(workdir: str) -> dict[str, str]:
    """The scrubbed environment of a detector process (nothing of the evaluator's)."""
    return {
        "PATH": "/usr/local/bin:/usr/bin:/bin",
        "HOME": workdir,
        "TMPDIR": workdir,
        "LANG": "C.UTF-8",
        # One thread per detector: the evaluator runs several in parallel, and thread-count
        # dependent float reductions would break run-to-run reproducibility.
        "OMP_NUM_THREADS": "1",
        "MKL_NUM_THREADS": "1",
        "OPENBLAS_NUM_THREADS": "1",
        # The repository is read-only to the detector: numba (if the plants use it) caches
        # its compiled code in the private, writable temp dir instead.
        "NUMBA_CACHE_DIR": os.path.join(workdir, "numba-cache"),
    }


# -- detector side ----------------------------------------------------------------------------
def _libc() -> ctypes.CDLL:
    return ctypes.CDLL(None, use_errno=True)


def _mount(
    libc: ctypes.CDLL,
    source: str | None,
    target: str,
    fstype: str | None,
    flags: int,
    data: str | None = None,
) -> None:
    result = libc.mount(
        source.encode() if source else None,
        target.encode(),
        fstype.encode() if fstype else None,
        ctypes.c_ulong(flags),
        data.encode() if data else None,
    )
    if result != 0:
        errno = ctypes.get_errno()
        raise LockdownError(f"mount {target!r} failed: {os.strerror(errno)}")


def _mount_points() -> list[tuple[str, set[str]]]:
    points = []
    with open("/proc/self/mountinfo", encoding="utf-8") as handle:
        for line in handle:
            parts = line.split()
            # Paths escape blanks etc. as octal (e.g. "\040").
            path = parts[4].encode().decode("unicode_escape")
            points.append((path, set(parts[5].split(","))))
    return points


def _is_within(path: str, root: str) -> bool:
    return path == root or path.startswith(root.rstrip("/") + "/")


def paths_to_keep() -> list[str]:
    """Real paths the detector process reads after the lockdown, outermost only: the
    interpreter's prefixes, every ``sys.path`` entry (a source checkout's root replaced by its
    :data:`REPO_PACKAGES`) and the existing :data:`SYSTEM_PATHS`."""
    root = str(REPO_ROOT)
    # A source checkout (not an installed copy, whose root is site-packages itself).
    checkout = os.path.isfile(os.path.join(root, "pyproject.toml"))
    candidates = [sys.prefix, sys.base_prefix, sys.exec_prefix, *sys.path, *SYSTEM_PATHS]
    real: set[str] = set()
    for path in candidates:
        if not path or not os.path.isabs(path) or not os.path.exists(path):
            continue
        resolved = os.path.realpath(path)
        if resolved == root and checkout:
            real.update(os.path.join(root, p) for p in REPO_PACKAGES)
        else:
            real.add(resolved)
    real.update(os.path.join(root, p) for p in REPO_PACKAGES)
    kept = sorted(p for p in real if os.path.exists(p))
    return [p for p in kept if not any(_is_within(p, q) and p != q for q in kept)]


def _symlinks_on(path: str) -> list[str]:
    """The symlinks met while resolving ``path`` (so the new root can repeat them)."""
    found = []
    current = "/"
    parts = list(Path(path).parts[1:])
    hops = 0
    while parts:
        part = parts.pop(0)
        if part in ("", "."):
            continue
        if part == "..":
            current = os.path.dirname(current)
            continue
        candidate = os.path.join(current, part)
        if os.path.islink(candidate):
            hops += 1
            if hops > 40:
                raise LockdownError(f"too many symlinks resolving {path!r}")
            found.append(candidate)
            target = os.readlink(candidate)
            parts = list(Path(target).parts) + parts
            if os.path.isabs(target):
                current = "/"
                parts = parts[1:]
        else:
            current = candidate
    return found


def _write_sysctl(name: str, value: str) -> None:
    try:
        with open(f"/proc/sys/{name}", "w", encoding="ascii") as handle:
            handle.write(value)
    except OSError as exc:
        raise LockdownError(f"cannot set {name} in the detector's IPC namespace: {exc}") from None


def _empty(path: str, directory: bool) -> None:
    os.makedirs(os.path.dirname(path), mode=0o755, exist_ok=True)
    if directory:
        os.makedirs(path, mode=0o755, exist_ok=True)
    elif not os.path.lexists(path):
        os.close(os.open(path, os.O_CREAT | os.O_WRONLY | os.O_CLOEXEC, 0o644))


def _build_root(
    libc: ctypes.CDLL, new_root: str, keep: list[str], hide_files: list[str], hide_dirs: list[str]
) -> set[str]:
    """Populate ``new_root`` (see the module docstring); returns the mount points (inside
    the new root) that stay writable."""

    def at(path: str) -> str:
        return new_root + path

    _mount(libc, "tmpfs", new_root, "tmpfs", _MS_NOSUID | _MS_NODEV, "size=4m,mode=0755")
    # File systems of its own first: kept code may sit under /tmp (a CI clone), bound on top.
    _empty(at("/proc"), directory=True)
    _mount(libc, "/proc", at("/proc"), None, _MS_BIND | _MS_REC)
    _empty(at("/dev"), directory=True)
    _mount(libc, "tmpfs", at("/dev"), "tmpfs", _MS_NOSUID | _MS_NOEXEC, "size=64k,mode=0755")
    for device in DEVICES:
        _empty(at(f"/dev/{device}"), directory=False)
        _mount(libc, f"/dev/{device}", at(f"/dev/{device}"), None, _MS_BIND)
    for name, target in (
        ("fd", "/proc/self/fd"),
        ("stdin", "/proc/self/fd/0"),
        ("stdout", "/proc/self/fd/1"),
        ("stderr", "/proc/self/fd/2"),
    ):
        os.symlink(target, at(f"/dev/{name}"))
    writable = {"/tmp", "/dev/shm"}
    for path, size in (("/dev/shm", SHM_MB), ("/tmp", SCRATCH_MB)):
        _empty(at(path), directory=True)
        _mount(libc, "tmpfs", at(path), "tmpfs", _MS_NOSUID | _MS_NODEV, f"size={size}m,mode=1777")
    _empty(at("/.hidden"), directory=False)  # bound over hidden files
    os.chmod(at("/.hidden"), 0)
    for name in PROC_MASKED:
        if os.path.isfile(at(f"/proc/{name}")):
            _mount(libc, at("/.hidden"), at(f"/proc/{name}"), None, _MS_BIND)
    for path in keep:
        if _is_within(path, "/proc") or _is_within(path, "/dev"):
            continue
        _empty(at(path), directory=os.path.isdir(path))
        _mount(libc, path, at(path), None, _MS_BIND | _MS_REC)
    # The symlinks on the way to a kept path (a merged-usr /lib, a symlinked prefix): their
    # parents are real directories, so recreating them in order repeats every resolution.
    for path in sorted({link for p in [*keep, *SYSTEM_PATHS] for link in _symlinks_on(p)}):
        if not os.path.lexists(at(path)):  # (one inside a kept directory is there already)
            os.makedirs(os.path.dirname(at(path)), mode=0o755, exist_ok=True)
            os.symlink(os.readlink(path), at(path))
    for directory in hide_dirs:
        real = os.path.realpath(directory)
        # Only what a kept bind brings into the new root needs covering. Anything else is
        # not there, and where its path names one of the root's own fresh mounts (a store
        # directly in /tmp: the scratch /tmp), covering it would take that mount away.
        within_kept = any(_is_within(real, k) for k in keep)
        if within_kept and os.path.isdir(at(real)) and cover_conflict(real, keep) is None:
            _mount(
                libc,
                "tmpfs",
                at(real),
                "tmpfs",
                _MS_NOSUID | _MS_NODEV | _MS_RDONLY,
                "size=4k,mode=000",
            )
    for file in hide_files:
        real = os.path.realpath(file)
        if os.path.isfile(at(real)):
            _mount(libc, at("/.hidden"), at(real), None, _MS_BIND)
    return writable


def _pivot(libc: ctypes.CDLL, new_root: str) -> None:
    number = _SYS_PIVOT_ROOT.get(platform.machine())
    if number is None:
        raise LockdownError(f"pivot_root: syscall number unknown on {platform.machine()}")
    os.chdir(new_root)
    # pivot_root(".", "."): the old root ends up stacked on the new one, then detached.
    if libc.syscall(number, b".", b".") != 0:
        raise LockdownError(f"pivot_root failed: {os.strerror(ctypes.get_errno())}")
    if libc.umount2(b".", _MNT_DETACH) != 0:
        raise LockdownError(f"detaching the old root failed: {os.strerror(ctypes.get_errno())}")
    os.chdir("/")


def _seal_mounts(libc: ctypes.CDLL, writable: set[str]) -> None:
    """Remount every mount of the new root read-only, nosuid and nodev (device nodes: nosuid,
    noexec; the private tmpfs mounts stay writable)."""
    devices = {f"/dev/{d}" for d in DEVICES}
    for path, options in _mount_points():
        if path in writable:
            continue
        flags = _MS_REMOUNT | _MS_BIND | _MS_NOSUID
        if path in devices:
            flags |= _MS_NOEXEC
        else:
            flags |= _MS_RDONLY | _MS_NODEV
            if path in ("/proc", "/dev"):
                flags |= _MS_NOEXEC
        for name, flag in _KEPT_MOUNT_FLAGS:
            if name in options:
                flags |= flag
        _mount(libc, None, path, None, flags)


#: The syscalls a detector process may make (:func:`install_seccomp`): an allowlist of what
#: Python, numpy, torch, numba and SB3 detectors use (traced on the references) and the ordinary
#: POSIX file, memory, process, signal and time calls around them. Anything else -- a syscall a
#: newer kernel adds included -- fails with ENOSYS ("not implemented": libc then falls back, as
#: from ``clone3`` to ``clone``). Left out on purpose, because each is a kernel object that
#: outlives the process, is shared between uids, or holds memory no limit here sees:
#:
#: * the kernel key store (``add_key``, ``request_key``, ``keyctl``): keyrings are not
#:   namespaced, and a key outlives the run (issue 21, attack 1);
#: * sockets (``socket``, ``socketpair``: EACCES; no ``bind``/``connect``/``send*``...): the
#:   detector has no network, and a socket's queued data is kernel memory of up to
#:   ``net.core.wmem_max`` per socket, nobody's resident memory (issue 21, attack 3);
#: * file locks (``flock``, ``fcntl`` lock commands: ENOLCK): kept files are the same inodes in
#:   every sandbox, so a lock on one is a channel between concurrent detectors;
#: * inotify and fanotify (events on those shared inodes), ``mknod`` (FIFOs), xattr writes;
#: * io_uring (its operations bypass this filter; its rings are locked memory) and Linux AIO;
#: * System V IPC and POSIX message queues (the IPC namespace also has none);
#: * page cache probes and control: ``mincore``, ``cachestat``, ``readahead``, ``fadvise64``,
#:   ``preadv2``/``pwritev2`` (``RWF_NOWAIT`` tells cached from not): the page cache of kept
#:   files outlives a run;
#: * other processes' memory and the kernel's own (``ptrace``, ``process_vm_*``, ``kcmp``,
#:   ``pidfd_getfd``, ``perf_event_open``, ``bpf``, ``userfaultfd``, ``memfd_secret``,
#:   ``syslog``), and everything a capability would be needed for (mounts, namespaces:
#:   ``unshare``, ``setns``; ``chroot``, modules, clocks, reboot, ...).
ALLOWED_SYSCALLS = (
    # files and descriptors
    "read",
    "write",
    "readv",
    "writev",
    "pread64",
    "pwrite64",
    "preadv",
    "pwritev",
    "open",
    "openat",
    "openat2",
    "creat",
    "close",
    "close_range",
    "dup",
    "dup2",
    "dup3",
    "lseek",
    "stat",
    "fstat",
    "lstat",
    "newfstatat",
    "statx",
    "statfs",
    "fstatfs",
    "access",
    "faccessat",
    "faccessat2",
    "readlink",
    "readlinkat",
    "getdents",
    "getdents64",
    "getcwd",
    "chdir",
    "fchdir",
    "mkdir",
    "mkdirat",
    "rmdir",
    "unlink",
    "unlinkat",
    "rename",
    "renameat",
    "renameat2",
    "link",
    "linkat",
    "symlink",
    "symlinkat",
    "chmod",
    "fchmod",
    "fchmodat",
    "chown",
    "fchown",
    "lchown",
    "fchownat",
    "umask",
    "truncate",
    "ftruncate",
    "fallocate",
    "fsync",
    "fdatasync",
    "sync",
    "syncfs",
    "sync_file_range",
    "sendfile",
    "splice",
    "tee",
    "vmsplice",
    "copy_file_range",
    "utime",
    "utimes",
    "utimensat",
    "futimesat",
    "getxattr",
    "lgetxattr",
    "fgetxattr",
    "listxattr",
    "llistxattr",
    "flistxattr",
    "ioctl",
    "select",
    "pselect6",
    "poll",
    "ppoll",
    "epoll_create",
    "epoll_create1",
    "epoll_ctl",
    "epoll_wait",
    "epoll_pwait",
    "epoll_pwait2",
    "eventfd",
    "eventfd2",
    "signalfd",
    "signalfd4",
    "timerfd_create",
    "timerfd_settime",
    "timerfd_gettime",
    "pipe",
    "pipe2",
    "memfd_create",
    # memory (locking is bounded by RLIMIT_MEMLOCK, set to 0)
    "brk",
    "mmap",
    "munmap",
    "mprotect",
    "mremap",
    "madvise",
    "msync",
    "mlock",
    "mlock2",
    "munlock",
    "mlockall",
    "munlockall",
    "pkey_alloc",
    "pkey_free",
    "pkey_mprotect",
    "get_mempolicy",
    "set_mempolicy",
    "mbind",
    "membarrier",
    # processes and threads (clone: checked, below)
    "fork",
    "vfork",
    "execve",
    "execveat",
    "exit",
    "exit_group",
    "wait4",
    "waitid",
    "kill",
    "tkill",
    "tgkill",
    "getpid",
    "getppid",
    "gettid",
    "getuid",
    "geteuid",
    "getgid",
    "getegid",
    "getresuid",
    "getresgid",
    "getgroups",
    "setuid",
    "setgid",
    "setreuid",
    "setregid",
    "setresuid",
    "setresgid",
    "setfsuid",
    "setfsgid",
    "setgroups",
    "getpgid",
    "setpgid",
    "getpgrp",
    "getsid",
    "setsid",
    "capget",
    "capset",
    "prctl",
    "arch_prctl",
    "set_tid_address",
    "set_robust_list",
    "get_robust_list",
    "rseq",
    "getrlimit",
    "setrlimit",
    "prlimit64",
    "getrusage",
    "getpriority",
    "setpriority",
    "sched_yield",
    "sched_getaffinity",
    "sched_setaffinity",
    "sched_getparam",
    "sched_setparam",
    "sched_getscheduler",
    "sched_setscheduler",
    "sched_get_priority_max",
    "sched_get_priority_min",
    "sched_rr_get_interval",
    "sched_getattr",
    "sched_setattr",
    "getcpu",
    "ioprio_get",
    "ioprio_set",
    "seccomp",
    "pidfd_open",
    "pidfd_send_signal",
    # signals, time, futexes
    "rt_sigaction",
    "rt_sigprocmask",
    "rt_sigreturn",
    "rt_sigpending",
    "rt_sigtimedwait",
    "rt_sigqueueinfo",
    "rt_tgsigqueueinfo",
    "rt_sigsuspend",
    "sigaltstack",
    "pause",
    "alarm",
    "nanosleep",
    "clock_nanosleep",
    "clock_gettime",
    "clock_getres",
    "gettimeofday",
    "time",
    "times",
    "getitimer",
    "setitimer",
    "timer_create",
    "timer_settime",
    "timer_gettime",
    "timer_getoverrun",
    "timer_delete",
    "restart_syscall",
    "futex",
    "futex_waitv",
    "set_thread_area",
    "get_thread_area",
    # the machine (its figures are an accepted side channel: leaderboard/README.md section 9)
    "uname",
    "sysinfo",
    "getrandom",
)
#: ``fcntl`` commands refused, with their errno: the lock commands (POSIX record locks and
#: open-file-description locks, set or tested: ENOLCK), leases and directory notifications
#: (events on shared inodes), and growing a pipe past its default 16 pages (the tree's memory
#: counts each pipe at that size: :mod:`leaderboard.process_tree`).
_ERRNO_PERM, _ERRNO_ACCES, _ERRNO_NOSYS, _ERRNO_NOLCK = 1, 13, 38, 37
_FCNTL_REFUSED = {
    5: _ERRNO_NOLCK,
    6: _ERRNO_NOLCK,
    7: _ERRNO_NOLCK,  # F_GETLK, F_SETLK, F_SETLKW
    36: _ERRNO_NOLCK,
    37: _ERRNO_NOLCK,
    38: _ERRNO_NOLCK,  # the same, F_OFD_*
    1024: _ERRNO_PERM,
    1026: _ERRNO_PERM,
    1031: _ERRNO_PERM,  # F_SETLEASE, F_NOTIFY,
}  # F_SETPIPE_SZ


def seccomp_program(machine: str) -> list[tuple[int, int, int, int]]:
    """The classic-BPF seccomp program of the detector on ``machine`` (``platform.machine()``):
    :data:`ALLOWED_SYSCALLS` allowed; ``clone`` with ``CLONE_NEWUSER`` (in a user namespace of
    its own the detector would be root again: it could mount a tmpfs whose memory nobody
    accounts) EPERM; the :data:`_FCNTL_REFUSED` commands of ``fcntl``; ``flock`` ENOLCK;
    ``socket``/``socketpair`` EACCES; other syscall ABIs (i386, x32) EPERM; anything else
    ENOSYS (``clone3`` too, whose flags a filter cannot read: libc falls back to ``clone``)."""
    from leaderboard.syscalls import NUMBERS

    if machine not in _AUDIT_ARCH:
        raise LockdownError(f"seccomp: syscall numbers unknown on {machine}")
    numbers = NUMBERS[machine]
    load, jeq, jset, jge, ret = 0x20, 0x15, 0x45, 0x35, 0x06
    allow = 0x7FFF0000

    def errno(value: int) -> int:
        return 0x00050000 | value

    def arg0_low() -> tuple[int, int, int, int]:
        return (load, 0, 0, 16)  # seccomp_data.args[0], low 32 bits (little-endian)

    def arg1_low() -> tuple[int, int, int, int]:
        return (load, 0, 0, 24)

    program = [
        (load, 0, 0, 4),  # arch
        (jeq, 1, 0, _AUDIT_ARCH[machine]),  # this ABI: skip the next
        (ret, 0, 0, errno(_ERRNO_PERM)),  # any other ABI
        (load, 0, 0, 0),  # the syscall number
    ]
    if machine == "x86_64":
        program += [(jge, 0, 1, 0x40000000), (ret, 0, 0, errno(_ERRNO_PERM))]  # x32

    def block(number: int, body: list[tuple[int, int, int, int]]) -> None:
        # "if nr == number: body (which always returns)"; else on past it, nr still loaded.
        program.append((jeq, 0, len(body), number))
        program.extend(body)

    block(
        numbers["clone"],
        [
            arg0_low(),
            (jset, 0, 1, _CLONE_NEWUSER),
            (ret, 0, 0, errno(_ERRNO_PERM)),
            (ret, 0, 0, allow),
        ],
    )
    fcntl = [arg1_low()]
    for command, value in _FCNTL_REFUSED.items():
        fcntl += [(jeq, 0, 1, command), (ret, 0, 0, errno(value))]
    block(numbers["fcntl"], [*fcntl, (ret, 0, 0, allow)])
    refused = {"flock": _ERRNO_NOLCK, "socket": _ERRNO_ACCES, "socketpair": _ERRNO_ACCES}
    for name, value in refused.items():
        block(numbers[name], [(ret, 0, 0, errno(value))])
    for name in ALLOWED_SYSCALLS:
        if name in numbers:  # (aarch64 has no legacy calls: open, fork, ...)
            block(numbers[name], [(ret, 0, 0, allow)])
    program.append((ret, 0, 0, errno(_ERRNO_NOSYS)))
    return program


def install_seccomp(libc: ctypes.CDLL) -> None:
    """Load :func:`seccomp_program` for this process and every process it starts (it needs
    ``no_new_privs``, set before)."""
    program = seccomp_program(platform.machine())

    class Filter(ctypes.Structure):
        _fields_ = (
            ("code", ctypes.c_uint16),
            ("jt", ctypes.c_uint8),
            ("jf", ctypes.c_uint8),
            ("k", ctypes.c_uint32),
        )

    class Program(ctypes.Structure):
        _fields_ = (("len", ctypes.c_ushort), ("filter", ctypes.POINTER(Filter)))

    filters = (Filter * len(program))(*(Filter(*op) for op in program))
    if (
        libc.prctl(
            _PR_SET_SECCOMP,
            _SECCOMP_MODE_FILTER,
            ctypes.byref(Program(len(program), filters)),
            0,
            0,
        )
        != 0
    ):
        raise LockdownError(f"seccomp filter refused: {os.strerror(ctypes.get_errno())}")


def _drop_privileges(libc: ctypes.CDLL, uid: int | None) -> None:
    for capability in range(64):
        libc.prctl(_PR_CAPBSET_DROP, capability, 0, 0, 0)  # EINVAL past the last cap: fine
    if uid is not None:
        # Leaving uid 0 for a uid that owns nothing clears the permitted and effective sets.
        os.setgroups([])
        os.setresgid(uid, uid, uid)
        os.setresuid(uid, uid, uid)

    class Header(ctypes.Structure):
        _fields_ = (("version", ctypes.c_uint32), ("pid", ctypes.c_int))

    class Data(ctypes.Structure):
        _fields_ = (
            ("effective", ctypes.c_uint32),
            ("permitted", ctypes.c_uint32),
            ("inheritable", ctypes.c_uint32),
        )

    if libc.capset(ctypes.byref(Header(_LINUX_CAPABILITY_VERSION_3, 0)), (Data * 2)()) != 0:
        raise LockdownError(f"capset failed: {os.strerror(ctypes.get_errno())}")
    if libc.prctl(_PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0) != 0:
        raise LockdownError("prctl(PR_SET_NO_NEW_PRIVS) failed")
    install_seccomp(libc)
    with open("/proc/self/status", encoding="utf-8") as handle:
        status = dict(line.split(":", 1) for line in handle if ":" in line)
    for field in ("CapEff", "CapPrm", "CapBnd", "CapAmb"):
        if int(status[field], 16):
            raise LockdownError(f"capabilities are still present after the drop ({field})")
    if uid is not None and (os.getresuid() != (uid,) * 3 or os.getresgid() != (uid,) * 3):
        raise LockdownError(f"could not switch to uid/gid {uid}")


def lockdown(
    tier: str, hide_files: list[str], hide_dirs: list[str], uid: int | None = None
) -> None:
    """Set up ``tier`` inside the detector process (see the module docstring). Must run before
    any submitted code is loaded. ``hide_*`` are paths the detector must not see even where
    they fall inside a directory it keeps; ``uid`` the detector's own uid (None: keep)."""
    if tier == "namespaces":
        libc = _libc()
        os.umask(0o022)
        _mount(libc, None, "/", None, _MS_REC | _MS_PRIVATE)
        for name, value in _IPC_SYSCTLS:
            _write_sysctl(name, value)
        keep = paths_to_keep()
        # The evaluator's private work dir (empty) becomes the new root.
        new_root = os.path.realpath(os.getcwd())
        writable = _build_root(libc, new_root, keep, hide_files, hide_dirs)
        _pivot(libc, new_root)
        _seal_mounts(libc, writable)
        _drop_privileges(libc, uid)
        os.chdir("/tmp")
        os.environ.update(HOME="/tmp", TMPDIR="/tmp")
    elif tier not in ("netns", "process"):
        raise LockdownError(f"unknown tier {tier!r}")


def apply_limits(limits: Limits, own_uid: bool) -> None:
    """Resource limits of the detector process (every tier). ``own_uid``: the detector runs
    as a uid of its own, so ``RLIMIT_NPROC`` (counted per uid) bounds exactly its tasks."""
    memory = int(limits.memory_mb) * 1024 * 1024
    resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
    size = int(limits.file_size_mb) * 1024 * 1024
    resource.setrlimit(resource.RLIMIT_FSIZE, (size, size))
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    # Set, not inherited (8 MiB on the machine this was written on): locked memory is what
    # io_uring rings and registered buffers, perf and BPF buffers are charged to. A detector
    # needs none (io_uring, perf and bpf are not in its seccomp allowlist either).
    resource.setrlimit(resource.RLIMIT_MEMLOCK, (0, 0))
    hard = resource.getrlimit(resource.RLIMIT_NOFILE)[1]
    files = OPEN_FILES if hard == resource.RLIM_INFINITY else min(OPEN_FILES, hard)
    resource.setrlimit(resource.RLIMIT_NOFILE, (files, files))
    if own_uid:
        resource.setrlimit(resource.RLIMIT_NPROC, (limits.processes, limits.processes))


def probe(tier: str, uid: int | None = None) -> None:
    """Run by :func:`strongest_tier` inside a candidate tier: print ``isolated`` if the tier
    holds what it promises (no network; for ``namespaces`` also a read-only root of its own
    with only :data:`DEVICES` in ``/dev``, the uid asked for, and the detector's packages
    still importable)."""
    lockdown(tier, [], [], uid)
    # A fresh network namespace has the loopback interface only (and it is down). (Read from
    # /proc/net/dev, which shows the reader's namespace: the detector may not open sockets.)
    with open("/proc/net/dev", encoding="ascii") as handle:
        interfaces = sorted(line.split(":")[0].strip() for line in handle if ":" in line)
    if interfaces != ["lo"]:
        raise SystemExit(f"network interfaces visible: {interfaces}")
    if tier == "namespaces":
        target = Path(sys.prefix, ".fdi-leaderboard-probe")
        try:
            target.write_text("x")
        except OSError:
            pass
        else:
            target.unlink()
            raise SystemExit("file system writable")
        devices = sorted(set(os.listdir("/dev")) - {"fd", "stdin", "stdout", "stderr", "shm"})
        if devices != sorted(DEVICES):
            raise SystemExit(f"/dev holds {devices}")
        if uid is not None and os.getuid() != uid:
            raise SystemExit(f"uid {os.getuid()}, not {uid}")
        import numpy  # noqa: F401 - the detector's packages must stay readable

    print("isolated")
