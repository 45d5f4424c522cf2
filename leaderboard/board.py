"""Render the board: Markdown (``LEADERBOARD.md``) and a static HTML page, from the store.

Per env, from the latest successful official run of each row name:

* **ranked**: test-split runs on the *secret* seeds only, ordered by the ranking score
  (``fdi_gym.metrics.registry.RANKING_METRIC``), every score with its 95 % stratified bootstrap
  interval, ranks as intervals (rows the data cannot tell apart share a rank), and each row's
  paired difference to the next one;
* **ceiling**: the privileged reference's run on the same episodes, per env and per fault
  class, next to the rows (never ranked);
* **unranked**: dev runs and test runs on public seeds (a detector can recompute those
  episodes), with intervals but no rank.

Runs scored under an earlier scoring version, unofficial runs (fewer or shortened episodes,
named suites) and failed runs are not ranked; failed runs are listed. Text that comes from a
submission (row names, specs, messages) goes through :mod:`leaderboard.untrusted` for
Markdown and ``html.escape`` for HTML. The bootstrap is seeded from the split's seed
commitment, so the same store always renders the same board.
"""

from __future__ import annotations

import hashlib
import html
import json
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import fdi_gym
from fdi_gym.metrics import METRICS, RANKING_METRIC, Metric
from fdi_gym.metrics.registry import metric
from fdi_gym.metrics.uncertainty import (
    BOOTSTRAP_RESAMPLES,
    CONFIDENCE,
    Estimate,
    estimate,
    paired_difference,
    rank_intervals,
    stratified_resamples,
)
from fdi_gym.viz.per_class import worst_episodes
from leaderboard.records import PRIVILEGED_TIER, SCORING_VERSION
from leaderboard.untrusted import markdown_cell, markdown_text, one_line

#: Metrics shown with an interval, in column order (the ranking score first).
INTERVAL_METRICS: tuple[Metric, ...] = tuple(
    m for m in METRICS if m.name in ("isolation_score", "detection_score",
                                     "fault_free_alarm_share", "false_alarms_per_1000_steps"))
#: Metrics bootstrapped for the HTML board's plots only (no column of their own), over the
#: first :data:`PLOT_RESAMPLES` of the table's resamples: error bars of a plot, where the class
#: medians' bootstrap over all 10000 would double the time of ``show`` (measured 3.5 s more
#: on the reference runs of both envs, 0.7 s with 2000).
PLOT_METRICS: tuple[Metric, ...] = (metric("t_dt_median"),)
PLOT_RESAMPLES = 2000
#: Further metrics shown as point values.
POINT_METRICS: tuple[Metric, ...] = tuple(
    m for m in METRICS if m.name in ("isolation_credit", "r_fd", "detected_share",
                                     "t_dt_median"))


@dataclass
class Row:
    """One rendered row: its run, the estimates of :data:`INTERVAL_METRICS`, its rank range
    (None if unranked) and its paired difference to the next row."""

    run: dict[str, Any]
    estimates: dict[str, Estimate]
    rank: tuple[int, int] | None = None
    to_next: Estimate | None = None

    @property
    def no_evidence(self) -> bool:
        """The ranking score's interval includes 0: no evidence that the row detects anything
        (an observation-ignoring policy can land there by luck; ``fdi_gym.metrics.score``,
        "What is not claimed"). Such rows are ranked with the never-alarm floor."""
        score = self.estimates[RANKING_METRIC.name]
        return bool(score.low <= 0.0 <= score.high)

    @property
    def name(self) -> str:
        return self.run["name"]


@dataclass
class Table:
    """One table of the board: an env, a split, ranked or not, one set of episodes."""

    env_id: str
    split: str
    ranked: bool
    public: bool
    commitment: str
    rows: list[Row]
    ceiling: Row | None
    class_names: dict[int, str]
    n_episodes: int
    notes: list[str] = field(default_factory=list)

    @property
    def anchor(self) -> str:
        kind = "ranked" if self.ranked else f"unranked-{self.split}"
        return f"{self.env_id}-{kind}".lower()

    @property
    def title(self) -> str:
        if self.ranked:
            return f"{self.env_id} -- test split, secret seeds (ranked)"
        if self.split == "dev":
            return (f"{self.env_id} -- dev split (UNRANKED: public seeds, a detector can "
                    "recompute these episodes)")
        return f"{self.env_id} -- test split on public seeds (UNRANKED)"


def _values(run: dict[str, Any], metric: Metric) -> np.ndarray:
    return np.array([np.nan if record.get(metric.record_key) is None
                     else record[metric.record_key] for record in run["episodes"]],
                    dtype=np.float64)


def _fault_class(run: dict[str, Any]) -> np.ndarray:
    return np.array([record["fault_class"] for record in run["episodes"]], dtype=np.int64)


def _episode_key(run: dict[str, Any]) -> tuple[Any, ...]:
    return tuple((r["index"], r["scenario"]) for r in run["episodes"])


def _bootstrap_seed(commitment: str) -> int:
    return int.from_bytes(hashlib.sha256(f"fdi-gym/bootstrap/{commitment}".encode())
                          .digest()[:8], "little")


def _current(run: dict[str, Any]) -> bool:
    scoring = (run.get("run") or {}).get("scoring") or run.get("scoring") or {}
    return scoring.get("version") == SCORING_VERSION


def _privileged(run: dict[str, Any]) -> bool:
    return run["isolation_tier"] == PRIVILEGED_TIER


