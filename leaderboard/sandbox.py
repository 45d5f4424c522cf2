"""Isolation of the detector process: namespaces, a read-only file system, no capabilities,
resource limits.

Isolation tiers, strongest first (the evaluator uses the strongest one that works here, prints
it and records it with every run):

``namespaces``
    The detector runs under ``unshare --net --pid --mount --fork --kill-child --mount-proc``
    (plus ``--user --map-root-user`` when the evaluator is not root). Before any submitted code
    is loaded the harness (:func:`lockdown`) remounts every mount read-only, mounts empty tmpfs
    on ``/tmp``, ``/dev/shm`` and ``/run`` (where one of them holds the interpreter, its
    packages or the repository -- a clone under ``/tmp`` -- it hides that root's other entries
    one by one instead and makes the evaluator's private work dir the writable tmpfs), hides
    the store and the test-seed secret (a
    ``/dev/null`` bind or an empty tmpfs over each), then drops every capability (bounding set
    included) and sets ``no_new_privs``. Guarantees: no network (an empty network namespace),
    no writes anywhere outside its private tmpfs (so it cannot write the store or the repo),
    cannot read the store or the secret, cannot see or signal the evaluator (own PID
    namespace), cannot undo any of this (no ``CAP_SYS_ADMIN``), and every process it starts
    dies with it.
``netns``
    ``unshare --net`` only (when mount namespaces are not available): no network; the store is
    only protected by being opened in the evaluator alone and by file permissions.
``process``
    A plain child process: the evaluator still owns envs, seeds and ground truth, and the limits
    below hold, but the process runs as the evaluator's user. Fine for your own code; not a
    sandbox for untrusted submissions.

In every tier: the detector sees only observations and episode starts over a pipe (see
:mod:`leaderboard.protocol`), its environment is scrubbed (no secret, no store path), it starts in
an empty working directory, ``RLIMIT_AS`` caps its memory, ``RLIMIT_FSIZE`` its file writes, and
the evaluator enforces the time limits by killing it.
"""

from __future__ import annotations

import ctypes
import os
import resource
import shutil
import subprocess
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

TIERS = ("namespaces", "netns", "process")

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
_KEPT_MOUNT_FLAGS = (
    ("nosuid", _MS_NOSUID), ("nodev", _MS_NODEV), ("noexec", _MS_NOEXEC),
    ("noatime", _MS_NOATIME), ("nodiratime", _MS_NODIRATIME), ("relatime", _MS_RELATIME),
    ("strictatime", _MS_STRICTATIME),
)
_PR_CAPBSET_DROP = 24
_PR_SET_NO_NEW_PRIVS = 38
_LINUX_CAPABILITY_VERSION_3 = 0x20080522


@dataclass(frozen=True)
class Limits:
    """Resource limits of one detector process.

    Attributes:
        step_timeout_s: wall time for one ``predict`` call, per
            ``leaderboard.evaluate.LIMIT_EPISODES`` episodes of the batch.
        load_timeout_s: wall time to start the process and build the detector.
        run_timeout_s: total wall time the detector may spend in ``predict`` over the run,
            per ``LIMIT_EPISODES`` episodes of the batch.
        memory_mb: address-space limit (``RLIMIT_AS``), MiB.
        file_size_mb: largest file the process may write (``RLIMIT_FSIZE``), MiB.
    """

    step_timeout_s: float = 5.0
    load_timeout_s: float = 120.0
    run_timeout_s: float = 3600.0
    memory_mb: int = 4096
    file_size_mb: int = 64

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
    return [unshare, *user, "--net", "--pid", "--mount", "--fork", "--kill-child", "--mount-proc"]


_PROBED: dict[str, str] = {}


def strongest_tier() -> tuple[str, str]:
    """``(tier, note)``: the strongest tier that works on this machine (probed once)."""
    if "tier" in _PROBED:
        return _PROBED["tier"], _PROBED["note"]
    notes = []
    for tier in TIERS[:-1]:
        try:
            root = str(Path(__file__).resolve().parent.parent)
            command = [*tier_command(tier), sys.executable, "-I", "-c",
                       f"import sys; sys.path.insert(0, {root!r}); "
                       f"from leaderboard.sandbox import probe; probe({tier!r})"]
            done = subprocess.run(command, capture_output=True, timeout=60, text=True,
                                  cwd="/", env=child_environment("/"))
        except (LockdownError, OSError, subprocess.TimeoutExpired) as exc:
            notes.append(f"{tier}: {exc}")
            continue
        if done.returncode == 0 and done.stdout.strip() == "isolated":
            _PROBED.update(tier=tier, note="; ".join(notes))
            return tier, _PROBED["note"]
        notes.append(f"{tier}: {(done.stderr or done.stdout).strip().splitlines()[-1:]}")
    _PROBED.update(tier="process", note="; ".join(notes))
    return "process", _PROBED["note"]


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


