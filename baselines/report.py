"""Regenerate ``baselines/results/`` -- every paper-reproduction report -- in one command.

    python -m baselines.report

runs ``python -m baselines.nnarx.report`` (messai2005 Tables 2-7) and
``python -m baselines.dynamic_nn.report`` (patan2007 Table 2) with their defaults, from the
committed weights: Markdown, JSON and PNG figures.
"""

from __future__ import annotations

from baselines.dynamic_nn import report as dynamic_nn_report
from baselines.nnarx import report as nnarx_report


def main() -> None:
    nnarx_report.main([])
    dynamic_nn_report.main([])


if __name__ == "__main__":
    main()
