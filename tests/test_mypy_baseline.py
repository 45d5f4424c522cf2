"""scripts/mypy_baseline.py: a new mypy error in baselines fails CI, and so does a fixed one that
the baseline still lists (the baseline only shrinks)."""

from __future__ import annotations

import importlib.util
from collections import Counter
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parent.parent / "scripts" / "mypy_baseline.py"


@pytest.fixture
def tool(tmp_path, monkeypatch):
    spec = importlib.util.spec_from_file_location("mypy_baseline_under_test", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    monkeypatch.setattr(module, "BASELINE", tmp_path / "mypy-baseline.txt")
    return module


def test_positions_and_line_references_are_dropped(tool):
    line = 'baselines/x.py:12:5: error: Name "f" already defined on line 3  [no-redef]'
    assert (
        tool.normalise(line)
        == 'baselines/x.py: error: Name "f" already defined on line N  [no-redef]'
    )
    assert tool.normalise("baselines/x.py:12: note: See https://mypy.rtfd.io") is None


def test_a_new_error_fails_and_a_fixed_one_still_listed_fails(tool, monkeypatch, capsys):
    known = ["baselines/a.py: error: one  [arg-type]", "baselines/a.py: error: one  [arg-type]"]
    monkeypatch.setattr(tool, "current_errors", lambda: Counter(known))
    assert tool.main(["update"]) == 0
    assert tool.BASELINE.read_text().splitlines() == known
    assert tool.main(["check"]) == 0
    # The same message once more is a new error, though the text is already listed.
    monkeypatch.setattr(tool, "current_errors", lambda: Counter([*known, known[0]]))
    assert tool.main(["check"]) == 1
    assert "new: baselines/a.py: error: one  [arg-type]" in capsys.readouterr().out
    # One of the two fixed: the baseline must be updated to the one left.
    monkeypatch.setattr(tool, "current_errors", lambda: Counter(known[:1]))
    assert tool.main(["check"]) == 1
    assert "fixed (remove it from the baseline)" in capsys.readouterr().out
    assert tool.main(["nonsense"]) == 2
