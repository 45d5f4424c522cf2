"""The HTML board's pictures: inline SVG (score intervals, detection time against false
alarms, per-class bars) and the colour scale of a class term."""

from __future__ import annotations

import html

import numpy as np

from fdi_gym.metrics import RANKING_METRIC
from fdi_gym.metrics.registry import metric
from fdi_gym.metrics.uncertainty import (
    CONFIDENCE,
)
from leaderboard.board.cells import (
    fmt_number,
    rank_range,
)
from leaderboard.board.tables import (
    Row,
    Table,
)
from leaderboard.untrusted import one_line

_NEGATIVE, _POSITIVE = (213, 94, 0), (0, 114, 178)  # Okabe-Ito vermillion and blue


def heat_colours(value: float | None) -> tuple[str, str]:
    """Background and text colour of a class term in [-1, 1] (diverging: blue above 0,
    vermillion below, white at 0; grey if undefined)."""
    if value is None or np.isnan(value):
        return "#f2f2f2", "#555"
    share = min(abs(float(value)), 1.0)
    end = _POSITIVE if value > 0 else _NEGATIVE
    rgb = [round(255 + (c - 255) * share) for c in end]
    return "#" + "".join(f"{c:02x}" for c in rgb), ("#fff" if share > 0.55 else "#111")


def _svg(width: int, height: int, label: str, body: list[str]) -> str:
    return (
        f"<svg viewBox='0 0 {width} {height}' role='img' aria-label='{html.escape(label)}' "
        "xmlns='http://www.w3.org/2000/svg' font-family='sans-serif' font-size='13'>"
        + "".join(body)
        + "</svg>"
    )


def interval_svg(table: Table) -> str:
    """Every row's ranking score with its 95 % interval and rank, the ceiling as a line."""
    rows = table.rows
    width, row_h, left, right, top = 720, 24, 210, 90, 24
    height = top + row_h * max(len(rows), 1) + 34
    estimates = [r.estimates[RANKING_METRIC.name] for r in rows]
    lows = [e.low if not np.isnan(e.low) else e.value for e in estimates]
    ceiling = (
        table.ceiling.estimates[RANKING_METRIC.name].value if table.ceiling is not None else None
    )
    low = max(min([0.0, *lows]) - 0.05, -1.05)
    high = 1.0
    scale = (width - left - right) / (high - low)

    def x(value: float) -> float:
        return left + (min(max(value, low), high) - low) * scale

    body = [
        f"<line x1='{x(0):.1f}' y1='{top - 8}' x2='{x(0):.1f}' y2='{height - 30}' stroke='#999'/>"
    ]
    for tick in np.arange(np.ceil(low * 4) / 4, high + 1e-9, 0.25):
        body.append(
            f"<text x='{x(tick):.1f}' y='{height - 14}' text-anchor='middle' "
            f"fill='#555'>{tick:g}</text>"
        )
    body.append(
        f"<text x='{left + (width - left - right) / 2:.0f}' y='{height - 1}' "
        f"text-anchor='middle' fill='#333'>{html.escape(RANKING_METRIC.label)} with "
        f"its {CONFIDENCE:.0%} interval (1 = perfect, 0 = never alarming)</text>"
    )
    if ceiling is not None:
        body.append(
            f"<line x1='{x(ceiling):.1f}' y1='{top - 8}' x2='{x(ceiling):.1f}' "
            f"y2='{height - 30}' stroke='#7a5' stroke-dasharray='4 3'/><text "
            f"x='{x(ceiling):.1f}' y='{top - 10}' text-anchor='middle' fill='#575'>"
            "ceiling</text>"
        )
    for i, (row, est) in enumerate(zip(rows, estimates, strict=True)):
        y = top + i * row_h + row_h / 2
        # The plot's label keeps the range only (its column is narrow); the tables carry the
        # no-evidence mark.
        label = (f"{rank_range(row)}. " if row.rank else "") + one_line(row.name, 28)
        body.append(
            f"<text x='{left - 8}' y='{y + 4:.1f}' text-anchor='end'>{html.escape(label)}</text>"
        )
        if not np.isnan(est.low):
            body.append(
                f"<line x1='{x(est.low):.1f}' y1='{y:.1f}' x2='{x(est.high):.1f}' "
                f"y2='{y:.1f}' stroke='#0072b2' stroke-width='3'/>"
            )
        if est.value < low:
            body.append(f"<path d='M{left - 2} {y:.1f} l8 -5 v10 z' fill='#d55e00'/>")
        else:
            body.append(f"<circle cx='{x(est.value):.1f}' cy='{y:.1f}' r='4.5' fill='#003f66'/>")
        body.append(
            f"<text x='{width - right + 6}' y='{y + 4:.1f}' fill='#333'>"
            f"{fmt_number(est.value, RANKING_METRIC.precision)}</text>"
        )
    return _svg(width, height, f"{RANKING_METRIC.label} with intervals", body)


