"""The one compile decorator of the package: numba's ``njit`` when numba is installed.

The per-step physics and fault hooks are written once, as plain Python loops over the batch
rows, and compiled by numba (see ``benchmarks/README.md`` for why: numpy's per-call overhead
on ``(1, n)`` arrays made a single env ~60x slower than CartPole-v1). Without numba (or with
``NUMBA_DISABLE_JIT=1``) the same functions run as ordinary Python: identical numbers, since
both evaluate the same IEEE-754 double operations in the same order, only much slower.

No ``fastmath``: it would let LLVM reorder and contract floating-point operations, which could
make the vectorised loop body and its scalar remainder round differently -- and then row ``i``
of a batch would no longer equal the single env bit for bit.

The disk cache. numba checks a cached function against the source of the file that defines
it, but a plant's compiled step (``fdi_gym/specs/<plant>.py``) inlines the plant's physics, the
fault stages and the simulation step from other files: editing those would leave a stale
cache. So every fdi-gym function's cache entry is stamped with a hash of the sources of all the
package's compiled code (:data:`COMPILED_SOURCES`, :func:`package_source_stamp`): an edit to
any of them recompiles on the next use. A new module with compiled code outside those belongs
in the list.
"""

from __future__ import annotations

import functools
import hashlib
import os
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

#: The package whose compiled functions share one source stamp.
PACKAGE_ROOT = Path(__file__).resolve().parent
#: Where the package's compiled code lives (files and folders under PACKAGE_ROOT): the stamp
#: covers these, so edits elsewhere (metrics, envs, datasets) keep the caches.
COMPILED_SOURCES = ("_jit.py", "plants", "faults", "simulation.py", "specs")

numba: ModuleType | None
try:
    import numba

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only where numba is missing
    numba = None
    HAVE_NUMBA = False


def _source_files(root: Path) -> list[Path]:
    files = []
    for entry in COMPILED_SOURCES:
        path = root / entry
        files += sorted(path.rglob("*.py")) if path.is_dir() else [path] if path.exists() else []
    return [path for path in files if "__pycache__" not in path.parts]


@functools.lru_cache(maxsize=8)
def _hash_sources(stats: tuple[tuple[str, int, int], ...], root: Path) -> bytes:
    digest = hashlib.sha256()
    for relative, _, _ in stats:
        digest.update(relative.encode())
        digest.update((root / relative).read_bytes())
    return digest.digest()


def package_source_stamp(root: Path = PACKAGE_ROOT) -> bytes:
    """SHA-256 over the names and contents of the ``.py`` files of :data:`COMPILED_SOURCES`
    under ``root`` (re-hashed when a file's size or mtime changes)."""
    stats = []
    for path in _source_files(root):
        status = path.stat()
        stats.append((path.relative_to(root).as_posix(), status.st_mtime_ns, status.st_size))
    return _hash_sources(tuple(stats), root)


def _install_package_stamp() -> None:
    """Prepend numba cache locators that stamp fdi-gym's functions with
    :func:`package_source_stamp` (numba's private locator API; without it, numba's default
    per-file stamp applies and the docs' advice holds: delete the caches after an edit)."""
    try:
        from numba.core import caching
    except ImportError:  # pragma: no cover
        return
    locators = getattr(getattr(caching, "CacheImpl", None), "_locator_classes", None)
    if not isinstance(locators, list):  # pragma: no cover - another numba layout
        return

    class _PackageStamp:
        _py_file: str

        def get_source_stamp(self) -> bytes:
            return package_source_stamp()

        @classmethod
        def from_function(cls, py_func: Any, py_file: str) -> Any:
            if not Path(os.path.abspath(py_file)).is_relative_to(PACKAGE_ROOT):
                return None
            return super().from_function(py_func, py_file)  # type: ignore[misc]

    stamped = [
        type(f"FdiGym{base.__name__}", (_PackageStamp, base), {})
        for base in (caching.UserProvidedCacheLocator, caching.InTreeCacheLocator)
    ]
    if not any(getattr(c, "__name__", "").startswith("FdiGym") for c in locators):
        locators[:0] = stamped


if HAVE_NUMBA:
    _install_package_stamp()


def jit(function: F | None = None, *, inline: bool = False) -> Any:
    """Compile ``function`` in nopython mode (cached on disk) if numba is available.

    ``@jit(inline=True)`` inlines a small function into its compiled callers at numba's level,
    which LLVM needs to vectorise a loop that calls it.
    """

    def decorate(target: F) -> F:
        if numba is None:  # pragma: no cover
            return target
        options: dict[str, Any] = {"cache": True, "nogil": True}
        if inline:
            options["inline"] = "always"
        return numba.njit(**options)(target)

    return decorate if function is None else decorate(function)


# -- random generators in compiled code without unboxing them ------------------------------------
# numba unboxes a ``np.random.Generator`` argument at every call with a few Python-level ctypes
# calls (~7 us per generator): one compiled call per row and block of exogenous draws cost
# more than the draws themselves. So a batch passes its rows' generators once as a table of
# the addresses numba's unboxing would read (:func:`generator_table`), and compiled code
# rebuilds the very same Generator value from a row of it (:func:`generator_at`): the draws
# are numba's on the same bit-generator state, hence numpy's (tests/test_vector.py).
#: The bit generator fields, in the column order of a handle table (numba's model's names).
GENERATOR_HANDLE_FIELDS = (
    "state_address",
    "state",
    "fnptr_next_uint64",
    "fnptr_next_uint32",
    "fnptr_next_double",
    "bit_generator",
)