def _mount(libc: ctypes.CDLL, source: str | None, target: str, fstype: str | None,
           flags: int, data: str | None = None) -> None:
    result = libc.mount(
        source.encode() if source else None, target.encode(),
        fstype.encode() if fstype else None, ctypes.c_ulong(flags),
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


def _drop_capabilities(libc: ctypes.CDLL) -> None:
    if libc.prctl(_PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0) != 0:
        raise LockdownError("prctl(PR_SET_NO_NEW_PRIVS) failed")
    for capability in range(64):
        libc.prctl(_PR_CAPBSET_DROP, capability, 0, 0, 0)  # EINVAL past the last cap: fine

    class Header(ctypes.Structure):
        _fields_ = (("version", ctypes.c_uint32), ("pid", ctypes.c_int))

    class Data(ctypes.Structure):
        _fields_ = (("effective", ctypes.c_uint32), ("permitted", ctypes.c_uint32),
                    ("inheritable", ctypes.c_uint32))

    if libc.capset(ctypes.byref(Header(_LINUX_CAPABILITY_VERSION_3, 0)), (Data * 2)()) != 0:
        raise LockdownError(f"capset failed: {os.strerror(ctypes.get_errno())}")
    with open("/proc/self/status", encoding="utf-8") as handle:
        status = dict(line.split(":", 1) for line in handle if ":" in line)
    if int(status["CapEff"], 16) or int(status["CapPrm"], 16):
        raise LockdownError("capabilities are still present after capset")


def _is_within(path: str, root: str) -> bool:
    return path == root or path.startswith(root.rstrip("/") + "/")


def _paths_to_keep() -> list[str]:
    """Real paths the detector process must still read after the lockdown: the interpreter's
    prefixes and every ``sys.path`` entry (the installed packages and the repository)."""
    candidates = [sys.prefix, sys.base_prefix, sys.exec_prefix, *sys.path,
                  str(Path(__file__).resolve().parent.parent)]
    return sorted({os.path.realpath(p) for p in candidates if p and os.path.exists(p)})


def _hide(libc: ctypes.CDLL, path: str) -> None:
    """Cover ``path``: an empty unreadable tmpfs over a directory, /dev/null over a file."""
    if os.path.islink(path):
        return  # a mount would land on the link's target, which is handled where it lives
    if os.path.isdir(path):
        _mount(libc, "tmpfs", path, "tmpfs", _MS_NOSUID | _MS_NODEV | _MS_RDONLY,
               "size=4k,mode=000")
    elif os.path.exists(path):
        _mount(libc, "/dev/null", path, None, _MS_BIND)


def _hide_around(libc: ctypes.CDLL, root: str, keep: list[str], exempt: str) -> None:
    """Hide every entry under ``root`` except the ``keep`` paths, their ancestors and
    ``exempt`` (recursing into the ancestors)."""
    for entry in sorted(os.listdir(root)):
        path = os.path.join(root, entry)
        if path == exempt or path in keep:
            continue
        if any(_is_within(k, path) for k in keep) or _is_within(exempt, path):
            if os.path.isdir(path) and not os.path.islink(path):
                _hide_around(libc, path, keep, exempt)
            continue
        _hide(libc, path)


def lockdown(tier: str, hide: list[str]) -> None:
    """Set up ``tier`` inside the detector process (see the module docstring). Must run before
    any submitted code is loaded."""
    if tier == "namespaces":
        libc = _libc()
        _mount(libc, None, "/", None, _MS_REC | _MS_PRIVATE)
        for path, options in _mount_points():
            flags = _MS_REMOUNT | _MS_BIND | _MS_RDONLY
            # Keep the mount's other flags: in a user namespace they are locked, and a
            # remount that drops one is refused.
            for name, flag in _KEPT_MOUNT_FLAGS:
                if name in options:
                    flags |= flag
            try:
                _mount(libc, None, path, None, flags)
            except LockdownError:
                if "ro" not in options and os.path.exists(path):
                    raise
        # The code the detector process runs (this interpreter, its packages, the repository)
        # may itself live under /tmp (a CI clone, say): such a scratch root is not covered
        # whole, its other entries are hidden one by one instead.
        workdir = os.path.realpath(os.getcwd())
        # (sys.path may hold the work dir itself, e.g. under "python -m": nothing to keep.)
        keep = [k for k in _paths_to_keep() if not _is_within(k, workdir)]
        scratch = "/tmp"
        for path, size in (("/tmp", "256m"), ("/dev/shm", "64m"), ("/run", "1m")):
            if not os.path.isdir(path):
                continue
            if any(_is_within(k, path) for k in keep):
                _hide_around(libc, path, keep, exempt=workdir)
                if path == "/tmp":
                    scratch = workdir  # the evaluator's private work dir, made writable below
            else:
                _mount(libc, "tmpfs", path, "tmpfs", _MS_NOSUID | _MS_NODEV,
                       f"size={size},mode=1777")
        if scratch != "/tmp":
            _mount(libc, "tmpfs", scratch, "tmpfs", _MS_NOSUID | _MS_NODEV,
                   "size=256m,mode=1777")
        for path in hide:
            _hide(libc, path)
        _drop_capabilities(libc)
        os.chdir(scratch)  # (re-)enter: the old cwd is under the new mount
        os.environ.update(HOME=scratch, TMPDIR=scratch)
    elif tier not in ("netns", "process"):
        raise LockdownError(f"unknown tier {tier!r}")


def apply_limits(limits: Limits) -> None:
    """Resource limits of the detector process (every tier)."""
    memory = int(limits.memory_mb) * 1024 * 1024
    resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
    size = int(limits.file_size_mb) * 1024 * 1024
    resource.setrlimit(resource.RLIMIT_FSIZE, (size, size))
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))


def probe(tier: str) -> None:
    """Run by :func:`strongest_tier` inside a candidate tier: print ``isolated`` if the tier
    holds what it promises (no network; for ``namespaces`` also a read-only file system)."""
    import socket

    lockdown(tier, [])
    # A fresh network namespace has the loopback interface only (and it is down).
    interfaces = sorted(name for _, name in socket.if_nameindex())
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
    print("isolated")