def _build_table(env_id: str, split: str, ranked: bool, runs: list[dict[str, Any]],
                 ceiling_run: dict[str, Any] | None) -> Table:
    """Estimates, ranks and paired differences for runs on the same episodes."""
    reference = runs[0] if runs else ceiling_run
    assert reference is not None
    key, fault_class = _episode_key(reference), _fault_class(reference)
    # Episodes grouped by class (aggregates do not depend on the order; grouped, the class
    # means of the resamples need no copy).
    order = np.argsort(fault_class, kind="stable")
    fault_class = fault_class[order]

    def values(run: dict[str, Any], metric: Metric) -> np.ndarray:
        return _values(run, metric)[order]

    notes = []
    same = [r for r in runs if _episode_key(r) == key]
    if len(same) < len(runs):
        notes.append(f"{len(runs) - len(same)} run(s) on other episodes not shown")
    resamples = stratified_resamples(fault_class, BOOTSTRAP_RESAMPLES,
                                     _bootstrap_seed(reference["seed_commitment"]))

    def row_of(run: dict[str, Any]) -> Row:
        estimates = {m.name: estimate(m, values(run, m), fault_class, resamples)
                     for m in INTERVAL_METRICS}
        estimates.update({m.name: estimate(m, values(run, m), fault_class,
                                           resamples[:PLOT_RESAMPLES]) for m in PLOT_METRICS})
        return Row(run, estimates)

    rows = sorted((row_of(r) for r in same),
                  key=lambda row: (-np.nan_to_num(row.estimates[RANKING_METRIC.name].value,
                                                  nan=-np.inf), row.name))
    ranking_values = [values(row.run, RANKING_METRIC) for row in rows]
    n = len(rows)
    better = np.zeros((n, n), dtype=bool)
    for i in range(n):
        for j in range(i + 1, n):
            diff = paired_difference(RANKING_METRIC, ranking_values[i], ranking_values[j],
                                     fault_class, resamples)
            # Rows without evidence of detection rank together, with the never-alarm floor:
            # a paired difference between two of them is luck, not detection.
            tied = rows[i].no_evidence and rows[j].no_evidence
            better[i, j], better[j, i] = diff.low > 0 and not tied, diff.high < 0 and not tied
            if j == i + 1:
                rows[i].to_next = diff
    if ranked:
        for row, rank in zip(rows, rank_intervals(better), strict=True):
            row.rank = rank
    ceiling = None
    if ceiling_run is not None and _episode_key(ceiling_run) == key:
        ceiling = row_of(ceiling_run)
    names = {r["fault_class"]: r["fault_name"] for r in reference["episodes"]}
    if ceiling is not None:
        notes += _beaten_ceiling(ceiling, rows, names)
    return Table(env_id, split, ranked, bool(reference["public"]),
                 reference["seed_commitment"], rows, ceiling, dict(sorted(names.items())),
                 len(reference["episodes"]), notes)


def _beaten_ceiling(ceiling: Row, rows: list[Row], names: dict[int, str]) -> list[str]:
    """Notes naming every score and class term where a row beats the ceiling: the ceiling is
    a privileged detector's result, an estimate of what the observations allow from below,
    not a bound."""
    def term(row: Row, c: int) -> float | None:
        value = row.run["aggregate"]["per_class"].get(str(c), {}).get(RANKING_METRIC.name)
        return None if value is None else float(value)

    beaten = []
    top = ceiling.estimates[RANKING_METRIC.name].value
    for row in rows:
        if row.estimates[RANKING_METRIC.name].value > top:
            beaten.append(f"{row.name} overall ({row.estimates[RANKING_METRIC.name].value:.3f} "
                          f"vs {top:.3f})")
        for c, name in names.items():
            mine, best = term(row, c), term(ceiling, c)
            if mine is not None and best is not None and mine > best + 1e-12:
                beaten.append(f"{row.name} on {c} {name} ({mine:.3f} vs {best:.3f})")
    if not beaten:
        return []
    return [f"the ceiling ({ceiling.name}, privileged) is an estimate from below of what the "
            f"observations allow, not a bound; it is beaten by {'; '.join(beaten)}"]


def build_tables(runs: list[dict[str, Any]]) -> tuple[list[Table], list[str]]:
    """The board's tables (ranked first per env, then unranked dev and public-test ones) and
    notes on what was left out."""
    latest: dict[tuple[str, str, bool, bool, str], dict[str, Any]] = {}
    older = 0
    for run in runs:
        if run["status"] != "ok" or not run["official"]:
            continue
        if not _current(run):
            older += 1
            continue
        public = bool(run["public"]) or run["split"] == "dev"
        latest[(run["env_id"], run["split"], public, _privileged(run), run["name"])] = run
    envs = list(fdi_gym.SPECS) + sorted({k[0] for k in latest} - set(fdi_gym.SPECS))
    tables = []
    for env_id in envs:
        for split, public, ranked in (("test", False, True), ("dev", True, False),
                                      ("test", True, False)):
            group = [r for k, r in latest.items() if k[:3] == (env_id, split, public)]
            if not group:
                continue
            # One set of episodes per table: that of the most recent run.
            commitment = max(group, key=lambda r: r["finished_at"])["seed_commitment"]
            rows = [r for r in group if r["seed_commitment"] == commitment]
            ordinary = [r for r in rows if not _privileged(r)]
            privileged = [r for r in rows if _privileged(r)]
            ceiling = max(privileged, key=lambda r: r["finished_at"]) if privileged else None
            table = _build_table(env_id, split, ranked, ordinary, ceiling)
            if len(rows) < len(group):
                table.notes.append(f"{len(group) - len(rows)} run(s) on an earlier seed "
                                   "commitment not shown")
            tables.append(table)
    notes = []
    if older:
        notes.append(f"{older} run(s) scored under an earlier scoring version (before version "
                     f"{SCORING_VERSION}) are not shown: re-run them")
    return tables, notes


# -- cells --------------------------------------------------------------------------------------
def _number(value: float | None, precision: int = 3, signed: bool = False) -> str:
    if value is None or np.isnan(value):
        return "-"
    return format(value + 0.0, f"{'+' if signed else ''}.{precision}f")  # + 0.0: no "-0.000"


def _with_interval(est: Estimate | None, precision: int = 3, signed: bool = False) -> str:
    if est is None:
        return "-"
    if np.isnan(est.low):
        return _number(est.value, precision, signed)
    return (f"{_number(est.value, precision, signed)} [{_number(est.low, precision, signed)}, "
            f"{_number(est.high, precision, signed)}]")


