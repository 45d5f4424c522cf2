"""Tests of the reproduction reports (``python -m baselines.report``) and what they share."""

from __future__ import annotations

import math

import pytest

from baselines.common.reporting import (
    WALL_TIME_PREFIX,
    binary_divergence,
    detection_probability_bound,
    mask_wall_time,
    wall_time_line,
)
from baselines.report import REPORT_PREFIXES, RESULTS_DIR, differences, regenerate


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
        "nnarx.md: differs from the regeneration",
        "nnarx_old.png: committed but no longer generated",
    ]


@pytest.mark.slow
@pytest.mark.parametrize("report", REPORT_PREFIXES)
def test_committed_results_equal_a_regeneration(report, tmp_path):
    """``python -m baselines.report --check``, one report at a time: every committed file of
    the report in baselines/results/ is what its generator writes from the committed weights
    (about a minute on one core for dynamic_nn, several for nnarx)."""
    regenerate(tmp_path, (report,))
    assert differences(RESULTS_DIR, tmp_path, (report,)) == []
