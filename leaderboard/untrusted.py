"""Text that comes from a submission is untrusted: the one place that makes it safe to store,
print and render.

A submission controls its row name (``--name``), its spec text, and everything its detector
process prints or raises. None of it may forge a board row, inject HTML or Markdown, move the
operator's terminal cursor, or make a file "binary". Every such string passes through one of
these functions before it is stored (:func:`one_line`), printed (:func:`terminal_text`) or
rendered (:func:`markdown_cell`, and ``html.escape`` for HTML: browsers link no bare text).
"""

from __future__ import annotations

import re
import unicodedata
from itertools import pairwise

#: Row names: a letter or digit, then letters, digits and ``. _ + -``; at most 64 characters.
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._+-]{0,63}")
NAME_RULE = (
    "a letter or digit followed by up to 63 letters, digits, '.', '_', '+' or '-' "
    "(no spaces, no markup)"
)
#: Longest stored message of a failed run (one line), characters.
MESSAGE_LIMIT = 600

# ANSI/VT escape sequences (CSI ... final byte, OSC ... BEL/ST, and two-byte ESC x).
_ESCAPES = re.compile(r"\x1b\[[0-?]*[ -/]*[@-~]|\x1b\][^\x07\x1b]*(?:\x07|\x1b\\)?|\x1b.?")
#: Markdown's inline syntax in GitHub's dialect: escapes, code, emphasis, links, table cells,
#: headings and issue references, strikethrough (``~``) and math (``$``).
_MARKDOWN_SPECIAL = re.compile(r"([\\`*_\[\]|#~$])")


class RowNameError(ValueError):
    """A row name outside :data:`NAME_PATTERN`."""


def _strip_controls(text: str, keep_newlines: bool) -> str:
    text = _ESCAPES.sub("", text)
    out = []
    for char in text:
        if char == "\n" and keep_newlines:
            out.append(char)
        elif char in "\t\r\n\v\f":
            out.append(" ")
        elif unicodedata.category(char) in ("Cc", "Cf", "Cs", "Co", "Cn", "Zl", "Zp"):
            continue  # controls, format characters (bidi overrides), surrogates, unassigned
        else:
            out.append(char)
    return "".join(out)


def one_line(text: object, limit: int = MESSAGE_LIMIT) -> str:
    """``text`` as one printable line: escape sequences and control characters removed, line
    breaks and tabs turned into spaces, runs of spaces collapsed, at most ``limit``
    characters (cut ones end in ``...``)."""
    line = " ".join(_strip_controls(str(text), keep_newlines=False).split())
    return line if len(line) <= limit else line[: max(0, limit - 3)] + "..."


def terminal_text(text: object, limit: int = 20_000) -> str:
    """``text`` for the operator's terminal: line breaks kept, every other control character
    and escape sequence removed, at most ``limit`` characters."""
    cleaned = _strip_controls(str(text), keep_newlines=True)
    return cleaned if len(cleaned) <= limit else cleaned[: limit - 3] + "..."


#: Where GitHub would turn submitted text into a link (issue 21): the ``//`` after a scheme's
#: colon (``https://``, ``ftp://``, ...), the ``.`` after ``www`` (any case), and what follows
#: an ``@`` (e-mail addresses, ``mailto:``/``xmpp:``, mentions). Both of GitHub's linkers need
#: the trigger in one run of text: cmark-gfm's extended autolinks when it parses, and the
#: linkers that run on the parsed text, where backslash escapes and entities are already
#: resolved (so escaping cannot stop them).
_AUTOLINK_BREAKS = re.compile(r"(?<=:)(?=//)|(?<=[Ww]{3})(?=\.)|(?<=@)")
#: The break: an empty HTML element (word-break opportunity) that splits the text there, so no
#: link can span it, and renders as nothing: the cell reads, and copies, as the literal text.
AUTOLINK_BREAK = "<wbr>"


def markdown_text(text: object, limit: int = MESSAGE_LIMIT) -> str:
    """``text`` as literal Markdown inline text, on one line: :func:`one_line`, then HTML's
    ``& < >`` as entities, Markdown's ``\\ ` * _ [ ] | # ~ $`` backslash-escaped, and every autolink
    trigger (:data:`_AUTOLINK_BREAKS`) split by :data:`AUTOLINK_BREAK`; so it renders as the
    literal text, links nowhere, and cannot end a table cell, the row or the table."""
    line = one_line(text, limit)
    inner = sorted({m.start() for m in _AUTOLINK_BREAKS.finditer(line)} - {0, len(line)})
    cuts = [0, *inner, len(line)]
    return AUTOLINK_BREAK.join(_escaped(line[a:b]) for a, b in pairwise(cuts))


def _escaped(piece: str) -> str:
    piece = piece.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    return _MARKDOWN_SPECIAL.sub(r"\\\1", piece)


def markdown_cell(text: object, limit: int = MESSAGE_LIMIT) -> str:
    """``text`` as the content of one Markdown table cell (:func:`markdown_text`)."""
    return markdown_text(text, limit)


def check_name(name: object) -> str:
    """``name`` if it is a valid row name, else :class:`RowNameError` saying what is allowed."""
    if not isinstance(name, str) or NAME_PATTERN.fullmatch(name) is None:
        shown = one_line(repr(name), 80)
        raise RowNameError(f"invalid row name {shown}: a name is {NAME_RULE}")
    return name