#: The mark of a ranked row without evidence of detection (:attr:`Row.no_evidence`).
NO_EVIDENCE = "no evidence of detection"


def _rank_range(row: Row) -> str:
    """The rank range alone (``"3-4"``; ``"-"`` if unranked)."""
    if row.rank is None:
        return "-"
    lo, hi = row.rank
    return str(lo) if lo == hi else f"{lo}-{hi}"


def _rank_text(row: Row) -> str:
    """The rank range, marked when the row shows no evidence of detection."""
    text = _rank_range(row)
    return f"{text}, {NO_EVIDENCE}" if row.rank is not None and row.no_evidence else text


def _macro(run: dict[str, Any], metric: Metric) -> float | None:
    return run["aggregate"]["macro"].get(metric.name)


HEADERS = (["rank", "detector"]
           + [f"{m.label} [95% CI]" for m in INTERVAL_METRICS[:1]]
           + ["vs. next row (paired) [95% CI]", "ceiling - score"]
           + [f"{m.label} [95% CI]" for m in INTERVAL_METRICS[1:]]
           + [m.label for m in POINT_METRICS]
           + ["episodes", "isolation", "sha256", "date"])


def _cells(row: Row, table: Table, name: Callable[[str], str], ceiling: bool = False
           ) -> list[str]:
    run = row.run
    score = row.estimates[RANKING_METRIC.name]
    gap = "-"
    if table.ceiling is not None and not ceiling:
        gap = _number(table.ceiling.estimates[RANKING_METRIC.name].value - score.value)
    return ([("ceiling" if ceiling else _rank_text(row)),
             name(run["name"]) + (" (privileged)" if ceiling else ""),
             _with_interval(score, RANKING_METRIC.precision),
             _with_interval(row.to_next, RANKING_METRIC.precision, signed=True), gap]
            + [_with_interval(row.estimates[m.name], m.precision) for m in INTERVAL_METRICS[1:]]
            + [_number(_macro(run, m), m.precision) for m in POINT_METRICS]
            + [str(run["n_episodes"]), run["isolation_tier"], run["submission_sha256"][:12],
               run["finished_at"][:10]])


def _class_header(table: Table) -> list[str]:
    return ["detector"] + [f"{c} {n}" for c, n in table.class_names.items()]


def _class_cells(row: Row, table: Table, name: Callable[[str], str], ceiling: bool = False
                 ) -> list[str]:
    per_class = row.run["aggregate"]["per_class"]
    return ([name(row.name) + (" (ceiling)" if ceiling else "")]
            + [_number(per_class.get(str(c), {}).get(RANKING_METRIC.name))
               for c in table.class_names])


def _intro() -> list[str]:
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
        f"\"{NO_EVIDENCE}\" and ranked with the never-alarm floor. Only test runs on secret "
        "seeds are ranked; the ceiling is a "
        "privileged reference that knows the true plant (never ranked). Definitions, splits "
        "and the evaluation protocol: [leaderboard/README.md](leaderboard/README.md).",
    ]


# -- Markdown -------------------------------------------------------------------------------------
def _md_row(cells: list[str]) -> str:
    return "| " + " | ".join(cells) + " |"


def render_markdown(runs: list[dict[str, Any]],
                    built: tuple[list[Table], list[str]] | None = None) -> str:
    """The board as Markdown (``LEADERBOARD.md``); ``built``: :func:`build_tables` of ``runs``
    when the caller has it already."""
    tables, notes = built or build_tables(runs)
    lines = ["# fdi-gym leaderboard", "",
             "Generated by `python -m leaderboard show --markdown LEADERBOARD.md` from the run "
             "store.", "", *_intro(), ""]
    if not tables:
        lines += ["No official runs yet.", ""]
    for table in tables:
        lines += [f"## {table.title}", "",
                  f"{table.n_episodes} episodes; seed commitment (SHA-256 of the JSON "
                  f"`{{env_id, split, seeds}}`): `{table.commitment}`", ""]
        lines.append(_md_row(HEADERS))
        lines.append("|" + "|".join("---" for _ in HEADERS) + "|")
        if table.ceiling is not None:
            lines.append(_md_row(_cells(table.ceiling, table, markdown_cell, ceiling=True)))
        for row in table.rows:
            lines.append(_md_row(_cells(row, table, markdown_cell)))
        if table.ceiling is None:
            lines += ["", "Ceiling: not computed (no privileged reference run on these "
                          "episodes; `python -m leaderboard ceiling`)."]
        for note in table.notes:
            lines += ["", f"Note: {markdown_text(note, len(note))}."]
        lines += ["", "Per fault class: the class's term of the isolation score (class 0: "
                      "minus its false-alarm charge).", ""]
        header = _class_header(table)
        lines.append(_md_row([markdown_cell(h) for h in header]))
        lines.append("|" + "|".join("---" for _ in header) + "|")
        if table.ceiling is not None:
            lines.append(_md_row(_class_cells(table.ceiling, table, markdown_cell, True)))
        for row in table.rows:
            lines.append(_md_row(_class_cells(row, table, markdown_cell)))
        lines.append("")
    for note in notes:
        lines += [f"Note: {markdown_text(note, len(note))}.", ""]
    failed = [r for r in runs if r["status"] == "failed"]
    if failed:
        lines += ["## Failed runs", "", "| detector | env | split | message |",
                  "|---|---|---|---|"]
        for run in failed:
            lines.append(_md_row([markdown_cell(run["name"]), markdown_cell(run["env_id"]),
                                  markdown_cell(run["split"]),
                                  markdown_cell(run["message"], 160)]))
        lines.append("")
    return "\n".join(lines)


SUMMARY_BEGIN = "<!-- board-summary:begin (python -m leaderboard show --readme README.md) -->"
SUMMARY_END = "<!-- board-summary:end -->"


