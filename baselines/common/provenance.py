"""Where a report's numbers come from: a check that every number of its prose is in its JSON.

A reproduction report writes its results JSON and renders its Markdown from that JSON as
written (``markdown(json.loads(text), wall_s)``), so the Markdown is a function of the JSON
and of the generator's code. What the code can still add is a number typed into a template
("converged to 4 digits"). :func:`unsourced_numbers` finds those by perturbation: it renders
the report twice, from the JSON and from a copy with every number changed
(:func:`perturbed`), aligns the two texts, and lists each number of the prose that came out
the same both times. Such a number did not come from the JSON; it passes only if it is

in a piece of text the whitelist removes first: :data:`REFERENCE_PATTERNS` (section, table,
equation and figure references, exponents, units) and the report's own short list (formula
fragments, the paper's table coordinates that name a scenario, a metric's name), each pattern
with its reason in the generator.

Numbers in code (inline or fenced) and digits inside identifiers (``NN1``, ``f11``,
``level1_bias``, ``t_hor``) are not prose numbers. A number that the perturbation does change
is from the JSON by construction.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Callable, Iterable
from typing import Any

#: A prose number: optional sign, digits, optional fraction and exponent; not part of an
#: identifier (no letter, digit or underscore just before it, nor a "word." / "word-" prefix:
#: "NN1", "k-1", "x_l").
PROSE_NUMBER = re.compile(r"(?<![\w])(?<!\w\.)(?<!\w-)[-+]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")
#: References and labels every report may contain (removed before the numbers are read).
REFERENCE_PATTERNS = (
    r"^Regeneration wall time:.*$",
    r"\bTables? \d+(?:-\d+)?",
    r"\bFigs?\. \d+(?:-\d+)?(?: ?[a-c](?:/[a-c])?)?",
    r"\b[Ee]qs?\. \(\d+\)(?:-\(\d+\))?",
    r"\^-?\d+",
    r"\b1/V\b",
    r"§[IVX]+(?:\.[A-Z])?(?:\.\d+)?",
    r"\bsection \d+",
    r"\bissue \d+(?: item \d+)?",
)
_CODE = re.compile(r"```.*?```|`[^`\n]*`", re.DOTALL)


def perturbed(obj: Any) -> Any:
    """``obj`` (parsed JSON) with every number changed: floats away from zero, ``x * 1.37 +
    0.77`` for ``x >= 0`` and ``x * 1.37 - 0.77`` below (no fixed point, and every value moves
    by at least 0.77, so that no printed value survives, not even one rounded to an integer),
    integers by ``+ 1``; booleans, strings and ``None`` unchanged (so that
    the generator's branches still run). :data:`KEEP_KEYS` (integers used as indices) are left
    alone."""
    if isinstance(obj, dict):
        return {k: (v if k in KEEP_KEYS else perturbed(v)) for k, v in obj.items()}
    if isinstance(obj, list):
        return [perturbed(v) for v in obj]
    if isinstance(obj, bool) or obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, int):
        return obj + 1
    if isinstance(obj, float):
        return obj * 1.37 + (0.77 if obj >= 0 else -0.77)
    return obj


#: JSON keys whose integers index a list of the same JSON (a class id into the class names):
#: perturbing them would only break the rendering.
KEEP_KEYS = frozenset({"fault_class"})


def prose(text: str, whitelist: Iterable[str] = ()) -> str:
    """``text`` without code spans and blocks, and without the whitelisted pieces
    (:data:`REFERENCE_PATTERNS` and ``whitelist``, regular expressions), each replaced by a
    space so that the numbers around them stay apart."""
    text = _CODE.sub(" ", text)
    # The report's own patterns first: they may span what a reference pattern would cut.
    for pattern in (*whitelist, *REFERENCE_PATTERNS):
        text = re.sub(pattern, " ", text, flags=re.MULTILINE)
    return text


#: Any digit run (with its fraction and exponent), prose number or not: the texts are aligned
#: between all of them, so that a digit inside an identifier or a "24-8-1" that the
#: perturbation changes does not break the alignment of the prose numbers around it.
ANY_NUMBER = re.compile(r"\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")


def _tokens(text: str) -> tuple[list[str], list[bool]]:
    """``text`` cut into alternating text and digit runs (odd indices are digit runs), and for
    each digit run whether it is (the end of) a prose number."""
    prose_ends = {m.end() for m in PROSE_NUMBER.finditer(text)}
    out, is_prose, position = [], [], 0
    for match in ANY_NUMBER.finditer(text):
        out += [text[position : match.start()], match.group()]
        is_prose.append(match.end() in prose_ends)
        position = match.end()
    return [*out, text[position:]], is_prose


def unsourced_numbers(
    render: Callable[[dict[str, Any]], str], result: dict[str, Any], whitelist: Iterable[str] = ()
) -> list[str]:
    """The prose numbers of ``render(result)`` that are not from ``result`` (see the module
    docstring), one ``line N: number in '...context...'`` entry each, in text order.

    Args:
        render: the report's Markdown as a function of its parsed JSON.
        result: the parsed JSON.
        whitelist: the report's own regular expressions of text to skip (formula fragments,
            quoted paper text), on top of :data:`REFERENCE_PATTERNS`.
    """
    whitelist = tuple(whitelist)
    original = prose(render(result), whitelist)
    changed = prose(render(perturbed(result)), whitelist)
    (a, prose_a), (b, _) = _tokens(original), _tokens(changed)
    # Align the texts between the numbers (the numbers differ by design); a number is
    # compared with its counterpart when the text on both sides of it is aligned.
    text_a, text_b = a[0::2], b[0::2]
    out = []
    matcher = difflib.SequenceMatcher(None, text_a, text_b, autojunk=False)
    for block in matcher.get_matching_blocks():
        for o in range(block.size - 1):
            i, j = 2 * (block.a + o) + 1, 2 * (block.b + o) + 1
            if prose_a[block.a + o] and a[i] == b[j]:
                line = 1 + "".join(a[:i]).count("\n")
                context = (a[i - 1][-30:] + a[i] + a[i + 1][:30]).replace("\n", " ")
                out.append(f"line {line}: {a[i]} in '{context}'")
    return out


def _leaves(obj: Any) -> list[Any]:
    if isinstance(obj, dict):
        return [x for v in obj.values() for x in _leaves(v)]
    if isinstance(obj, list):
        return [x for v in obj for x in _leaves(v)]
    return [obj] if isinstance(obj, (int, float)) and not isinstance(obj, bool) else []