def tradeoff_svg(table: Table) -> tuple[str, list[str]]:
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

    x_max = (
        max(
            [fx(max(fa.value, fa.high if not np.isnan(fa.high) else 0.0)) for _, fa, _ in points]
            + [1.0]
        )
        * 1.05
    )
    y_max = (
        max(
            [max(dt.value, dt.high if not np.isnan(dt.high) else 0.0) for _, _, dt in points]
            + [10.0]
        )
        * 1.08
    )

    def x(value: float) -> float:
        return left + fx(value) / x_max * (width - left - right)

    def y(value: float) -> float:
        return height - bottom - value / y_max * (height - bottom - top)

    body = [
        f"<line x1='{left}' y1='{height - bottom}' x2='{width - right}' "
        f"y2='{height - bottom}' stroke='#333'/>",
        f"<line x1='{left}' y1='{top}' x2='{left}' y2='{height - bottom}' stroke='#333'/>",
    ]
    for tick in (0, 1, 3, 10, 30, 100, 300, 1000):
        if fx(tick) <= x_max:
            body.append(
                f"<text x='{x(tick):.1f}' y='{height - bottom + 16}' "
                f"text-anchor='middle' fill='#555'>{tick}</text>"
            )
    step = 10 ** np.floor(np.log10(y_max / 2))
    for tick in np.arange(0, y_max, step * (2 if y_max / step > 8 else 1)):
        body.append(
            f"<text x='{left - 6}' y='{y(tick) + 4:.1f}' text-anchor='end' "
            f"fill='#555'>{tick:.0f}</text>"
        )
    body += [
        f"<text x='{(left + width - right) / 2:.0f}' y='{height - 8}' text-anchor='middle'"
        f" fill='#333'>false alarms per 1000 fault-free steps (log scale of 1 + x)</text>",
        f"<text x='14' y='{(top + height - bottom) / 2:.0f}' text-anchor='middle' "
        f"transform='rotate(-90 14 {(top + height - bottom) / 2:.0f})' fill='#333'>"
        "median detection time t_dt (steps)</text>",
    ]
    names = [html.escape(one_line(row.name, 28)) for row, _, _ in points]
    labels = place_labels(
        [(x(fa.value), y(dt.value), label_width(one_line(row.name, 28))) for row, fa, dt in points],
        (left, top, width, height - bottom),
    )
    for i, (row, fa, dt) in enumerate(points):
        cx, cy = x(fa.value), y(dt.value)
        colour = "#575" if row is table.ceiling else "#0072b2"
        if not np.isnan(fa.low):
            body.append(
                f"<line x1='{x(fa.low):.1f}' y1='{cy:.1f}' x2='{x(fa.high):.1f}' "
                f"y2='{cy:.1f}' stroke='{colour}'/>"
            )
        if not np.isnan(dt.low):
            body.append(
                f"<line x1='{cx:.1f}' y1='{y(dt.low):.1f}' x2='{cx:.1f}' "
                f"y2='{y(dt.high):.1f}' stroke='{colour}'/>"
            )
        lx, ly, anchor = labels[i]
        if abs(ly - (cy - 5)) > _LINE_PX:  # moved off its point: a leader line says whose it is
            body.append(
                f"<line x1='{cx:.1f}' y1='{cy:.1f}' x2='{lx:.1f}' y2='{ly - 4:.1f}' "
                "stroke='#bbb' stroke-width='0.8'/>"
            )
        body.append(
            f"<circle cx='{cx:.1f}' cy='{cy:.1f}' r='4' fill='{colour}'/><text "
            f"class='point-label' x='{lx:.1f}' y='{ly:.1f}' text-anchor='{anchor}' "
            f"fill='#222'>{names[i]}</text>"
        )
    return _svg(width, height, "detection time against false alarms", body), missing


