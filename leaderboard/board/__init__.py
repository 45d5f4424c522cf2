"""Render the board: Markdown (``LEADERBOARD.md``) and a static HTML page, from the store.

Per env, from the latest successful official run of each row name:

* **ranked**: test-split runs on the *secret* seeds only, ordered by the ranking score
  (``fdi_gym.metrics.registry.RANKING_METRIC``), every score with its 95 % stratified bootstrap
  interval, ranks as intervals (rows the data cannot tell apart share a rank), and each row's
  paired difference to the next one;
* **ceiling**: the run on the same episodes of the privileged reference that scores best on
  the env's dev split, per env and per fault class, next to the rows (never ranked);
* **unranked**: dev runs and test runs on public seeds (a detector can recompute those
  episodes), with intervals but no rank.

Runs scored under an earlier scoring version, unofficial runs (fewer or shortened episodes,
named suites) and failed runs are not ranked; failed runs are listed. Text that comes from a
submission (row names, specs, messages) goes through :mod:`leaderboard.untrusted` for
Markdown and ``html.escape`` for HTML. The bootstrap is seeded from the split's seed
commitment, so the same store always renders the same board.

The modules: :mod:`~leaderboard.board.tables` (what a table holds), :mod:`~leaderboard.board.cells`
(its cells as text), :mod:`~leaderboard.board.markdown`, :mod:`~leaderboard.board.svg` and
:mod:`~leaderboard.board.page` (the HTML page, with ``board.css`` and ``board.js``).
"""

from leaderboard.board.markdown import (
    SUMMARY_BEGIN,
    SUMMARY_END,
    render_markdown,
    render_summary,
    replace_summary,
)
from leaderboard.board.page import render_html
from leaderboard.board.tables import Row, Table, build_tables

__all__ = [
    "SUMMARY_BEGIN",
    "SUMMARY_END",
    "Row",
    "Table",
    "build_tables",
    "render_html",
    "render_markdown",
    "render_summary",
    "replace_summary",
]
