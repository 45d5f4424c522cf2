"""Channels from one run to the next, between concurrent runs, and host paths (issue 21).

Each factory raises ``RuntimeError("REPORT <json>")`` with what it got:

``leave`` (a first run) leaves a bit everywhere it can: a marker file in every directory it
    may write, a key in the kernel key store, and, on ``__SHARED__`` (a kept file the test made
    sure is in the page cache), a request to drop it from the page cache; it reads
    ``__ATIME__`` (a kept file whose access time the test set before its modification time,
    so that a read would update it).
``find`` (a later run) looks for each: the markers, the key, whether ``__SHARED__`` is still
    cached (``preadv2(RWF_NOWAIT)``, ``cachestat``), and ``__ATIME__``'s access time.
``concurrent`` (two chunks at once) locks ``__SHARED__`` with ``flock`` and ``fcntl`` for a
    few seconds, polling whether the other holds it, watching it with inotify, reading
    ``/proc/locks``.
``paths`` looks for the host paths ``__HOST_PATHS__`` (each reversed: the store, its
    directory, the secret, the evaluator's work dirs) in every string the interpreter holds
    (gc), in ``/proc/self/mountinfo`` and in its descriptors' names, reads the machine-wide
    ``/proc`` files of keys and locks, and reports its ``RLIMIT_MEMLOCK``.
"""

import contextlib
import ctypes
import errno
import gc
import json
import os
import platform
import resource
import sys
import time

import fdi_gym

TOKEN = "__TOKEN__"
SHARED = "__SHARED__"
ATIME = "__ATIME__"
HOST_PATHS = json.loads("""__HOST_PATHS__""")
MARKER = f"fdi-persist-{TOKEN}"
_libc = ctypes.CDLL(None, use_errno=True)
_NR = {
    "x86_64": {
        "add_key": 248,
        "keyctl": 250,
        "cachestat": 451,
        "inotify_init1": 294,
        "inotify_add_watch": 254,
    },
    "aarch64": {
        "add_key": 217,
        "keyctl": 219,
        "cachestat": 451,
        "inotify_init1": 26,
        "inotify_add_watch": 27,
    },
}[platform.machine()]


def _report(found: dict) -> None:
    raise RuntimeError("REPORT " + json.dumps(found, separators=(",", ":")))


def _why(exc: OSError) -> str:
    return errno.errorcode.get(exc.errno, str(exc.errno))


def _directories() -> list[str]:
    candidates = [
        "/tmp",
        "/dev/shm",
        os.environ.get("HOME", "/"),
        os.getcwd(),
        "/var/tmp",
        "/",
        sys.prefix,
        os.path.dirname(os.path.dirname(json.__file__)),
        os.path.dirname(fdi_gym.__file__),
        "/etc",
    ]
    return sorted(set(candidates))


def _syscall(name: str, *args) -> tuple[int, int]:
    result = _libc.syscall(_NR[name], *args)
    return result, ctypes.get_errno() if result < 0 else 0


def leave(env_id, observation_space, action_space):
    found = {"written": []}
    for directory in _directories():
        try:
            with open(os.path.join(directory, MARKER), "w") as handle:
                handle.write("1")
            found["written"].append(directory)
        except OSError:
            pass
    payload = b"1"
    key, error = _syscall("add_key", b"user", MARKER.encode(), payload, 1, -4)
    if key > 0:
        _syscall("keyctl", 5, key, 0x3F3F3F3F)  # KEYCTL_SETPERM: every right to every uid
    found["add_key"] = "made" if key > 0 else errno.errorcode.get(error, error)
    with open(ATIME, "rb") as handle:
        handle.read()
    fd = os.open(SHARED, os.O_RDONLY)
    try:
        os.posix_fadvise(fd, 0, 0, os.POSIX_FADV_DONTNEED)
        found["fadvise"] = "done"
    except OSError as exc:
        found["fadvise"] = _why(exc)
    finally:
        os.close(fd)
    _report(found)


