"""How a regenerated results file is compared with the committed one: floats to a tolerance,
everything else exactly.

A reproduction report's numbers pass through BLAS (numpy's OpenBLAS, torch's MKL) and libm,
and OpenBLAS picks its kernel by CPU: a matrix product or a solve gives other last bits on
another CPU, or with ``OPENBLAS_CORETYPE=Sandybridge``. Measured on ``baselines/results/``
(issue 20): ``nnarx.json`` differs from the committed file in 1,079 of its 12,400 values on
another CPU than the one that wrote it (largest relative difference 5.4e-15; the same count on
the project machine in December 2026), and in 2,539 with ``OPENBLAS_CORETYPE=Sandybridge``
(largest 3.5e-12); every string, integer and figure is the same. A byte-for-byte check holds
only on the machine that wrote the file, so the check compares

* every float literal of a text file (``.md``, ``.json``; a literal with a ``.`` or an
  exponent) with :data:`FLOAT_REL_TOL` and :data:`FLOAT_ABS_TOL`
  (``math.isclose(committed, fresh, rel_tol=FLOAT_REL_TOL, abs_tol=FLOAT_ABS_TOL)``);
* everything else exactly: the text between the numbers (keys, strings, layout), integer
  literals, which literal is an integer and which a float, and binary files (the figures'
  PNGs) byte for byte.

1e-9 relative is 300 times the largest difference measured across kernels and far below any
digit a report prints (a change of the method or the weights moves far more digits than
that); the absolute 1e-12 covers values that are zero up to rounding (a difference of two
equal sums), where a relative tolerance means nothing.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

#: Relative tolerance of a float in a regenerated file (see the module docstring for why).
FLOAT_REL_TOL = 1e-9
#: Absolute tolerance of a float in a regenerated file: values that are zero up to rounding.
FLOAT_ABS_TOL = 1e-12
#: The files compared as text (number literals found in them); any other file is compared
#: byte for byte.
TEXT_SUFFIXES = (".md", ".json", ".txt", ".csv")

#: A number literal: optional sign, digits with an optional fraction (or a bare fraction),
# optional exponent. Floats are the literals with a "." or an exponent; the sign is part of
# the literal so that -1e-17 and 1e-17 compare as numbers, not as different text.
NUMBER_LITERAL = re.compile(r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?")


def is_float_literal(literal: str) -> bool:
    """Whether ``literal`` (a match of the number pattern) is written as a float."""
    return "." in literal or "e" in literal or "E" in literal


def floats_close(committed: float, fresh: float) -> bool:
    """The tolerance of this module: ``math.isclose`` with :data:`FLOAT_REL_TOL` and
    :data:`FLOAT_ABS_TOL`."""
    return math.isclose(committed, fresh, rel_tol=FLOAT_REL_TOL, abs_tol=FLOAT_ABS_TOL)


@dataclass
class TextComparison:
    """The outcome of :func:`compare_text`.

    Attributes:
        problems: one line per difference beyond the rules (``line N: ...``), empty if the
            texts agree.
        floats_within_tolerance: float literals whose text differs but whose values agree
            within the tolerance (reported, not a failure).
    """

    problems: list[str] = field(default_factory=list)
    floats_within_tolerance: int = 0


def _split(text: str) -> list[str]:
    """``text`` cut into alternating non-number text and number literals (even indices are
    text, odd indices numbers)."""
    pieces: list[str] = []
    position = 0
    for match in NUMBER_LITERAL.finditer(text):
        pieces += [text[position : match.start()], match.group()]
        position = match.end()
    pieces.append(text[position:])
    return pieces


def _line_of(pieces: list[str], index: int, offset: int = 0) -> int:
    """The line (1-based) of character ``offset`` of ``pieces[index]``."""
    return (
        1 + sum(piece.count("\n") for piece in pieces[:index]) + pieces[index][:offset].count("\n")
    )


def _common_prefix(x: str, y: str) -> int:
    return next(
        (k for k, (u, v) in enumerate(zip(x, y, strict=False)) if u != v), min(len(x), len(y))
    )


def compare_text(committed: str, fresh: str, max_problems: int = 3) -> TextComparison:
    """Compare two texts: float literals within the tolerance, everything else exactly.

    Args:
        committed: the committed file's text.
        fresh: the regenerated file's text.
        max_problems: stop after this many problems (the first ones, in text order).

    Returns:
        A :class:`TextComparison`; its ``problems`` name the line (of the committed text) and
        both values of each difference.
    """
    a, b = _split(committed), _split(fresh)
    out = TextComparison()
    for index, (x, y) in enumerate(zip(a, b, strict=False)):
        if x == y:
            continue
        offset = 0
        if index % 2 == 1 and is_float_literal(x) and is_float_literal(y):
            if floats_close(float(x), float(y)):
                out.floats_within_tolerance += 1
                continue
            what = f"{x} != {y} (beyond rel {FLOAT_REL_TOL:g} / abs {FLOAT_ABS_TOL:g})"
        elif index % 2 == 1:
            what = f"{x} != {y} (an integer literal is compared exactly)"
        else:
            offset = _common_prefix(x, y)
            # From the start of the differing line, so that the excerpt reads in context.
            start = x.rfind("\n", 0, offset) + 1
            what = f"text {_excerpt(x[start:])} != {_excerpt(y[start:])}"
        out.problems.append(f"line {_line_of(a, index, offset)}: {what}")
        if len(out.problems) >= max_problems:
            return out
    if len(a) != len(b):
        index = min(len(a), len(b)) - 1
        out.problems.append(
            f"line {_line_of(a, index)}: the texts have different numbers of "
            f"numbers ({len(a) // 2} committed, {len(b) // 2} regenerated)"
        )
    return out


def _excerpt(text: str, limit: int = 40) -> str:
    return repr(text if len(text) <= limit else text[: limit - 3] + "...")