def render_summary(runs: list[dict[str, Any]],
                   built: tuple[list[Table], list[str]] | None = None) -> str:
    """The ranked tables in one compact Markdown table (detectors x envs: isolation score with
    its interval and rank range; the privileged ceiling first), for the README. The numbers are
    those of :func:`render_markdown` from the same tables; without ranked tables it says so."""
    tables, _ = built or build_tables(runs)
    ranked = [t for t in tables if t.ranked]
    if not ranked:
        return ("No ranked runs in the store (only test runs on secret seeds are ranked): "
                "see [LEADERBOARD.md](LEADERBOARD.md).")
    envs = [t.env_id for t in ranked]
    names: list[str] = []
    for table in ranked:
        names += [row.name for row in table.rows if row.name not in names]
    ceiling_name = "ceiling (privileged, never ranked)"

    def cell(row: Row | None, ceiling: bool = False) -> str:
        if row is None:
            return "-"
        score = _with_interval(row.estimates[RANKING_METRIC.name], RANKING_METRIC.precision)
        return score if ceiling else f"{score} ({_rank_text(row)})"

    lines = [_md_row(["detector"] + [f"`{e}`" for e in envs]),
             "|" + "|".join("---" for _ in range(len(envs) + 1)) + "|"]
    if any(t.ceiling is not None for t in ranked):
        lines.append(_md_row([ceiling_name] + [cell(t.ceiling, True) for t in ranked]))
    for name in names:
        lines.append(_md_row([markdown_cell(name)] + [
            cell(next((r for r in t.rows if r.name == name), None)) for t in ranked]))
    commitments = ", ".join(f"{t.env_id} `{t.commitment[:12]}`" for t in ranked)
    lines += ["", f"Test split on secret seeds; seed commitments: {commitments}."]
    return "\n".join(lines)


def replace_summary(text: str, summary: str) -> str:
    """``text`` (a README) with the block between :data:`SUMMARY_BEGIN` and :data:`SUMMARY_END`
    replaced by ``summary``; a clear error if the markers are missing."""
    begin, end = text.find(SUMMARY_BEGIN), text.find(SUMMARY_END)
    if begin < 0 or end < begin:
        raise ValueError(f"the file has no board summary block: put the lines {SUMMARY_BEGIN!r} "
                         f"and {SUMMARY_END!r} where the summary goes")
    return text[:begin + len(SUMMARY_BEGIN)] + "\n" + summary + "\n" + text[end:]


# -- HTML -----------------------------------------------------------------------------------------
_NEGATIVE, _POSITIVE = (213, 94, 0), (0, 114, 178)  # Okabe-Ito vermillion and blue


def _intro_html() -> str:
    """:func:`_intro` (our own Markdown: bold, code, links) as HTML."""
    text = html.escape(" ".join(_intro()))
    text = re.sub(r"\*\*(.+?)\*\*", r"<strong>\1</strong>", text)
    text = re.sub(r"`(.+?)`", r"<code>\1</code>", text)
    return re.sub(r"\[(.+?)\]\((.+?)\)", r"<a href='\2'>\1</a>", text)


def _text(value: Any) -> str:
    """Submission-controlled or free text for HTML: one line, escaped."""
    return html.escape(one_line(value))


def _heat(value: float | None) -> tuple[str, str]:
    """Background and text colour of a class term in [-1, 1] (diverging: blue above 0,
    vermillion below, white at 0; grey if undefined)."""
    if value is None or np.isnan(value):
        return "#f2f2f2", "#555"
    share = min(abs(float(value)), 1.0)
    end = _POSITIVE if value > 0 else _NEGATIVE
    rgb = [round(255 + (c - 255) * share) for c in end]
    return "#" + "".join(f"{c:02x}" for c in rgb), ("#fff" if share > 0.55 else "#111")


def _sort_value(value: Any) -> str:
    if value is None or (isinstance(value, float) and np.isnan(value)):
        return ""
    return html.escape(str(value), quote=True)


def _sort_keys(row: Row, table: Table, ceiling: bool) -> list[Any]:
    """What each column of :data:`HEADERS` sorts by (numbers where the cell is one)."""
    run = row.run
    score = row.estimates[RANKING_METRIC.name].value
    gap = (table.ceiling.estimates[RANKING_METRIC.name].value - score
           if table.ceiling is not None and not ceiling else None)
    return ([0 if ceiling else (row.rank[0] if row.rank else None), run["name"].lower(), score,
             row.to_next.value if row.to_next else None, gap]
            + [row.estimates[m.name].value for m in INTERVAL_METRICS[1:]]
            + [_macro(run, m) for m in POINT_METRICS]
            + [run["n_episodes"], run["isolation_tier"], run["submission_sha256"],
               run["finished_at"]])


def _view_id(table: Table, index: int) -> str:
    return f"pc-{table.anchor}-{index}"


def _svg(width: int, height: int, label: str, body: list[str]) -> str:
    return (f"<svg viewBox='0 0 {width} {height}' role='img' aria-label='{html.escape(label)}' "
            "xmlns='http://www.w3.org/2000/svg' font-family='sans-serif' font-size='13'>"
            + "".join(body) + "</svg>")


