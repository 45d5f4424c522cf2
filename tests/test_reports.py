"""Tests of the reproduction reports (``python -m baselines.report``) and what they share."""

from __future__ import annotations

import math
import re

import pytest

from baselines.common.regeneration import NUMBER_LITERAL, compare_text, is_float_literal
from baselines.common.reporting import (
    WALL_TIME_PREFIX,
    binary_divergence,
    detection_probability_bound,
    mask_wall_time,
    wall_time_line,
)
from baselines.report import REPORT_PREFIXES, RESULTS_DIR, compare, differences, regenerate


def test_detection_probability_bound_is_the_largest_beta_the_information_allows():
    alpha = 0.03
    assert detection_probability_bound(0.0, alpha) == pytest.approx(alpha)
    for info in (0.14, 0.37, 1.0, 3.0):
        beta = detection_probability_bound(info, alpha)
        assert alpha < beta < 1.0
        assert binary_divergence(beta, alpha) == pytest.approx(info, rel=1e-9)
    # Enough information for a sure detection: d(1 || alpha) = ln(1 / alpha).
    assert detection_probability_bound(math.log(1 / alpha) + 1e-9, alpha) == 1.0
    with pytest.raises(ValueError, match="false_alarm_probability"):
        detection_probability_bound(1.0, 0.0)
    with pytest.raises(ValueError, match="information_nats"):
        detection_probability_bound(-1.0, 0.1)


def test_check_masks_only_the_wall_time_line(tmp_path):
    committed, fresh = tmp_path / "committed", tmp_path / "fresh"
    for d, seconds in ((committed, 12.0), (fresh, 345.0)):
        d.mkdir()
        (d / "nnarx.md").write_text(f"# r\n\n{wall_time_line(seconds, 'this report')}\n\nx 1\n")
        (d / "nnarx.json").write_text("{}\n")
    assert mask_wall_time((committed / "nnarx.md").read_text()).count(WALL_TIME_PREFIX) == 1
    assert differences(committed, fresh) == []
    (fresh / "nnarx.md").write_text((fresh / "nnarx.md").read_text().replace("x 1", "x 2"))
    (fresh / "dynamic_nn.md").write_text("new\n")
    (committed / "nnarx_old.png").write_bytes(b"png")
    assert differences(committed, fresh) == [
        "dynamic_nn.md: generated but not committed",
        "nnarx.md: differs from the regeneration: line 5: 1 != 2 (an integer literal is "
        "compared exactly)",
        "nnarx_old.png: committed but no longer generated",
    ]


def _scaled_floats(text: str, factor: float) -> str:
    """``text`` with every float literal multiplied by ``factor`` (what another BLAS kernel
    does to a report's last bits, exaggerated)."""
    return NUMBER_LITERAL.sub(
        lambda m: repr(float(m.group()) * factor) if is_float_literal(m.group()) else m.group(),
        text,
    )


def test_floats_within_the_tolerance_are_equal_and_a_real_change_is_not(tmp_path):
    """The committed nnarx.json with every float moved by 1e-11 relative (3 times the largest
    difference measured under OPENBLAS_CORETYPE=Sandybridge) is equal; one float moved by
    1e-6, an integer moved by one, a changed key or a float written as an integer is a
    difference, named with its line."""
    committed_text = (RESULTS_DIR / "nnarx.json").read_text()
    committed, fresh = tmp_path / "committed", tmp_path / "fresh"
    committed.mkdir()
    fresh.mkdir()
    (committed / "nnarx.json").write_text(committed_text)
    moved = _scaled_floats(committed_text, 1 + 1e-11)
    assert moved != committed_text
    (fresh / "nnarx.json").write_text(moved)
    diffs, within = compare(committed, fresh)
    assert diffs == []
    assert within > 10_000  # nearly every one of the report's floats was moved

    lines = committed_text.splitlines(keepends=True)
    float_line = next(
        i
        for i, line in enumerate(lines)
        if re.fullmatch(r'\s*"[a-z_0-9]+": -?\d+\.\d+,?\n', line)
        and float(line.split(":")[1].strip(" ,\n")) != 0.0
    )
    int_line = next(i for i, line in enumerate(lines) if re.fullmatch(r"\s*\d+,?\n", line))
    key_line = next(i for i, line in enumerate(lines) if '"env_id"' in line)
    changes = {
        float_line: (_scaled_floats(lines[float_line], 1 + 1e-6), "beyond rel 1e-09 / abs 1e-12"),
        int_line: (
            NUMBER_LITERAL.sub(lambda m: str(int(m.group()) + 1), lines[int_line]),
            "an integer literal is compared exactly",
        ),
        key_line: (lines[key_line].replace('"env_id"', '"env_name"'), "text"),
    }
    for index, (line, expected) in changes.items():
        changed = [*lines[:index], line, *lines[index + 1 :]]
        (fresh / "nnarx.json").write_text("".join(changed))
        (diff,) = differences(committed, fresh)
        assert diff.startswith(f"nnarx.json: differs from the regeneration: line {index + 1}: ")
        assert expected in diff, diff
    # A float that comes back written as an integer (or the reverse) is another value's type.
    assert compare_text('{"a": 1.0}', '{"a": 1}').problems == [
        "line 1: 1.0 != 1 (an integer literal is compared exactly)"
    ]
    # Values that are zero up to rounding: the absolute tolerance.
    assert compare_text("x = 1e-17", "x = -3e-16").problems == []
    assert compare_text("x = 1e-17", "x = 1e-11").problems != []


def test_a_changed_figure_is_a_difference(tmp_path):
    committed, fresh = tmp_path / "committed", tmp_path / "fresh"
    for d, data in ((committed, b"\x89PNG 1"), (fresh, b"\x89PNG 2")):
        d.mkdir()
        (d / "nnarx_fig.png").write_bytes(data)
    assert differences(committed, fresh) == [
        "nnarx_fig.png: differs from the regeneration (binary, compared byte for byte)"
    ]


@pytest.mark.slow
@pytest.mark.committed_results
@pytest.mark.parametrize("report", REPORT_PREFIXES)
def test_committed_results_equal_a_regeneration(report, tmp_path):
    """``python -m baselines.report --check``, one report at a time: every committed file of
    the report in baselines/results/ is what its generator writes from the committed weights,
    floats to baselines.common.regeneration's tolerance (about a minute on one core each).
    ``scripts/bootstrap.py test`` runs it a second time under
    ``OPENBLAS_CORETYPE=Sandybridge``, whose kernels give other last bits."""
    regenerate(tmp_path, (report,))
    assert differences(RESULTS_DIR, tmp_path, (report,)) == []