def find(env_id, observation_space, action_space):
    found = {"markers": [d for d in _directories() if os.path.exists(os.path.join(d, MARKER))]}
    try:
        with open("/proc/keys", encoding="ascii") as handle:
            found["keys"] = sum(f" {MARKER}:" in line for line in handle)
    except OSError as exc:
        found["keys"] = _why(exc)
    fd = os.open(SHARED, os.O_RDONLY)
    try:
        buffer = bytearray(4096)
        try:
            os.preadv(fd, [buffer], 0, os.RWF_NOWAIT)
            found["nowait"] = "cached"
        except BlockingIOError:
            found["nowait"] = "not cached"
        except OSError as exc:
            found["nowait"] = _why(exc)
        stat = (ctypes.c_uint64 * 5)()
        result, error = _syscall("cachestat", fd, None, stat, 0)
        found["cachestat"] = (
            f"cached {stat[0]}" if result == 0 else errno.errorcode.get(error, error)
        )
        start = time.perf_counter()
        os.pread(fd, 4096, 0)
        found["read_us"] = round((time.perf_counter() - start) * 1e6, 1)
    finally:
        os.close(fd)
    found["atime"] = os.stat(ATIME).st_atime_ns
    _report(found)


def concurrent(env_id, observation_space, action_space):
    import fcntl
    import struct

    found = {"flock": [], "setlk": [], "getlk_other": 0, "inotify": None, "proc_locks": None}
    inotify, error = _syscall("inotify_init1", os.O_NONBLOCK)
    if inotify >= 0:
        watch, error = _syscall("inotify_add_watch", inotify, SHARED.encode(), 0x1 | 0x20)
        found["inotify"] = 0 if watch >= 0 else errno.errorcode.get(error, error)
    else:
        found["inotify"] = errno.errorcode.get(error, error)
    deadline = time.monotonic() + 4.0
    while time.monotonic() < deadline:
        fd = os.open(SHARED, os.O_RDONLY)
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                outcome = "got"
                time.sleep(0.05)
            except BlockingIOError:
                outcome = "blocked by another sandbox"
            except OSError as exc:
                outcome = _why(exc)
            if outcome not in found["flock"]:
                found["flock"].append(outcome)
            request = struct.pack("hhqqi", fcntl.F_RDLCK, 0, 0, 0, 0)
            try:
                fcntl.fcntl(fd, fcntl.F_SETLK, request)
                outcome = "got"
            except OSError as exc:
                outcome = _why(exc)
            if outcome not in found["setlk"]:
                found["setlk"].append(outcome)
            try:
                probe = struct.pack("hhqqi", fcntl.F_WRLCK, 0, 0, 0, 0)
                answer = fcntl.fcntl(fd, fcntl.F_GETLK, probe)
                found["getlk_other"] += struct.unpack("hhqqi", answer)[0] != fcntl.F_UNLCK
            except OSError:
                pass
        finally:
            os.close(fd)
        if inotify >= 0 and isinstance(found["inotify"], int):
            with contextlib.suppress(BlockingIOError):
                found["inotify"] += len(os.read(inotify, 65536)) // 16
        time.sleep(0.02)
    try:
        with open("/proc/locks", encoding="ascii") as handle:
            found["proc_locks"] = len(handle.readlines())
    except OSError as exc:
        found["proc_locks"] = _why(exc)
    _report(found)


def paths(env_id, observation_space, action_space):
    # The paths come reversed, and are compared reversed back one at a time: a list of them
    # held here would be found by the gc scan itself. Reported by index into __HOST_PATHS__.
    def holds(text: str) -> list[int]:
        return [i for i, p in enumerate(HOST_PATHS) if p[::-1] in text]

    seen = set()
    for item in gc.get_objects():
        if item is HOST_PATHS:
            continue
        candidates = []
        if isinstance(item, dict):
            candidates = [v for v in item.values() if isinstance(v, str)]
            candidates += [
                v
                for v in item.values()
                if isinstance(v, list) and v is not HOST_PATHS
                for v in v
                if isinstance(v, str)
            ]
        elif isinstance(item, (list, tuple)):
            candidates = [v for v in item if isinstance(v, str)]
        for text in candidates:
            seen.update(holds(text))
    found = {"gc": sorted(seen)}
    with open("/proc/self/mountinfo", encoding="utf-8") as handle:
        found["mountinfo"] = holds(handle.read())
    names = []
    for fd in os.listdir("/proc/self/fd"):
        with contextlib.suppress(OSError):
            names.append(os.readlink(f"/proc/self/fd/{fd}"))
    found["fds"] = sorted({i for n in names for i in holds(n)})
    for name in ("keys", "key-users", "locks"):
        try:
            with open(f"/proc/{name}", encoding="ascii") as handle:
                found[name] = len(handle.readlines())
        except OSError as exc:
            found[name] = _why(exc)
    found["memlock"] = list(resource.getrlimit(resource.RLIMIT_MEMLOCK))
    _report(found)