def _interval_svg(table: Table) -> str:
    """Every row's ranking score with its 95 % interval and rank, the ceiling as a line."""
    rows = table.rows
    width, row_h, left, right, top = 720, 24, 210, 90, 24
    height = top + row_h * max(len(rows), 1) + 34
    estimates = [r.estimates[RANKING_METRIC.name] for r in rows]
    lows = [e.low if not np.isnan(e.low) else e.value for e in estimates]
    ceiling = (table.ceiling.estimates[RANKING_METRIC.name].value
               if table.ceiling is not None else None)
    low = max(min([0.0, *lows]) - 0.05, -1.05)
    high = 1.0
    scale = (width - left - right) / (high - low)

    def x(value: float) -> float:
        return left + (min(max(value, low), high) - low) * scale

    body = [f"<line x1='{x(0):.1f}' y1='{top - 8}' x2='{x(0):.1f}' y2='{height - 30}' "
            "stroke='#999'/>"]
    for tick in np.arange(np.ceil(low * 4) / 4, high + 1e-9, 0.25):
        body.append(f"<text x='{x(tick):.1f}' y='{height - 14}' text-anchor='middle' "
                    f"fill='#555'>{tick:g}</text>")
    body.append(f"<text x='{left + (width - left - right) / 2:.0f}' y='{height - 1}' "
                f"text-anchor='middle' fill='#333'>{html.escape(RANKING_METRIC.label)} with "
                f"its {CONFIDENCE:.0%} interval (1 = perfect, 0 = never alarming)</text>")
    if ceiling is not None:
        body.append(f"<line x1='{x(ceiling):.1f}' y1='{top - 8}' x2='{x(ceiling):.1f}' "
                    f"y2='{height - 30}' stroke='#7a5' stroke-dasharray='4 3'/><text "
                    f"x='{x(ceiling):.1f}' y='{top - 10}' text-anchor='middle' fill='#575'>"
                    "ceiling</text>")
    for i, (row, est) in enumerate(zip(rows, estimates, strict=True)):
        y = top + i * row_h + row_h / 2
        # The plot's label keeps the range only (its column is narrow); the tables carry the
        # no-evidence mark.
        label = (f"{_rank_range(row)}. " if row.rank else "") + one_line(row.name, 28)
        body.append(f"<text x='{left - 8}' y='{y + 4:.1f}' text-anchor='end'>"
                    f"{html.escape(label)}</text>")
        if not np.isnan(est.low):
            body.append(f"<line x1='{x(est.low):.1f}' y1='{y:.1f}' x2='{x(est.high):.1f}' "
                        f"y2='{y:.1f}' stroke='#0072b2' stroke-width='3'/>")
        if est.value < low:
            body.append(f"<path d='M{left - 2} {y:.1f} l8 -5 v10 z' fill='#d55e00'/>")
        else:
            body.append(f"<circle cx='{x(est.value):.1f}' cy='{y:.1f}' r='4.5' fill='#003f66'/>")
        body.append(f"<text x='{width - right + 6}' y='{y + 4:.1f}' fill='#333'>"
                    f"{_number(est.value, RANKING_METRIC.precision)}</text>")
    return _svg(width, height, f"{RANKING_METRIC.label} with intervals", body)


def _tradeoff_svg(table: Table) -> tuple[str, list[str]]:
    """Median detection time against false alarms per 1000 fault-free steps, each with its
    95 % interval as error bars; the x axis is log(1 + x). Returns the SVG and the rows left
    out (no detected fault: no detection time)."""
    alarms_metric = metric("false_alarms_per_1000_steps")
    rows = ([table.ceiling] if table.ceiling else []) + table.rows
    points, missing = [], []
    for row in rows:
        fa, dt = row.estimates[alarms_metric.name], row.estimates["t_dt_median"]
        if np.isnan(fa.value) or np.isnan(dt.value):
            missing.append(row.name)
        else:
            points.append((row, fa, dt))
    width, height, left, bottom, top, right = 720, 340, 64, 46, 14, 24

    def fx(value: float) -> float:
        return np.log10(1.0 + max(value, 0.0))

    x_max = max([fx(max(fa.value, fa.high if not np.isnan(fa.high) else 0.0))
                 for _, fa, _ in points] + [1.0]) * 1.05
    y_max = max([max(dt.value, dt.high if not np.isnan(dt.high) else 0.0)
                 for _, _, dt in points] + [10.0]) * 1.08

    def x(value: float) -> float:
        return left + fx(value) / x_max * (width - left - right)

    def y(value: float) -> float:
        return height - bottom - value / y_max * (height - bottom - top)

    body = [f"<line x1='{left}' y1='{height - bottom}' x2='{width - right}' "
            f"y2='{height - bottom}' stroke='#333'/>",
            f"<line x1='{left}' y1='{top}' x2='{left}' y2='{height - bottom}' stroke='#333'/>"]
    for tick in (0, 1, 3, 10, 30, 100, 300, 1000):
        if fx(tick) <= x_max:
            body.append(f"<text x='{x(tick):.1f}' y='{height - bottom + 16}' "
                        f"text-anchor='middle' fill='#555'>{tick}</text>")
    step = 10 ** np.floor(np.log10(y_max / 2))
    for tick in np.arange(0, y_max, step * (2 if y_max / step > 8 else 1)):
        body.append(f"<text x='{left - 6}' y='{y(tick) + 4:.1f}' text-anchor='end' "
                    f"fill='#555'>{tick:.0f}</text>")
    body += [f"<text x='{(left + width - right) / 2:.0f}' y='{height - 8}' text-anchor='middle'"
             f" fill='#333'>false alarms per 1000 fault-free steps (log scale of 1 + x)</text>",
             f"<text x='14' y='{(top + height - bottom) / 2:.0f}' text-anchor='middle' "
             f"transform='rotate(-90 14 {(top + height - bottom) / 2:.0f})' fill='#333'>"
             "median detection time t_dt (steps)</text>"]
    names = [html.escape(one_line(row.name, 28)) for row, _, _ in points]
    labels = _place_labels([(x(fa.value), y(dt.value), _label_width(one_line(row.name, 28)))
                            for row, fa, dt in points], (left, top, width, height - bottom))
    for i, (row, fa, dt) in enumerate(points):
        cx, cy = x(fa.value), y(dt.value)
        colour = "#575" if row is table.ceiling else "#0072b2"
        if not np.isnan(fa.low):
            body.append(f"<line x1='{x(fa.low):.1f}' y1='{cy:.1f}' x2='{x(fa.high):.1f}' "
                        f"y2='{cy:.1f}' stroke='{colour}'/>")
        if not np.isnan(dt.low):
            body.append(f"<line x1='{cx:.1f}' y1='{y(dt.low):.1f}' x2='{cx:.1f}' "
                        f"y2='{y(dt.high):.1f}' stroke='{colour}'/>")
        lx, ly, anchor = labels[i]
        if abs(ly - (cy - 5)) > _LINE_PX:  # moved off its point: a leader line says whose it is
            body.append(f"<line x1='{cx:.1f}' y1='{cy:.1f}' x2='{lx:.1f}' y2='{ly - 4:.1f}' "
                        "stroke='#bbb' stroke-width='0.8'/>")
        body.append(f"<circle cx='{cx:.1f}' cy='{cy:.1f}' r='4' fill='{colour}'/><text "
                    f"class='point-label' x='{lx:.1f}' y='{ly:.1f}' text-anchor='{anchor}' "
                    f"fill='#222'>{names[i]}</text>")
    return _svg(width, height, "detection time against false alarms", body), missing