def _generator_handle(rng: Any) -> tuple[int, ...]:
    import ctypes

    interface = rng.bit_generator.ctypes
    cast = ctypes.c_void_p

    def address(pointer: Any) -> int:
        value = ctypes.cast(pointer, cast).value
        if value is None:  # a NULL function pointer: not a usable bit generator
            raise ValueError(f"{type(rng.bit_generator).__name__} exposes a NULL pointer")
        return value

    return (
        int(interface.state_address),
        int(interface.state.value),
        address(interface.next_uint64),
        address(interface.next_uint32),
        address(interface.next_double),
        int(interface.bit_generator.value),
    )


def _install_generator_handles() -> bool:
    """Register :func:`generator_at` for handle tables in compiled code; False (and the
    generators themselves are passed) where numba's Generator model is not the one this was
    written for."""
    try:
        from numba.core import cgutils, types
        from numba.core.datamodel import default_manager
        from numba.extending import intrinsic, overload
        from numba.np.random import generator_core  # noqa: F401  (registers the models)
    except ImportError:  # pragma: no cover
        return False
    if numba is None:  # pragma: no cover - the caller checks first
        return False
    generator_type = numba.typeof(_np.random.default_rng(0))
    bit_generator_type = types.NumPyRandomBitGeneratorType("bit_generator")
    try:
        bit_fields = tuple(default_manager.lookup(bit_generator_type)._fields)
        fields = tuple(default_manager.lookup(generator_type)._fields)
    except Exception:  # pragma: no cover - another numba layout
        return False
    if bit_fields != ("parent", *GENERATOR_HANDLE_FIELDS) or fields != (
        "bit_generator",
        "meminfo",
        "parent",
    ):  # pragma: no cover
        return False

    @intrinsic
    def _generator_from_row(typingctx, handles, row):
        def codegen(context, builder, signature, args):
            table = context.make_array(signature.args[0])(context, builder, args[0])
            index = args[1]
            bits = cgutils.create_struct_proxy(bit_generator_type)(context, builder)
            bits.parent = cgutils.get_null_value(bits.parent.type)
            width = len(GENERATOR_HANDLE_FIELDS)
            for column, name in enumerate(GENERATOR_HANDLE_FIELDS):
                offset = builder.add(builder.mul(index, index.type(width)), index.type(column))
                value = builder.load(builder.gep(table.data, [offset]))
                setattr(
                    bits,
                    name,
                    builder.bitcast(value, getattr(bits, name).type)
                    if value.type != getattr(bits, name).type
                    else value,
                )
            generator = cgutils.create_struct_proxy(generator_type)(context, builder)
            generator.bit_generator = bits._getvalue()
            # No owner: the batch keeps the Python generators alive while the table is in use.
            generator.meminfo = cgutils.get_null_value(generator.meminfo.type)
            generator.parent = cgutils.get_null_value(generator.parent.type)
            return generator._getvalue()

        if not (
            isinstance(handles, types.Array)
            and handles.ndim == 2
            and handles.dtype == types.uint64
            and handles.layout == "C"
            and isinstance(row, types.Integer)
        ):
            return None
        return generator_type(handles, types.intp), codegen

    @overload(generator_at, inline="always")
    def _generator_at(handles, row):
        if isinstance(handles, types.Array):
            # numba passes the typing context of an @intrinsic itself; mypy sees the Python
            # signature (typingctx, handles, row).
            return lambda handles, row: _generator_from_row(handles, row)  # type: ignore[call-arg]
        return lambda handles, row: handles[row]

    return True


def generator_at(handles: Any, row: int) -> Any:
    """Row ``row``'s generator from a :func:`generator_table` (in compiled code
    the Generator value numba would have unboxed; in Python the generator itself)."""
    return handles[row]


import numpy as _np  # noqa: E402  (used by the installer above)

GENERATOR_HANDLES = (
    numba is not None and not numba.core.config.DISABLE_JIT and _install_generator_handles()
)


def generator_table(size: int) -> Any:
    """A table of ``size`` generators for compiled code, filled by :func:`set_generator` and
    read by :func:`generator_at`: a C-contiguous uint64 array, one row of
    :data:`GENERATOR_HANDLE_FIELDS` per generator; a list of the generators themselves where
    numba is not compiling (or its model differs). The table holds no reference: its owner
    keeps the generators alive while compiled code uses it."""
    if not GENERATOR_HANDLES:
        return [None] * size
    return _np.zeros((size, len(GENERATOR_HANDLE_FIELDS)), dtype=_np.uint64)


def set_generator(table: Any, row: int, rng: Any) -> None:
    """Entry ``row`` of a :func:`generator_table` is now ``rng`` (a ``np.random.Generator``)."""
    if isinstance(table, list):
        table[row] = rng
    else:
        table[row] = _generator_handle(rng)


def kernel_array(values: Any, dtype: Any = _np.float64) -> _np.ndarray:
    """``values`` as the one array type the plants' numpy-facing methods hand their compiled
    kernels: C-contiguous, aligned, writable ``dtype`` (a copy only where ``values`` is not).

    numba compiles, and caches on disk, one machine-code version per argument *type*, and a
    read-only view (``np.broadcast_to``) or a strided one is another type than a plain array.
    With every call canonical, a kernel has one version, which the leaderboard's trusted
    worker compiles into the tree's cache (:meth:`fdi_gym.plants.base.Plant.compile_kernels`)
    before a sandboxed detector process starts from a copy of it: otherwise a detector that
    calls the plant equations with a view compiles them anew in every chunk (seconds each)."""
    return _np.require(values, dtype=dtype, requirements=("C", "A", "W"))
