"""One version everywhere, and the project files a user looks for (issue 20, point 8):
``fdi_gym.__version__`` (what pyproject.toml reads), the newest released section of
CHANGELOG.md and CITATION.cff agree; LICENSE is the MIT license pyproject declares; no
placeholder URL is left anywhere."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

import fdi_gym

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    tomllib = pytest.importorskip("tomli")

REPO = Path(__file__).resolve().parent.parent
PYPROJECT = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
RELEASE = re.compile(r"^## \[(\d+\.\d+\.\d+)\] - (\d{4}-\d{2}-\d{2})$", re.MULTILINE)


def _cff_field(name: str) -> str:
    match = re.search(
        rf'^{name}:\s*"?([^"\n]+?)"?\s*$',
        (REPO / "CITATION.cff").read_text(encoding="utf-8"),
        re.MULTILINE,
    )
    assert match, f"CITATION.cff has no top-level {name}"
    return match.group(1)


def test_pyproject_reads_the_one_version():
    assert "version" not in PYPROJECT["project"]
    assert "version" in PYPROJECT["project"]["dynamic"]
    assert PYPROJECT["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "fdi_gym.__version__"}
    assert re.fullmatch(r"\d+\.\d+\.\d+", fdi_gym.__version__)


def test_the_version_is_the_newest_changelog_release_and_the_citations():
    changelog = (REPO / "CHANGELOG.md").read_text(encoding="utf-8")
    headings = re.findall(r"^## (.+)$", changelog, re.MULTILINE)
    assert headings[0] == "[Unreleased]"
    releases = RELEASE.findall(changelog)
    assert len(releases) == len(headings) - 1, "every other section is '## [X.Y.Z] - date'"
    versions = [tuple(int(x) for x in version.split(".")) for version, _ in releases]
    assert versions == sorted(versions, reverse=True), "newest release first"
    dates = [date for _, date in releases]
    assert dates == sorted(dates, reverse=True)
    newest, released = releases[0]
    assert fdi_gym.__version__ == newest
    assert _cff_field("version") == newest
    assert _cff_field("date-released") == released


def test_license_and_urls():
    assert PYPROJECT["project"]["license"] == "MIT"
    text = (REPO / "LICENSE").read_text(encoding="utf-8")
    assert text.startswith("MIT License\n")
    assert "Copyright (c) 2026 The fdi-gym authors" in text
    assert _cff_field("license") == "MIT"
    # No invented homepage: a URL is given only where a real public one exists.
    tracked = subprocess.run(
        ["git", "-C", str(REPO), "grep", "-l", "-I", "example" + ".invalid"],
        capture_output=True,
        text=True,
    )
    if tracked.returncode not in (0, 1):
        pytest.skip(f"git grep failed: {tracked.stderr.strip()}")
    assert tracked.stdout.split() == []
    for url in PYPROJECT["project"].get("urls", {}).values():
        assert url.startswith("https://") and ".invalid" not in url


def test_citation_cff_has_the_required_fields():
    """CFF 1.2.0's required keys and their shapes (the file was validated against the full
    schema with ``cffconvert --validate``, cffconvert 2.0.0; that tool is not a dependency)."""
    yaml = pytest.importorskip("yaml")
    cff = yaml.safe_load((REPO / "CITATION.cff").read_text(encoding="utf-8"))
    assert cff["cff-version"] == "1.2.0"
    assert isinstance(cff["message"], str) and cff["message"].strip()
    assert isinstance(cff["title"], str) and cff["title"].strip()
    assert cff["authors"] and all("name" in a or "family-names" in a for a in cff["authors"])
    assert str(cff["version"]) == fdi_gym.__version__
    for reference in cff.get("references", []):
        assert {"type", "title", "authors"} <= set(reference)
