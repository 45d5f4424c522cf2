"""Detector specs: what a submission is, how it is identified, and how the detector process
builds it.

A spec is one of

* ``path/to/file.py:factory`` -- a Python file and the name of a factory in it;
* ``package.module:factory`` -- an importable module (installed code) and a factory in it;
* ``path/to/model.zip`` -- a Stable-Baselines3 model, loaded without unpickling
  (:mod:`leaderboard.sb3_safe`).

A factory is called as ``factory(env_id=..., observation_space=..., action_space=...)`` and
returns a detector: an object with SB3's ``predict(observation, state=None, episode_start=None,
deterministic=True) -> (actions, state)``.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import re
import sys
from dataclasses import dataclass
from pathlib import Path

_IDENTIFIER = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_MODULE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")

SPEC_FORMS = "path/to/file.py:factory, package.module:factory, or path/to/model.zip"


class SpecError(ValueError):
    """A detector spec that names nothing usable."""


@dataclass(frozen=True)
class SubmissionSpec:
    """A resolved spec.

    Attributes:
        kind: ``"file"``, ``"module"`` or ``"sb3"``.
        text: the spec as given.
        source: the file the submission's code or weights come from.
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


def _find_module_file(name: str) -> Path:
    """The source file of module ``name``, found WITHOUT importing anything (finders only)."""
    parts = name.split(".")
    search: list[str] | None = None
    spec = None
    for depth in range(len(parts)):
        qualified = ".".join(parts[: depth + 1])
        spec = None
        finders = sys.meta_path if search is None else [importlib.machinery.PathFinder]
        for finder in finders:
            find_spec = getattr(finder, "find_spec", None)
            if find_spec is None:
                continue
            try:
                spec = find_spec(qualified, search)
            except (ImportError, ValueError):
                spec = None
            if spec is not None:
                break
        if spec is None:
            raise SpecError(f"module {qualified!r} not found (spec forms: {SPEC_FORMS})")
        locations = spec.submodule_search_locations
        search = list(locations) if locations is not None else None
        if depth < len(parts) - 1 and search is None:
            raise SpecError(f"{qualified!r} is a module, not a package, in {name!r}")
    assert spec is not None
    if not spec.origin or not Path(spec.origin).is_file():
        raise SpecError(f"module {name!r} has no source file (origin {spec.origin!r})")
    return Path(spec.origin)


def _identity(source: bytes, factory: str) -> str:
    return hashlib.sha256(source + b"\0" + factory.encode()).hexdigest()


def resolve_spec(text: str) -> SubmissionSpec:
    """Parse and locate ``text``; raises :class:`SpecError` naming what is wrong."""
    if not isinstance(text, str) or not text:
        raise SpecError(f"a detector spec must be a non-empty string ({SPEC_FORMS})")
    if text.endswith(".zip"):
        path = Path(text)
        if not path.is_file():
            raise SpecError(f"SB3 model file {text!r} not found")
        blob = path.read_bytes()
        return SubmissionSpec("sb3", text, str(path.resolve()), "", "",
                              hashlib.sha256(blob).hexdigest(), blob)
    target, sep, factory = text.rpartition(":")
    if not sep or not target or not _IDENTIFIER.match(factory):
        raise SpecError(f"cannot parse detector spec {text!r}; allowed forms: {SPEC_FORMS}")
    if target.endswith(".py"):
        path = Path(target)
        if not path.is_file():
            raise SpecError(f"detector file {target!r} not found (spec {text!r})")
        blob = path.read_bytes()
        return SubmissionSpec("file", text, str(path.resolve()), "", factory,
                              _identity(blob, factory), blob)
    if not _MODULE.match(target):
        raise SpecError(f"{target!r} is neither a .py file nor a module name ({SPEC_FORMS})")
    source = _find_module_file(target)
    return SubmissionSpec("module", text, str(source), target, factory,
                          _identity(source.read_bytes(), factory), b"")