#: Width of a 13 px sans-serif character, generous (DejaVu Sans, Chromium's default on
#: Debian, averages about 7.5 px), and a label's height above and below its baseline (its
#: bounding box there: 15.1 px): a label never leaves its box.
_CHAR_PX, _ASCENT_PX, _DESCENT_PX = 8.2, 12.5, 3.5
_LINE_PX = _ASCENT_PX + _DESCENT_PX


def _label_width(text: str) -> float:
    return len(text) * _CHAR_PX


def _place_labels(points: list[tuple[float, float, float]],
                  box: tuple[float, float, float, float]) -> list[tuple[float, float, str]]:
    """``(x, baseline y, text-anchor)`` of each point's label (points ``(cx, cy, label
    width)``, plot ``box = (left, top, right, bottom)``): right of its point, or left of it
    where it would leave the plot; then, from the lowest point up, moved up or down by whole
    lines (nearest first) until it overlaps no label placed before and stays in the plot."""
    left, top, right, bottom = box
    placed: list[tuple[float, float, float, float]] = []  # x0, y0, x1, y1
    out: list[tuple[float, float, str]] = [(0.0, 0.0, "start")] * len(points)
    for i in sorted(range(len(points)), key=lambda i: -points[i][1]):
        cx, cy, w = points[i]
        x0, anchor = (cx + 7, "start") if cx + 7 + w <= right - 2 else (cx - 7 - w, "end")
        x0 = max(x0, left - 60)  # a very long label at the far right: into the y labels
        base = cy - 5
        candidates = [base + sign * k * _LINE_PX for k in range(0, 40) for sign in (-1, 1)]
        for ly in candidates:
            if not top + _ASCENT_PX <= ly <= bottom - 2:
                continue
            rect = (x0, ly - _ASCENT_PX, x0 + w, ly + _DESCENT_PX)
            if not any(rect[0] < p[2] and p[0] < rect[2] and rect[1] < p[3] and p[1] < rect[3]
                       for p in placed):
                break
        else:
            ly, rect = base, (x0, base - _ASCENT_PX, x0 + w, base + _DESCENT_PX)
        placed.append(rect)
        out[i] = (x0 + w if anchor == "end" else x0, ly, anchor)
    return out


def _class_bars_svg(row: Row, table: Table) -> str:
    """One row's class terms as bars (the ceiling's as ticks)."""
    per_class = row.run["aggregate"]["per_class"]
    ceiling = table.ceiling.run["aggregate"]["per_class"] if table.ceiling else {}
    width, row_h, left, right = 640, 18, 230, 60
    classes = list(table.class_names.items())
    height = row_h * len(classes) + 30
    mid = left + (width - left - right) / 2
    half = (width - left - right) / 2
    body = [f"<line x1='{mid:.1f}' y1='0' x2='{mid:.1f}' y2='{height - 24}' stroke='#999'/>",
            f"<text x='{left}' y='{height - 6}' fill='#555'>-1</text><text x='{mid:.1f}' "
            f"y='{height - 6}' text-anchor='middle' fill='#555'>0</text><text "
            f"x='{width - right}' y='{height - 6}' text-anchor='end' fill='#555'>1</text>"]
    for i, (c, name) in enumerate(classes):
        value = per_class.get(str(c), {}).get(RANKING_METRIC.name)
        y = i * row_h
        body.append(f"<text x='{left - 6}' y='{y + 13}' text-anchor='end'>"
                    f"{html.escape(one_line(f'{c} {name}', 34))}</text>")
        if value is not None:
            fill, _ = _heat(value if value else 0.0)
            x0, x1 = sorted((mid, mid + max(min(value, 1.0), -1.0) * half))
            body.append(f"<rect x='{x0:.1f}' y='{y + 3}' width='{max(x1 - x0, 1):.1f}' "
                        f"height='{row_h - 6}' fill='{fill}' stroke='#777'/>")
        body.append(f"<text x='{width - right + 6}' y='{y + 13}'>{_number(value)}</text>")
        reference = ceiling.get(str(c), {}).get(RANKING_METRIC.name)
        if reference is not None:
            cx = mid + max(min(reference, 1.0), -1.0) * half
            body.append(f"<line x1='{cx:.1f}' y1='{y + 1}' x2='{cx:.1f}' y2='{y + row_h - 1}' "
                        "stroke='#575' stroke-width='2'/>")
    return _svg(width, height, f"class terms of {one_line(row.name, 60)}", body)


