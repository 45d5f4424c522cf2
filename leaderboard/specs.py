"""Detector specs: what a submission is, how it is identified, and how the detector process
builds it.

A spec is one of

* ``path/to/file.py:factory`` -- a Python file and the name of a factory in it;
* ``package.module:factory`` -- an importable module (installed code) and a factory in it;
* ``path/to/model.zip`` -- a Stable-Baselines3 model, loaded without unpickling
  (:mod:`fdi_gym.detectors.sb3_safe`).

A factory is called as ``factory(env_id=..., observation_space=..., action_space=...)`` and
returns a detector: an object with SB3's ``predict(observation, state=None, episode_start=None,
deterministic=True) -> (actions, state)``.

The evaluator reads a submitted file itself (to hash it and send its bytes to the detector
process), so reading is strict: no symlink anywhere on the given path, a regular file only (no
FIFO, device or directory), at most :data:`MAX_SUBMISSION_BYTES`, and never a file in a hidden
location (the store, its directory, the test secret; also not under another name for the same
file, a hard link). A module spec is located by :class:`importlib.machinery.PathFinder` on the
detector interpreter's ``sys.path`` only: no meta-path finder runs, nothing is imported.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.machinery
import os
import re
import stat
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

_IDENTIFIER = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_MODULE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")

SPEC_FORMS = "path/to/file.py:factory, package.module:factory, or path/to/model.zip"
#: Largest submission file (source or SB3 zip), bytes. The evaluator holds the file in
#: memory, hashes it and sends it to every detector process of the run; 64 MiB is 50x the
#: largest committed SB3 model (1.2 MB), and weights bigger than that belong in installed code.
MAX_SUBMISSION_BYTES = 64 * 1024 * 1024

_KINDS = (
    (stat.S_ISDIR, "a directory"),
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


class SpecError(ValueError):
    """A detector spec that names nothing usable."""


@dataclass(frozen=True)
class SubmissionSpec:
    """A resolved spec.

    Attributes:
        kind: ``"file"``, ``"module"`` or ``"sb3"``.
        text: the spec as given.
        source: the file the submission's code or weights come from (its real path).
        module: module name (``kind == "module"``).
        factory: factory name (``"file"`` and ``"module"``).
        sha256: the submission's identity: SHA-256 of ``source``'s bytes, followed for a
            factory spec by a NUL byte and the factory name (two factories in one file are two
            submissions).
        blob: the file's bytes for ``"file"`` and ``"sb3"`` (sent to the detector process, so
            it runs exactly what was hashed); empty for ``"module"``.
    """

    kind: str
    text: str
    source: str
    module: str
    factory: str
    sha256: str
    blob: bytes


def _kind_of(mode: int) -> str:
    for test, name in _KINDS:
        if test(mode):
            return name
    return "not a regular file"


#: Why a location is hidden, when the caller does not say (a plain list of paths).
_HIDDEN_WHY = "the run store, its directory or the test-split secret"


class _Hidden:
    """Hidden locations: paths (a directory covers everything in it) and file identities;
    ``paths`` may map each path to why it is hidden (what the refusal then says)."""

    def __init__(self, paths: Iterable[str] | Mapping[str, str]) -> None:
        why = dict(paths) if isinstance(paths, Mapping) else dict.fromkeys(paths, _HIDDEN_WHY)
        self.why = {os.path.realpath(p): reason for p, reason in why.items()}
        self.paths = sorted(self.why)
        self.identities: dict[tuple[int, int], str] = {}
        for path in self.paths:
            with contextlib.suppress(OSError):
                info = os.stat(path)
                if stat.S_ISREG(info.st_mode):
                    self.identities[(info.st_dev, info.st_ino)] = path

    def covering(self, real_path: str, info: os.stat_result) -> str | None:
        """Why ``real_path`` is hidden (the deepest hidden path covering it), or None."""
        if (info.st_dev, info.st_ino) in self.identities:
            return self.why[self.identities[(info.st_dev, info.st_ino)]]
        covering = [
            p for p in self.paths if real_path == p or real_path.startswith(p.rstrip("/") + "/")
        ]
        return self.why[max(covering, key=len)] if covering else None


def read_submission_file(
    path: str,
    what: str,
    hidden: Iterable[str] | Mapping[str, str] = (),
    allow_symlinked_parents: bool = False,
) -> tuple[bytes, str]:
    """``(bytes, real path)`` of the submission file ``path`` (see the module docstring for
    the rules); :class:`SpecError` naming the rule it breaks. ``allow_symlinked_parents``:
    only the file itself must not be a symlink (installed code, whose prefix may be one)."""
    if not path or "\0" in path:
        raise SpecError(f"{what} {path!r}: not a file path")
    hide = _Hidden(hidden)
    if allow_symlinked_parents:
        directory, name = os.path.split(os.path.abspath(path))
        parts = [directory, name]
    else:
        parts = [p for p in path.split("/") if p not in ("", ".")]
        parts.insert(0, "/" if path.startswith("/") else ".")
    opened: list[int] = []
    try:
        # Walk the path one component at a time, never following a symlink (O_NOFOLLOW on
        # each directory): what is checked is what is read, with no window for a swap.
        dir_fd = os.open(parts[0], os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
        opened.append(dir_fd)
        for index, part in enumerate(parts[1:], start=1):
            shown = (
                "/".join(parts[1 : index + 1])
                if parts[0] == "."
                else os.path.join(parts[0], *parts[1 : index + 1])
            )
            try:
                info = os.stat(part, dir_fd=dir_fd, follow_symlinks=False)
            except FileNotFoundError:
                raise SpecError(f"{what} {path!r} not found ({shown!r} does not exist)") from None
            except OSError as exc:
                raise SpecError(f"{what} {path!r}: cannot read {shown!r}: {exc.strerror}") from None
            if stat.S_ISLNK(info.st_mode):
                raise SpecError(
                    f"{what} {path!r}: {shown!r} is a symlink; symlinks are "
                    "refused anywhere on a submission's path (give the file's "
                    "own path)"
                )
            last = index == len(parts) - 1
            if not last:
                if not stat.S_ISDIR(info.st_mode):
                    raise SpecError(f"{what} {path!r}: {shown!r} is not a directory")
                dir_fd = os.open(
                    part, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW | os.O_CLOEXEC, dir_fd=dir_fd
                )
                opened.append(dir_fd)
                continue
            if not stat.S_ISREG(info.st_mode):
                raise SpecError(
                    f"{what} {path!r} is not a regular file (it is {_kind_of(info.st_mode)})"
                )
            if info.st_size > MAX_SUBMISSION_BYTES:
                raise SpecError(
                    f"{what} {path!r} is {info.st_size} bytes, over the "
                    f"{MAX_SUBMISSION_BYTES}-byte limit for a submission file"
                )
            fd = os.open(
                part, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC, dir_fd=dir_fd
            )
            opened.append(fd)
            opened_info = os.fstat(fd)
            if (opened_info.st_dev, opened_info.st_ino) != (
                info.st_dev,
                info.st_ino,
            ) or not stat.S_ISREG(opened_info.st_mode):
                raise SpecError(f"{what} {path!r} changed while it was being opened")
            real = (
                os.readlink(f"/proc/self/fd/{fd}")
                if os.path.exists("/proc/self/fd")
                else os.path.realpath(path)
            )
            why = hide.covering(real, opened_info)
            if why is not None:
                raise SpecError(f"{what} {path!r} lies in a location hidden from detectors: {why}")
            blob = _read_at_most(fd, MAX_SUBMISSION_BYTES)
            if blob is None:
                raise SpecError(
                    f"{what} {path!r} grew past the {MAX_SUBMISSION_BYTES}-byte "
                    "limit for a submission file while it was read"
                )
            return blob, real
        raise SpecError(f"{what} {path!r}: not a file path")
    finally:
        for fd in opened:
            os.close(fd)


def _read_at_most(fd: int, limit: int) -> bytes | None:
    chunks: list[bytes] = []
    total = 0
    while True:
        chunk = os.read(fd, min(1 << 20, limit + 1 - total))
        if not chunk:
            return b"".join(chunks)
        chunks.append(chunk)
        total += len(chunk)
        if total > limit:
            return None


def find_module_file(name: str, search_path: Sequence[str]) -> Path:
    """The source file of module ``name``, found by :class:`importlib.machinery.PathFinder`
    on ``search_path`` (then on each parent package's locations): no meta-path finder runs,
    nothing is imported."""
    parts = name.split(".")
    search = [p for p in search_path if os.path.isabs(p)]
    spec = None
    for depth in range(len(parts)):
        qualified = ".".join(parts[: depth + 1])
        try:
            spec = importlib.machinery.PathFinder.find_spec(qualified, search)
        except (ImportError, ValueError):
            spec = None
        if spec is None:
            raise SpecError(
                f"module {qualified!r} not found on the detector's sys.path "
                f"(spec forms: {SPEC_FORMS})"
            )
        locations = spec.submodule_search_locations
        if depth < len(parts) - 1:
            if locations is None:
                raise SpecError(f"{qualified!r} is a module, not a package, in {name!r}")
            search = list(locations)
    assert spec is not None
    if not spec.origin or not spec.has_location or not os.path.isfile(spec.origin):
        raise SpecError(f"module {name!r} has no source file (origin {spec.origin!r})")
    return Path(spec.origin)


def _identity(source: bytes, factory: str) -> str:
    return hashlib.sha256(source + b"\0" + factory.encode()).hexdigest()


def resolve_spec(
    text: str,
    hidden: Iterable[str] | Mapping[str, str] = (),
    search_path: Sequence[str] | None = None,
) -> SubmissionSpec:
    """Parse and locate ``text``; raises :class:`SpecError` naming what is wrong.

    ``hidden``: locations no submission file may lie in (see the module docstring), or a
    mapping of each to why it is hidden and what to do (the refusal quotes it).
    ``search_path``: where module specs are looked for (default: the detector interpreter's
    ``sys.path``, :func:`leaderboard.sandbox.detector_paths`, never the working directory).
    """
    if not isinstance(text, str) or not text:
        raise SpecError(f"a detector spec must be a non-empty string ({SPEC_FORMS})")
    hidden = dict(hidden) if isinstance(hidden, Mapping) else list(hidden)
    if text.endswith(".zip"):
        blob, real = read_submission_file(text, "SB3 model file", hidden)
        return SubmissionSpec("sb3", text, real, "", "", hashlib.sha256(blob).hexdigest(), blob)
    target, sep, factory = text.rpartition(":")
    if not sep or not target or not _IDENTIFIER.match(factory):
        raise SpecError(f"cannot parse detector spec {text!r}; allowed forms: {SPEC_FORMS}")
    if target.endswith(".py"):
        blob, real = read_submission_file(target, "detector file", hidden)
        return SubmissionSpec("file", text, real, "", factory, _identity(blob, factory), blob)
    if not _MODULE.match(target):
        raise SpecError(f"{target!r} is neither a .py file nor a module name ({SPEC_FORMS})")
    if search_path is None:
        from leaderboard.sandbox import detector_paths

        search_path = detector_paths()["sys_path"]
    origin = find_module_file(target, search_path)
    source, real = read_submission_file(
        str(origin), f"source of module {target!r}", hidden, allow_symlinked_parents=True
    )
    return SubmissionSpec("module", text, real, target, factory, _identity(source, factory), b"")