#: Width of a 13 px sans-serif character, generous (DejaVu Sans, Chromium's default on
#: Debian, averages about 7.5 px), and a label's height above and below its baseline (its
#: bounding box there: 15.1 px): a label never leaves its box.
_CHAR_PX, _ASCENT_PX, _DESCENT_PX = 8.2, 12.5, 3.5


_LINE_PX = _ASCENT_PX + _DESCENT_PX


def label_width(text: str) -> float:
    return len(text) * _CHAR_PX


def place_labels(
    points: list[tuple[float, float, float]], box: tuple[float, float, float, float]
) -> list[tuple[float, float, str]]:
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
            if not any(
                rect[0] < p[2] and p[0] < rect[2] and rect[1] < p[3] and p[1] < rect[3]
                for p in placed
            ):
                break
        else:
            ly, rect = base, (x0, base - _ASCENT_PX, x0 + w, base + _DESCENT_PX)
        placed.append(rect)
        out[i] = (x0 + w if anchor == "end" else x0, ly, anchor)
    return out


def class_bars_svg(row: Row, table: Table) -> str:
    """One row's class terms as bars (the ceiling's as ticks)."""
    per_class = row.run["aggregate"]["per_class"]
    ceiling = table.ceiling.run["aggregate"]["per_class"] if table.ceiling else {}
    width, row_h, left, right = 640, 18, 230, 60
    classes = list(table.class_names.items())
    height = row_h * len(classes) + 30
    mid = left + (width - left - right) / 2
    half = (width - left - right) / 2
    body = [
        f"<line x1='{mid:.1f}' y1='0' x2='{mid:.1f}' y2='{height - 24}' stroke='#999'/>",
        f"<text x='{left}' y='{height - 6}' fill='#555'>-1</text><text x='{mid:.1f}' "
        f"y='{height - 6}' text-anchor='middle' fill='#555'>0</text><text "
        f"x='{width - right}' y='{height - 6}' text-anchor='end' fill='#555'>1</text>",
    ]
    for i, (c, name) in enumerate(classes):
        value = per_class.get(str(c), {}).get(RANKING_METRIC.name)
        y = i * row_h
        body.append(
            f"<text x='{left - 6}' y='{y + 13}' text-anchor='end'>"
            f"{html.escape(one_line(f'{c} {name}', 34))}</text>"
        )
        if value is not None:
            fill, _ = heat_colours(value if value else 0.0)
            x0, x1 = sorted((mid, mid + max(min(value, 1.0), -1.0) * half))
            body.append(
                f"<rect x='{x0:.1f}' y='{y + 3}' width='{max(x1 - x0, 1):.1f}' "
                f"height='{row_h - 6}' fill='{fill}' stroke='#777'/>"
            )
        body.append(f"<text x='{width - right + 6}' y='{y + 13}'>{fmt_number(value)}</text>")
        reference = ceiling.get(str(c), {}).get(RANKING_METRIC.name)
        if reference is not None:
            cx = mid + max(min(reference, 1.0), -1.0) * half
            body.append(
                f"<line x1='{cx:.1f}' y1='{y + 1}' x2='{cx:.1f}' y2='{y + row_h - 1}' "
                "stroke='#575' stroke-width='2'/>"
            )
    return _svg(width, height, f"class terms of {one_line(row.name, 60)}", body)