def _per_class_view(row: Row, table: Table, index: int, pictures: dict[Any, str]) -> str:
    """The per-class view of a row (opens on its link, via CSS :target, no script): the class
    terms, the worst-scored episode of each class and how to draw them."""
    run = row.run
    worst = worst_episodes(run["episodes"])
    out = [f"<div class='per-class-view' id='{_view_id(table, index)}' role='dialog' "
           f"aria-label='per-class view of {_text(row.name)}'><div class='panel'>"
           f"<a class='close' href='#{html.escape(table.anchor)}'>close</a>"
           f"<h3>{_text(row.name)}: per fault class ({html.escape(table.env_id)}, "
           f"{html.escape(table.split)})</h3>",
           "<p>Each class's term of the isolation score (the ceiling's as green ticks), then "
           "the worst-scored episode of each class.</p>", _class_bars_svg(row, table)]
    picture = pictures.get(run.get("id"))
    if picture is not None:
        out.append(f"<p><a href='{html.escape(picture)}'><img class='picture' "
                   f"src='{html.escape(picture)}' alt='worst episode of each class'></a></p>")
    # A secret split's scenarios (onsets, magnitudes) stay unpublished: the same episodes score
    # every submission, and a published onset -> class list would let a detector isolate any
    # fault it merely detects by looking its onset up.
    public = bool(run.get("public")) or run["split"] == "dev"
    out.append("<div class='scroll'><table class='worst'><thead><tr><th>class</th><th>episode"
               "</th><th>seed</th><th>scenario</th><th>term</th><th>t_dt</th><th>first alarm"
               "</th></tr></thead><tbody>")
    for c, record in worst.items():
        seed = "withheld" if record.get("seed") is None else str(record["seed"])
        scenario = record["scenario"] if public else "withheld (secret split)"
        out.append("<tr>" + "".join(f"<td>{html.escape(str(cell))}</td>" for cell in (
            f"{c} {record['fault_name']}", record["index"], seed, scenario,
            _number(record.get(RANKING_METRIC.record_key)), _number(record.get("t_dt"), 0),
            _number(record.get("first_alarm"), 0))) + "</tr>")
    out.append("</tbody></table></div>")
    if run.get("id") is not None:
        command = f"python -m leaderboard view --run {run['id']} --out per-class.png"
        hint = ("re-simulates these episodes and runs the detector in the sandbox" if public
                else "secret split: only where the test secret is set, for the maintainers' "
                     "eyes")
        out.append(f"<p class='command'>Draw them: <code>{html.escape(command)}</code> "
                   f"({hint}).</p>")
    out.append("</div></div>")
    return "".join(out)


_SCRIPT = """
function sortTable(th) {
  const table = th.closest('table'), body = table.tBodies[0];
  const index = Array.from(th.parentNode.children).indexOf(th);
  const ascending = th.dataset.order !== 'asc';
  table.querySelectorAll('th').forEach(h => { delete h.dataset.order; });
  th.dataset.order = ascending ? 'asc' : 'desc';
  const key = row => {
    const cell = row.children[index];
    const raw = cell.dataset.value !== undefined ? cell.dataset.value : cell.textContent;
    const number = parseFloat(raw);
    return raw === '' ? null : (isNaN(number) ? raw : number);
  };
  Array.from(body.rows).filter(row => !row.classList.contains('ceiling'))
    .sort((a, b) => {
      const x = key(a), y = key(b);
      if (x === null || y === null) return (x === null) - (y === null);  // blanks last
      if (typeof x !== typeof y) return typeof x === 'number' ? -1 : 1;
      return (x > y ? 1 : x < y ? -1 : 0) * (ascending ? 1 : -1);
    })
    .forEach(row => body.appendChild(row));
}
"""

_STYLE = """
*{box-sizing:border-box}
body{font-family:system-ui,sans-serif;margin:0 auto;padding:1.5em;max-width:1500px;color:#222;
 line-height:1.4}
h1{margin:0 0 .3em}
h2{margin-top:2em;padding-top:.6em;border-top:2px solid #ccd}
code{font-size:.9em;word-break:break-all}
nav{display:flex;flex-wrap:wrap;gap:.2em 1.2em} nav a{white-space:nowrap}
.scroll{overflow-x:auto;max-width:100%;margin-bottom:1em}
table{border-collapse:collapse}
td,th{border:1px solid #ccc;padding:3px 6px;white-space:nowrap}
th{cursor:pointer;background:#eef;position:relative}
th[data-order=asc]::after{content:' \\25B2'} th[data-order=desc]::after{content:' \\25BC'}
td.num{text-align:right;font-variant-numeric:tabular-nums}
tr.ceiling td{background:#f0f7ec;font-style:italic}
section.unranked h2{color:#666}
.plots{display:grid;grid-template-columns:repeat(auto-fit,minmax(min(440px,100%),1fr));
 gap:1.5em}
figure{margin:0} figure svg{width:100%;height:auto;display:block}
figcaption{font-size:.9em;color:#444}
table.heatmap td.heat{text-align:center;font-variant-numeric:tabular-nums;min-width:3.2em}
table.heatmap th.class{font-size:.8em;white-space:normal;min-width:4.5em;max-width:8em;
 vertical-align:bottom}
.legend span{display:inline-block;padding:1px 8px;margin-right:2px;font-size:.85em}
.per-class-view{display:none;position:fixed;inset:0;background:rgba(20,20,40,.45);z-index:10;
 overflow:auto;padding:3vh 3vw}
.per-class-view:target{display:block}
.per-class-view .panel{background:#fff;max-width:1000px;margin:0 auto;padding:1em 1.3em;
 border-radius:6px;box-shadow:0 4px 24px rgba(0,0,0,.3)}
.per-class-view .panel svg{width:100%;height:auto;max-width:760px}
.per-class-view .close{float:right;font-weight:bold}
img.picture{max-width:100%;height:auto;border:1px solid #ccc}
@media (max-width:600px){body{padding:.7em} h1{font-size:1.5em} h2{font-size:1.2em}}
a.per-class-link{font-weight:600}
"""


def _html_table(table_id: str, classes: str, header: list[str],
                body: list[tuple[str, list[tuple[str, Any]]]], numeric_from: int = 2) -> str:
    """A sortable table: ``body`` rows are ``(row class, [(cell html, sort value), ...])``."""
    out = [f"<table id='{html.escape(table_id)}' class='{classes}'><thead><tr>"
           + "".join(f"<th onclick='sortTable(this)'>{h}</th>" for h in header)
           + "</tr></thead><tbody>"]
    for row_class, cells in body:
        attribute = f" class='{row_class}'" if row_class else ""
        out.append(f"<tr{attribute}>" + "".join(
            f"<td{' class=num' if i >= numeric_from else ''} data-value='{_sort_value(v)}'>"
            f"{c}</td>" for i, (c, v) in enumerate(cells)) + "</tr>")
    out.append("</tbody></table>")
    return "".join(out)


