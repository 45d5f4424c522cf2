"""The one compile decorator of the package: numba's ``njit`` when numba is installed.

The per-step physics and fault hooks are written once, as plain Python loops over the batch
rows, and compiled by numba (see ``benchmarks/README.md`` for why: numpy's per-call overhead
on ``(1, n)`` arrays made a single env ~60x slower than CartPole-v1). Without numba (or with
``NUMBA_DISABLE_JIT=1``) the same functions run as ordinary Python: identical numbers, since
both evaluate the same IEEE-754 double operations in the same order, only much slower.

No ``fastmath``: it would let LLVM reorder and contract floating-point operations, which could
make the vectorised loop body and its scalar remainder round differently -- and then row ``i``
of a batch would no longer equal the single env bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

try:
    import numba

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only where numba is missing
    numba = None
    HAVE_NUMBA = False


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
