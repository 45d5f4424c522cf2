"""Headless Chromium for the board's browser test (``tests/test_board_browser.py``) and its
screenshots: Playwright for Python driving the *system* Chromium (Debian's ``chromium``
package, ``/usr/bin/chromium``; Playwright's own downloaded browsers are not used).

Where they are missing: a local run skips the browser test and says what to install; a CI run
(``CI`` set, as ``.ci/run`` runs) fails it, so CI never passes without having run it.
``.ci/run`` installs Chromium with apt-get when it is missing.

Screenshots of a board file (e.g. the docs' ``docs/board.png``)::

    python tests/browser.py board.html docs/board.png [--width 1400] [--height 2400]
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

#: Chromium flags: headless, no sandbox (root in a container), nothing fetched or synced.
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
    "--disable-sync",
)
CANDIDATES = ("/usr/bin/chromium", "/usr/bin/chromium-browser")


def chromium_path() -> str | None:
    """The system Chromium: ``$FDI_CHROMIUM``, Debian's ``/usr/bin/chromium``, or on the PATH."""
    for candidate in (os.environ.get("FDI_CHROMIUM"), *CANDIDATES):
        if candidate and Path(candidate).is_file():
            return candidate
    return shutil.which("chromium") or shutil.which("chromium-browser")


def missing() -> str | None:
    """What is missing for the browser test, or ``None``."""
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "Playwright for Python is not installed (the [dev] extra: playwright)"
    if chromium_path() is None:
        return (
            "no system Chromium (Debian: apt-get install chromium; .ci/run installs it); "
            "set FDI_CHROMIUM to another binary"
        )
    return None


def require() -> None:
    """Skip the calling test when :func:`missing` finds something missing, or fail it in CI
    (``$CI`` set: ``.ci/run`` installs what the browser tests need, so a gap is an error)."""
    import pytest

    problem = missing()
    if problem:
        if os.environ.get("CI"):
            pytest.fail(f"the browser test must run in CI, but: {problem}")
        pytest.skip(problem)


@contextlib.contextmanager
def chromium(width: int, height: int = 900) -> Iterator[Any]:
    """A fresh headless Chromium context (its own temporary profile) with a viewport of
    ``width`` x ``height`` CSS pixels."""
    from playwright.sync_api import sync_playwright

    profile = tempfile.mkdtemp(prefix="fdi-chromium-")
    try:
        with sync_playwright() as playwright:
            context = playwright.chromium.launch_persistent_context(
                profile,
                executable_path=chromium_path(),
                headless=True,
                args=list(CHROMIUM_FLAGS),
                viewport={"width": width, "height": height},
            )
            try:
                yield context
            finally:
                context.close()
    finally:
        shutil.rmtree(profile, ignore_errors=True)


def screenshot(page_file: Path, out: Path, width: int = 1400, height: int | None = None) -> None:
    """A screenshot of ``page_file`` at ``width`` px: the full page, or its top ``height``."""
    with chromium(width, height or 900) as context:
        page = context.new_page()
        page.goto(page_file.resolve().as_uri())
        page.screenshot(path=str(out), full_page=height is None)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("page", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--width", type=int, default=1400)
    parser.add_argument(
        "--height",
        type=int,
        default=None,
        help="clip to the top HEIGHT px (default: the full page)",
    )
    args = parser.parse_args()
    problem = missing()
    if problem:
        raise SystemExit(problem)
    screenshot(args.page, args.out, args.width, args.height)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