def _score_rows(table: Table) -> list[tuple[str, list[tuple[str, Any]]]]:
    body = []
    rows = ([(table.ceiling, True, None)] if table.ceiling else []) + [
        (row, False, i) for i, row in enumerate(table.rows)]
    for row, ceiling, index in rows:
        texts = [html.escape(one_line(c)) for c in _cells(row, table, str, ceiling=ceiling)]
        if index is not None:
            texts[1] = (f"<a class='per-class-link' href='#{_view_id(table, index)}' "
                        f"title='per-class view'>{texts[1]}</a>")
        body.append(("ceiling" if ceiling else "",
                     list(zip(texts, _sort_keys(row, table, ceiling), strict=True))))
    return body


def _heatmap(table: Table) -> str:
    header = ["detector"] + [f"{c}<br>{html.escape(n).replace('_', '_<wbr>')}"
                             for c, n in table.class_names.items()]
    body = []
    rows = ([(table.ceiling, True, None)] if table.ceiling else []) + [
        (row, False, i) for i, row in enumerate(table.rows)]
    for row, ceiling, index in rows:
        per_class = row.run["aggregate"]["per_class"]
        name = _text(row.name) + (" (ceiling)" if ceiling else "")
        if index is not None:
            name = f"<a class='per-class-link' href='#{_view_id(table, index)}'>{name}</a>"
        cells = [(name, row.name.lower(), "")]
        for c in table.class_names:
            value = per_class.get(str(c), {}).get(RANKING_METRIC.name)
            background, colour = _heat(value)
            cells.append((_number(value), value, f"background:{background};color:{colour}"))
        body.append(("ceiling" if ceiling else "", cells))
    out = [f"<table id='per-class-{html.escape(table.anchor)}' class='heatmap per-class'><thead>"
           "<tr>" + "".join(f"<th onclick='sortTable(this)'{' class=class' if i else ''}>{h}"
                            "</th>" for i, h in enumerate(header)) + "</tr></thead><tbody>"]
    for row_class, cells in body:
        attribute = f" class='{row_class}'" if row_class else ""
        out.append(f"<tr{attribute}><td data-value='{_sort_value(cells[0][1])}'>{cells[0][0]}"
                   "</td>" + "".join(
                       f"<td class='heat' style='{style}' data-value='{_sort_value(v)}'>"
                       f"{c}</td>" for c, v, style in cells[1:]) + "</tr>")
    out.append("</tbody></table>")
    legend = "".join(f"<span style='background:{_heat(v)[0]};color:{_heat(v)[1]}'>{v:+g}</span>"
                     for v in (-1, -0.5, -0.1, 0, 0.1, 0.5, 1))
    return ("<div class='scroll'>" + "".join(out) + "</div><p class='legend'>class term: "
            f"{legend} (class 0: minus the false-alarm charge of the fault-free episodes)"
            "</p>")


def render_html(runs: list[dict[str, Any]], pictures: dict[Any, str] | None = None,
                built: tuple[list[Table], list[str]] | None = None) -> str:
    """The board as one self-contained HTML page (no external resources; ``pictures`` maps a
    run id to a per-class picture written next to the page, shown in its per-class view;
    ``built`` as :func:`render_markdown`'s)."""
    pictures = pictures or {}
    tables, notes = built or build_tables(runs)
    out = ["<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><meta name='viewport' "
           "content='width=device-width,initial-scale=1'><title>fdi-gym leaderboard</title>"
           f"<style>{_STYLE}</style><script>{_SCRIPT}</script></head><body>",
           "<h1>fdi-gym leaderboard</h1>",
           "<p id='intro'>" + _intro_html() + " Click a column header to sort; click a "
           "detector for its per-class view.</p>"]
    if not tables:
        out.append("<p>No official runs yet.</p>")
    else:
        out.append("<nav>" + "".join(f"<a href='#{html.escape(t.anchor)}'>"
                                     f"{html.escape(t.title.split(' (')[0])}</a>"
                                     for t in tables) + "</nav>")
    for table in tables:
        kind = "ranked" if table.ranked else "unranked"
        out.append(f"<section class='board {kind}' id='{html.escape(table.anchor)}'>"
                   f"<h2>{html.escape(table.title)}</h2><p class='commitment'>"
                   f"{table.n_episodes} episodes; seed commitment <code>"
                   f"{html.escape(table.commitment)}</code></p>")
        tradeoff, missing = _tradeoff_svg(table)
        left_out = (f" Not plotted (no detected fault): {_text(', '.join(missing))}."
                    if missing else "")
        out.append("<div class='plots'><figure>" + _interval_svg(table) + "<figcaption>"
                   + ("Ranks are intervals: rows whose paired difference is not significant "
                      "share a rank." if table.ranked else "Unranked: public seeds.")
                   + "</figcaption></figure><figure>" + tradeoff + "<figcaption>Each point "
                   f"with its {CONFIDENCE:.0%} intervals.{left_out}</figcaption></figure>"
                   "</div>")
        out.append("<h3>Scores</h3><div class='scroll'>" + _html_table(
            f"scores-{table.anchor}", f"scores {kind}", [html.escape(h) for h in HEADERS],
            _score_rows(table)) + "</div>")
        if table.ceiling is None:
            out.append("<p class='no-ceiling'>Ceiling: not computed (no privileged reference "
                       "run on these episodes).</p>")
        out += [f"<p class='note'>{html.escape(note)}</p>" for note in table.notes]
        out.append("<h3>Per fault class: the class's term of the isolation score</h3>"
                   + _heatmap(table))
        out += [_per_class_view(row, table, i, pictures) for i, row in enumerate(table.rows)]
        out.append("</section>")
    out += [f"<p class='note'>{html.escape(note)}</p>" for note in notes]
    failed = [r for r in runs if r["status"] == "failed"]
    if failed:
        out.append("<section id='failed'><h2>Failed runs</h2><ul>")
        for run in failed:
            out.append(f"<li>{_text(run['name'])} on {_text(run['env_id'])}/"
                       f"{_text(run['split'])}: <pre>{html.escape(one_line(run['message'], 2000))}"
                       "</pre></li>")
        out.append("</ul></section>")
    out.append(f"<script type='application/json' id='runs'>"
               f"{html.escape(json.dumps(len(runs)))}</script></body></html>")
    return "\n".join(out)
