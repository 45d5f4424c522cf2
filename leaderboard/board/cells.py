"""The cells of the board's tables as text, shared by the Markdown and the HTML board."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from fdi_gym.metrics import RANKING_METRIC
from fdi_gym.metrics.uncertainty import (
    BOOTSTRAP_RESAMPLES,
    CONFIDENCE,
    Estimate,
)
from leaderboard.board.tables import (
    INTERVAL_METRICS,
    POINT_METRICS,
    Row,
    Table,
    macro_value,
    pair_sum,
)
from leaderboard.records import SCORING_VERSION


def fmt_number(value: float | None, precision: int = 3, signed: bool = False) -> str:
    if value is None or np.isnan(value):
        return "-"
    return format(value + 0.0, f"{'+' if signed else ''}.{precision}f")  # + 0.0: no "-0.000"


def fmt_interval(est: Estimate | None, precision: int = 3, signed: bool = False) -> str:
    if est is None:
        return "-"
    if np.isnan(est.low):
        return fmt_number(est.value, precision, signed)
    value, low, high = (fmt_number(v, precision, signed) for v in (est.value, est.low, est.high))
    return f"{value} [{low}, {high}]"


#: The mark of a ranked row without evidence of detection (:attr:`Row.no_evidence`).
NO_EVIDENCE = "no evidence of detection"


def rank_range(row: Row) -> str:
    """The rank range alone (``"3-4"``; ``"-"`` if unranked)."""
    if row.rank is None:
        return "-"
    lo, hi = row.rank
    return str(lo) if lo == hi else f"{lo}-{hi}"


WITHDRAWN = "withdrawn"


def rank_text(row: Row, table: Table | None = None) -> str:
    """The rank range, marked when the row shows no evidence of detection; ``withdrawn`` for a
    withdrawn row of ``table``."""
    if table is not None and row.name in table.withdrawn_reasons:
        return WITHDRAWN
    text = rank_range(row)
    return f"{text}, {NO_EVIDENCE}" if row.rank is not None and row.no_evidence else text


HEADERS = (
    ["rank", "detector"]
    + [f"{m.label} [95% CI]" for m in INTERVAL_METRICS[:1]]
    + ["vs. next row (paired) [95% CI]", "ceiling - score"]
    + [f"{m.label} [95% CI]" for m in INTERVAL_METRICS[1:]]
    + [m.label for m in POINT_METRICS]
    + ["episodes", "isolation", "sha256", "date"]
)


def score_cells(
    row: Row, table: Table, name: Callable[[str], str], ceiling: bool = False
) -> list[str]:
    run = row.run
    score = row.estimates[RANKING_METRIC.name]
    gap = "-"
    if table.ceiling is not None and not ceiling:
        gap = fmt_number(table.ceiling.estimates[RANKING_METRIC.name].value - score.value)
    return (
        [
            ("ceiling" if ceiling else rank_text(row, table)),
            name(run["name"]) + (" (privileged)" if ceiling else ""),
            fmt_interval(score, RANKING_METRIC.precision),
            fmt_interval(row.to_next, RANKING_METRIC.precision, signed=True),
            gap,
        ]
        + [fmt_interval(row.estimates[m.name], m.precision) for m in INTERVAL_METRICS[1:]]
        + [fmt_number(macro_value(run, m), m.precision) for m in POINT_METRICS]
        + [
            str(run["n_episodes"]),
            run["isolation_tier"],
            run["submission_sha256"][:12],
            run["finished_at"][:10],
        ]
    )


PAIRS_TEXT = (
    "Look-alike pairs (`docs/confusable_pairs.md`, measured by "
    "`python -m baselines.reference.oracle.confusion`): the sum of the two classes' "
    "terms. A detector can trade one class of a pair for the other (name both as one "
    "of them); compare pair sums, not a per-class win."
)


def pair_header(table: Table) -> list[str]:
    return ["detector"] + [
        f"{a} {table.class_names[a]} + {b} {table.class_names[b]}" for a, b in table.pairs
    ]


def pair_cells(
    row: Row, table: Table, name: Callable[[str], str], ceiling: bool = False
) -> list[str]:
    return [name(row.name) + (" (ceiling)" if ceiling else "")] + [
        fmt_number(pair_sum(row, pair)) for pair in table.pairs
    ]


def class_header(table: Table) -> list[str]:
    return ["detector"] + [f"{c} {n}" for c, n in table.class_names.items()]


def class_cells(
    row: Row, table: Table, name: Callable[[str], str], ceiling: bool = False
) -> list[str]:
    per_class = row.run["aggregate"]["per_class"]
    return [name(row.name) + (" (ceiling)" if ceiling else "")] + [
        fmt_number(per_class.get(str(c), {}).get(RANKING_METRIC.name)) for c in table.class_names
    ]


def intro_lines() -> list[str]:
    return [
        "Ranking: the **isolation score** (`fdi_gym.metrics.score`, scoring version "
        f"{SCORING_VERSION}): mean over fault classes of (isolation credit in the class's "
        "detection window after the onset - pre-fault false-alarm charge) minus the false-alarm "
        "charge of the fault-free episodes; every false alarm is charged by its steps and "
        "once more each time it is raised. 1.0 is perfect, never alarming is 0, and no fixed "
        "decision sequence scores above 0 (tested, and checked on every official split). "
        f"Intervals: {CONFIDENCE:.0%} stratified bootstrap over episodes "
        f"({BOOTSTRAP_RESAMPLES} resamples, seeded by the split). Rows whose paired difference "
        "is not significant share a rank range; a row whose interval includes 0 is marked "
        f'"{NO_EVIDENCE}" and ranked with the never-alarm floor. Only test runs on secret '
        "seeds are ranked; the ceiling is a "
        "privileged reference that knows the true plant (never ranked). Definitions, splits "
        "and the evaluation protocol: [leaderboard/README.md](leaderboard/README.md).",
    ]
