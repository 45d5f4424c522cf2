"""Pictures of an episode: its signals, its truth and a detector's decisions, drawn headless.

One drawing serves the envs' ``render()`` (a rolling window of the last steps, see
:class:`~fdi_gym.envs.base.FaultDetectionEnv`) and the episode viewer
(:mod:`fdi_gym.viz`: a whole episode). It draws with numpy and Pillow directly, without a
display and without matplotlib: ``gymnasium.wrappers.RecordVideo`` calls ``render()`` after
every step, 5000 times per episode, so the cost of a frame is the cost of a video (measured in
``tests/test_rendering.py::test_the_cost_of_a_frame``, and in the README).

Layout, top to bottom:

* a header: env id, scenario, the current step and time, the true class and its onset, the
  last decision and its outcome, the outcome counts of the episode so far;
* one panel per continuous signal (name and unit from the spec's ``signals``; the y range is
  the range of the samples shown, printed at the panel's corners, with the latest value);
* one lane per on/off signal (unit ``0/1``, e.g. the two tanks' pumps and valves): dark = on;
* the *truth* lane: the true class at each step (:func:`~fdi_gym.faults.catalogue.active_class`):
  grey before the onset and in fault-free episodes, blue from the onset on; a vertical line
  marks the onset across every panel;
* the *decision* lane, once the env has been told decisions (the actions passed to ``step``):
  each step's decision against the true class at that step (:func:`decision_outcomes`);
* a legend.

Where a pixel column covers several steps (the viewer draws 5000 steps on about 1000 pixels),
a lane shows the *worst* outcome among them (false alarm > missed > wrong class > right class
> quiet), so a one-step false alarm stays visible; an on/off lane shows the share of steps on.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from fdi_gym.faults.catalogue import active_class

try:  # Pillow is the [render] extra's; envs without a render mode never import this module.
    from PIL import Image, ImageDraw, ImageFont
except ImportError:  # pragma: no cover - exercised only without the extra
    # Without Pillow the names are None; nothing reads them then (no render mode, no frame).
    Image = ImageDraw = ImageFont = None  # type: ignore[assignment]

__all__ = [
    "FRAME_HEIGHT",
    "FRAME_WIDTH",
    "OUTCOME_COLOURS",
    "OUTCOME_LABELS",
    "TRUTH_COLOURS",
    "EpisodeTrace",
    "EpisodeView",
    "Signal",
    "decision_outcomes",
    "draw_episode",
    "draw_text",
    "frame",
    "require_pillow",
    "signals_of",
    "text_width",
]

#: Size of an env's frame in pixels: multiples of 16, so video encoders take it unchanged.
FRAME_WIDTH = 960
FRAME_HEIGHT = 640

# Decision outcomes, in increasing priority (a pixel column shows its highest).
UNDECIDED, QUIET, RIGHT, WRONG_CLASS, MISSED, FALSE_ALARM = -1, 0, 1, 2, 3, 4
#: Outcome code -> legend label.
OUTCOME_LABELS: dict[int, str] = {
    QUIET: "no alarm, no fault",
    RIGHT: "alarm, right class",
    WRONG_CLASS: "alarm, wrong class",
    MISSED: "missed (no alarm after the onset)",
    FALSE_ALARM: "false alarm (before the onset / fault-free)",
}
_SHORT_LABELS = {
    QUIET: "quiet",
    RIGHT: "right class",
    WRONG_CLASS: "wrong class",
    MISSED: "missed",
    FALSE_ALARM: "false alarm",
    UNDECIDED: "not told",
}
#: Colour of each outcome (Okabe-Ito: readable with the common colour-vision deficiencies);
#: the viewer's interactive page uses the same.
OUTCOME_COLOURS: dict[int, tuple[int, int, int]] = {
    UNDECIDED: (255, 255, 255),
    QUIET: (232, 232, 232),
    RIGHT: (0, 158, 115),
    WRONG_CLASS: (230, 159, 0),
    MISSED: (204, 121, 167),
    FALSE_ALARM: (213, 94, 0),
}
#: Colours of the truth lane: no fault, fault.
TRUTH_COLOURS = ((215, 215, 215), (0, 114, 178))
_TRUTH_NOMINAL, _TRUTH_FAULT = TRUTH_COLOURS
_LINE, _ONSET, _AXIS, _TEXT, _MUTED = (
    (0, 90, 160),
    (60, 60, 60),
    (160, 160, 160),
    (20, 20, 20),
    (110, 110, 110),
)


def require_pillow() -> None:
    """Raise a clear error when Pillow (the ``render`` extra) is missing."""
    if Image is None:
        import gymnasium as gym

        raise gym.error.DependencyNotInstalled(
            'rendering needs Pillow: pip install "fdi-gym[render]" (Pillow, moviepy for '
            "RecordVideo, pygame-ce for render_mode='human')"
        )


@dataclass(frozen=True)
class Signal:
    """One observation entry as drawn: its name, unit and whether it is an on/off signal."""

    name: str
    unit: str

    @property
    def on_off(self) -> bool:
        return self.unit == "0/1"


def decision_outcomes(decisions: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Outcome code of each decision against the true class at its step (int8): right class,
    wrong class, false alarm (an alarm where the true class is 0), missed (no alarm where it is
    not) or quiet; ``truth`` is the true class at each step
    (:func:`~fdi_gym.faults.catalogue.active_class`)."""
    alarm, faulty = decisions != 0, truth != 0
    return np.where(
        faulty,
        np.where(decisions == truth, RIGHT, np.where(alarm, WRONG_CLASS, MISSED)),
        np.where(alarm, FALSE_ALARM, QUIET),
    ).astype(np.int8)


@dataclass(frozen=True)
class EpisodeView:
    """What one picture shows: steps ``first_step .. first_step + len(samples) - 1`` of an
    episode on an x axis ``span_steps`` steps wide.

    Attributes:
        env_id: the env, for the header.
        signals: the observation entries (one per column of ``samples``).
        class_names: the env's class names (index = class id, 0 = nominal).
        scenario: the scenario's name.
        fault_class: the scenario's class (0 = fault-free).
        onset_step: its onset (``-1`` if fault-free).
        samples: ``(n, n_signals)`` the one-sample observations (``history = 1``).
        decisions: ``(m,)`` with ``m <= n``: the decisions for the first ``m`` steps shown
            (``m = 0``: none told; the current step is never decided yet in an env).
        first_step: step index of ``samples[0]``.
        span_steps: x-axis width in steps (``>= n``; a rolling window keeps it fixed).
        sample_period_s: seconds per step, for the header.
        counts: outcome code -> steps of the whole episode so far (``None``: from the view).
    """

    env_id: str
    signals: tuple[Signal, ...]
    class_names: tuple[str, ...]
    scenario: str
    fault_class: int
    onset_step: int
    samples: np.ndarray
    decisions: np.ndarray
    first_step: int
    span_steps: int
    sample_period_s: float
    counts: Mapping[int, int] | None = None

    @property
    def steps(self) -> np.ndarray:
        return self.first_step + np.arange(len(self.samples))

    @property
    def truth(self) -> np.ndarray:
        return np.asarray(
            active_class(self.fault_class, self.onset_step, self.steps), dtype=np.int64
        )


class EpisodeTrace:
    """An episode as it runs, for the env's frames: its samples and the decisions told so far.

    Grows by doubling from ``capacity`` steps; ``samples[k]`` is step ``k``'s sample and
    ``decisions[k]`` the decision for it (one fewer decision than samples while the episode
    runs).
    """

    def __init__(self, n_signals: int, capacity: int) -> None:
        self._samples = np.zeros((max(int(capacity), 2), n_signals), dtype=np.float32)
        self._decisions = np.zeros(len(self._samples), dtype=np.int64)
        self.n_samples = 0
        self.info: dict[str, Any] = {}

    def start(self, sample: np.ndarray, info: Mapping[str, Any]) -> None:
        """A new episode: its first sample and its ``info`` (scenario, class, onset)."""
        self._samples[0] = sample
        self.n_samples = 1
        self.info = dict(info)

    def append(self, decision: int, sample: np.ndarray) -> None:
        """The decision for the latest step, then the next step's sample."""
        n = self.n_samples
        if n == len(self._samples):
            self._samples = np.concatenate([self._samples, np.zeros_like(self._samples)])
            self._decisions = np.concatenate([self._decisions, np.zeros_like(self._decisions)])
        self._decisions[n - 1] = decision
        self._samples[n] = sample
        self.n_samples = n + 1

    @property
    def samples(self) -> np.ndarray:
        return self._samples[: self.n_samples]

    @property
    def decisions(self) -> np.ndarray:
        return self._decisions[: max(self.n_samples - 1, 0)]

    def view(
        self,
        env_id: str,
        signals: tuple[Signal, ...],
        class_names: tuple[str, ...],
        sample_period_s: float,
        window_steps: int,
    ) -> EpisodeView:
        """The last ``window_steps`` steps (fewer at the start: the axis stays that wide)."""
        n = self.n_samples
        first = max(0, n - window_steps)
        decisions = self.decisions
        fault_class = int(self.info.get("fault_class", 0))
        onset = int(self.info.get("onset_step", -1))
        truth = np.asarray(active_class(fault_class, onset, np.arange(len(decisions))))
        counts = np.bincount(decision_outcomes(decisions, truth), minlength=FALSE_ALARM + 1)
        return EpisodeView(
            env_id=env_id,
            signals=signals,
            class_names=class_names,
            scenario=str(self.info.get("scenario", "")),
            fault_class=fault_class,
            onset_step=onset,
            samples=self._samples[first:n],
            decisions=decisions[first:],
            first_step=first,
            span_steps=window_steps,
            sample_period_s=sample_period_s,
            counts={code: int(c) for code, c in enumerate(counts)},
        )


# -- drawing --------------------------------------------------------------------------------------
class _Text:
    """Text as cached glyph masks, blended into a numpy frame.

    FreeType through ``ImageDraw.text`` took 0.4 ms per string here (12 of a frame's 16 ms);
    a string composed from cached glyphs and blended with numpy costs tens of microseconds, and
    repeated strings (labels, legend) are cached whole. No kerning: labels, not typesetting.
    """

    def __init__(self, size: int) -> None:
        try:
            self.font = ImageFont.load_default(size=size)
        except TypeError:  # Pillow < 10.1: one bitmap size only
            self.font = ImageFont.load_default()
        # Pillow's stubs type the bitmap fallback without getmetrics; it has one (Pillow < 10.1).
        ascent, descent = self.font.getmetrics()  # type: ignore[union-attr]
        self.ascent, self.height = ascent, ascent + descent
        self._glyphs: dict[str, tuple[np.ndarray, float]] = {}
        self._strings: dict[str, np.ndarray] = {}

    def _glyph(self, char: str) -> tuple[np.ndarray, float]:
        if char not in self._glyphs:
            advance = float(self.font.getlength(char))
            canvas = Image.new("L", (int(np.ceil(advance)) + 4, self.height + 2), 0)
            ImageDraw.Draw(canvas).text(
                (2, self.ascent), char, fill=255, font=self.font, anchor="ls"
            )
            alpha = np.asarray(canvas, dtype=np.float32)[: self.height] / 255.0
            self._glyphs[char] = (alpha, advance)
        return self._glyphs[char]

    def width(self, text: str) -> int:
        return int(np.ceil(sum(self._glyph(c)[1] for c in text)))

    def mask(self, text: str) -> np.ndarray:
        """The string's coverage, float32 in [0, 1] (cached)."""
        cached = self._strings.get(text)
        if cached is not None:
            return cached
        out = np.zeros((self.height, self.width(text) + 4), dtype=np.float32)
        x = 0.0
        for char in text:
            glyph, advance = self._glyph(char)
            left = round(x)
            part = out[:, left : left + glyph.shape[1]]
            np.maximum(part, glyph[:, : part.shape[1]], out=part)
            x += advance
        if len(self._strings) > 4096:  # bounded: numbers change every frame
            self._strings.clear()
        self._strings[text] = out
        return out

    def draw(
        self,
        frame: np.ndarray,
        xy: tuple[float, float],
        text: str,
        fill: tuple[int, int, int],
        anchor: str = "la",
    ) -> None:
        """Blend ``text`` into ``frame`` (``uint8 (h, w, 3)``); ``anchor`` as Pillow's: ``l``,
        ``m`` or ``r`` horizontally, ``a`` (top) or ``d`` (bottom) vertically."""
        mask = self.mask(text)
        h, w = mask.shape
        x = round(xy[0]) - 2  # the glyphs' left padding
        x -= {"l": 0, "m": w // 2 - 2, "r": w - 4}[anchor[0]]
        y = round(xy[1]) - (h if anchor[1] == "d" else 0)
        top, left = max(y, 0), max(x, 0)
        bottom, right = min(y + h, frame.shape[0]), min(x + w, frame.shape[1])
        if bottom <= top or right <= left:
            return
        alpha = mask[top - y : bottom - y, left - x : right - x, None]
        region = frame[top:bottom, left:right]
        region[:] = region + (np.asarray(fill, np.float32) - region) * alpha


@functools.lru_cache(maxsize=8)
def _text(size: int) -> _Text:
    return _Text(size)


def _format(value: float) -> str:
    return f"{value:.4g}"


def _fit(text: _Text, string: str, width: int) -> str:
    """``string``, cut with an ellipsis to at most ``width`` pixels."""
    if text.width(string) <= width:
        return string
    while string and text.width(string + "...") > width:
        string = string[:-1]
    return string + "..."


def _wrap(text: _Text, string: str, width: int) -> list[str]:
    """``string`` broken into lines of at most ``width`` pixels: at its fields (separated by
    three spaces), a field wider than a line at its spaces, and only a word wider than a line
    cut with an ellipsis (a long scenario or detector name stays readable, never clipped)."""
    tokens: list[tuple[str, str]] = []  # (separator before, word)
    for index, part in enumerate(string.split("   ")):
        words = [part] if text.width(part) <= width else part.split(" ")
        tokens += [("   " if index and not k else " " if k else "", w) for k, w in enumerate(words)]
    lines: list[str] = []
    current = ""
    for separator, word in tokens:
        if current and text.width(current + separator + word) <= width:
            current += separator + word
        else:
            if current:
                lines.append(current)
            current = _fit(text, word, width)
    return [*lines, current] if current or not lines else lines


def _ticks(first: int, last: int, most: int = 8) -> list[int]:
    """Round step numbers in ``[first, last]``: multiples of 1, 2 or 5 times a power of ten,
    at most ``most`` of them."""
    extent = max(last - first, 1)
    base = 10 ** int(np.floor(np.log10(extent)))
    for step in (
        base // 10 or 1,
        max(base // 5, 1),
        max(base // 2, 1),
        base,
        2 * base,
        5 * base,
        10 * base,
    ):
        ticks = list(range(-(-first // step) * step, last + 1, step))
        if len(ticks) <= most:
            return ticks
    return [first, last]


def _columns(span: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """First and end (exclusive) step offset of each of ``width`` pixel columns over ``span``
    steps (a step may cover several columns)."""
    start = (np.arange(width) * span) // width
    end = np.maximum(((np.arange(width) + 1) * span) // width, start + 1)
    return start, end


def _worst_per_column(codes: np.ndarray, span: int, width: int) -> np.ndarray:
    """Highest code of the steps of each column; ``UNDECIDED`` where no step is shown."""
    padded = np.full(span, UNDECIDED, dtype=np.int8)
    padded[: len(codes)] = codes
    start, _ = _columns(span, width)
    return np.maximum.reduceat(padded, start)


def _share_per_column(on: np.ndarray, span: int, width: int) -> np.ndarray:
    """Share of steps on in each column (NaN where no step is shown)."""
    start, end = _columns(span, width)
    sums = np.concatenate([[0.0], np.cumsum(on, dtype=np.float64)])
    n = len(on)
    shown = start < n
    s, e = np.minimum(start, n), np.minimum(end, n)
    share = np.full(width, np.nan)
    share[shown] = (sums[e[shown]] - sums[s[shown]]) / (e[shown] - s[shown])
    return share


def _header(view: EpisodeView) -> tuple[str, str]:
    n = len(view.samples)
    step = view.first_step + n - 1
    names = view.class_names
    if view.fault_class:
        truth = (
            f"truth: class {view.fault_class} {names[view.fault_class]} from step {view.onset_step}"
        )
    else:
        truth = "truth: fault-free"
    line1 = (
        f"{view.env_id}   scenario {view.scenario}   step {step} "
        f"(t = {step * view.sample_period_s:g} s)   {truth}"
    )
    m = len(view.decisions)
    if not m:
        return line1, "decisions: none told yet (pass actions to step)"
    truth_told = view.truth[:m]
    last = int(view.decisions[-1])
    outcome = int(decision_outcomes(view.decisions[-1:], truth_told[-1:])[0])
    said = f"{last} {names[last]}" if 0 <= last < len(names) else str(last)
    counts = view.counts
    if counts is None:
        counts = dict(
            enumerate(
                np.bincount(
                    decision_outcomes(view.decisions, truth_told), minlength=FALSE_ALARM + 1
                ).tolist()
            )
        )
    line2 = (
        f"decision for step {view.first_step + m - 1}: {said} ({_SHORT_LABELS[outcome]})"
        "   steps so far: "
        + ", ".join(
            f"{counts.get(code, 0)} {_SHORT_LABELS[code]}"
            for code in (RIGHT, WRONG_CLASS, FALSE_ALARM, MISSED)
        )
    )
    return line1, line2


def _fill(region: np.ndarray, colour: tuple[int, int, int]) -> None:
    """Fill a ``(h, w, 3)`` view with one colour, a row of bytes at a time (numpy's own
    broadcast of a 3-vector loops over 3 bytes at a time: 10x slower here)."""
    h, w, _ = region.shape
    if h and w:
        region.reshape(h, w * 3)[:] = np.tile(np.asarray(colour, dtype=np.uint8), w)


def _rectangle(
    frame: np.ndarray,
    x0: int,
    y0: int,
    x1: int,
    y1: int,
    fill: tuple[int, int, int] | None,
    outline: tuple[int, int, int] | None = None,
) -> None:
    """Pixels ``[x0, x1] x [y0, y1]`` (inclusive), filled and/or outlined."""
    if fill is not None:
        _fill(frame[y0 : y1 + 1, x0 : x1 + 1], fill)
    if outline is not None:
        colour = np.array(outline, dtype=np.uint8)
        frame[y0, x0 : x1 + 1] = frame[y1, x0 : x1 + 1] = colour
        frame[y0 : y1 + 1, x0] = frame[y0 : y1 + 1, x1] = colour


def _polyline(
    frame: np.ndarray,
    x0: int,
    y0: int,
    width: int,
    height: int,
    xs: np.ndarray,
    ys: np.ndarray,
    colour: tuple[int, int, int],
) -> None:
    """The line through ``(xs, ys)`` (increasing ``xs``, pixels relative to ``(x0, y0)``) in a
    ``width`` x ``height`` box: each pixel column spans the line's y range over that column
    (the samples inside it and the line at its two edges), one pixel wide."""
    if len(xs) == 0:
        return
    columns = np.arange(width)
    inside = (
        (columns + 1 > xs[0]) & (columns < xs[-1] + 1e-9) if len(xs) > 1 else columns == int(xs[0])
    )
    edges_low = np.interp(columns, xs, ys)
    edges_high = np.interp(columns + 1, xs, ys)
    low, high = np.minimum(edges_low, edges_high), np.maximum(edges_low, edges_high)
    which = np.clip(xs.astype(np.int64), 0, width - 1)  # non-decreasing: xs increase
    starts = np.flatnonzero(np.concatenate([[True], which[1:] != which[:-1]]))
    cols = which[starts]
    low[cols] = np.minimum(low[cols], np.minimum.reduceat(ys, starts))
    high[cols] = np.maximum(high[cols], np.maximum.reduceat(ys, starts))
    top = np.clip(np.floor(low), 0, height - 1).astype(np.int64)[inside]
    bottom = np.clip(np.floor(high), 0, height - 1).astype(np.int64)[inside]
    # Every pixel of every column's span, as flat indices (no full-box mask).
    lengths = bottom - top + 1
    first = np.cumsum(lengths) - lengths
    offsets = np.arange(int(lengths.sum())) - np.repeat(first, lengths)
    rows = y0 + np.repeat(top, lengths) + offsets
    frame[rows, x0 + np.repeat(columns[inside], lengths)] = np.asarray(colour, np.uint8)


def draw_episode(
    frame: np.ndarray,
    box: tuple[int, int, int, int],
    view: EpisodeView,
    header: Sequence[str] | None = None,
    legend: bool = True,
) -> None:
    """Draw ``view`` into ``box = (left, top, right, bottom)`` of ``frame``
    (``uint8 (h, w, 3)``, changed in place). ``header``: the lines above the panels (default:
    the env's two lines, see the module docstring, and each signal's latest value); ``legend``:
    draw the outcome legend."""
    require_pillow()
    left, top, right, bottom = box
    small, big = _text(11), _text(13)
    texts: list[tuple[_Text, tuple[float, float], str, tuple[int, int, int], str]] = []
    lanes: list[tuple[int, int, np.ndarray]] = []  # (y, height, rgb per column)
    label_w = 150
    x0, x1 = left + label_w, right - 12
    plot_w = max(x1 - x0, 1)
    span = max(int(view.span_steps), len(view.samples), 1)
    y = top + 4
    for line in _header(view) if header is None else header:
        for piece in _wrap(big, line, right - left - 16):
            texts.append((big, (left + 8, y), piece, _TEXT, "la"))
            y += 18
    y += 6

    continuous = [i for i, s in enumerate(view.signals) if not s.on_off]
    on_off = [i for i, s in enumerate(view.signals) if s.on_off]
    lane_h, lane_gap, gap = 11, 2, 8
    axis_h, legend_h = 16, (20 if legend else 0)
    fixed = (
        len(on_off) * (lane_h + lane_gap)
        + 2 * (lane_h + 4 + lane_gap)
        + axis_h
        + legend_h
        + gap * 2
    )
    panel_h = max((bottom - y - fixed) // max(len(continuous), 1) - gap, 20)
    samples = np.asarray(view.samples, dtype=np.float64)
    n = len(samples)
    xs = (np.arange(n) + 0.5) * plot_w / span  # relative to x0
    plot_top = y

    for column in continuous:
        signal = view.signals[column]
        values = samples[:, column]
        finite = values[np.isfinite(values)]
        low, high = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
        pad = (high - low) * 0.16 or max(abs(high) * 0.01, 1e-3)  # room for the labels
        low, high = low - pad, high + pad
        _rectangle(frame, x0, y, x1, y + panel_h, (255, 255, 255), _AXIS)
        if n:
            ys = panel_h - (values - low) / (high - low) * panel_h
            ys = np.where(np.isfinite(ys), ys, panel_h - 1)
            _polyline(frame, x0 + 1, y + 1, plot_w - 1, panel_h - 1, xs, ys, _LINE)
        texts.append(
            (small, (left + 8, y + 1), _fit(small, signal.name, label_w - 12), _TEXT, "la")
        )
        now = (
            f"   now {_format(values[-1])}"
            if header is None and n and np.isfinite(values[-1])
            else ""
        )
        texts.append((small, (left + 8, y + 15), f"[{signal.unit}]{now}", _MUTED, "la"))
        texts += [
            (small, (x0 + 3, y + 1), _format(high), _MUTED, "la"),
            (small, (x0 + 3, y + panel_h - 1), _format(low), _MUTED, "ld"),
        ]
        y += panel_h + gap

    for column in on_off:
        share = _share_per_column(samples[:, column] > 0.5, span, plot_w)
        level = np.where(np.isnan(share), 255.0, 235.0 - share * 175.0).astype(np.uint8)
        lanes.append((y, lane_h, np.repeat(level[:, None], 3, axis=1)))
        texts.append((small, (x0 - 4, y - 1), view.signals[column].name, _TEXT, "ra"))
        y += lane_h + lane_gap
    y += gap

    truth_cols = _worst_per_column((view.truth != 0).astype(np.int8), span, plot_w)
    truth_rgb = np.array([(255, 255, 255), _TRUTH_NOMINAL, _TRUTH_FAULT], dtype=np.uint8)[
        truth_cols + 1
    ]
    lanes.append((y, lane_h + 4, truth_rgb))
    texts.append((small, (x0 - 4, y + 1), "truth", _TEXT, "ra"))
    y += lane_h + 4 + lane_gap
    m = len(view.decisions)
    outcomes = decision_outcomes(np.asarray(view.decisions), view.truth[:m])
    colours = np.array(
        [OUTCOME_COLOURS[code] for code in range(UNDECIDED, FALSE_ALARM + 1)], dtype=np.uint8
    )
    lanes.append((y, lane_h + 4, colours[_worst_per_column(outcomes, span, plot_w) + 1]))
    texts.append((small, (x0 - 4, y + 1), "decision", _TEXT, "ra"))
    y += lane_h + 4 + lane_gap
    lanes_bottom = y

    # The step axis (the last step of the span at the right edge) and the legend.
    frame[y + 1, x0 : x1 + 1] = _AXIS
    for tick in _ticks(view.first_step, view.first_step + span - 1):
        x = int(x0 + (tick - view.first_step + 0.5) * plot_w / span)
        frame[y + 1 : y + 5, x] = _AXIS
        texts.append((small, (min(max(x, x0 + 12), x1 - 12), y + 4), str(tick), _MUTED, "ma"))
    texts.append((small, (x0 - 4, y + 4), "step", _MUTED, "ra"))
    y += axis_h + 4
    x = left + 8
    for code in (RIGHT, WRONG_CLASS, FALSE_ALARM, MISSED, QUIET) if legend else ():
        _rectangle(frame, x, y + 2, x + 10, y + 12, OUTCOME_COLOURS[code], _AXIS)
        label = OUTCOME_LABELS[code]
        texts.append((small, (x + 14, y + 1), label, _TEXT, "la"))
        x += 22 + small.width(label)
    if legend:
        _rectangle(frame, x, y + 2, x + 10, y + 12, _TRUTH_FAULT)
        texts.append((small, (x + 14, y + 1), "truth: fault", _TEXT, "la"))

    for lane_y, height, rgb in lanes:
        frame[lane_y : lane_y + height, x0 : x0 + plot_w] = rgb[None, :, :]  # rgb: (w, 3) array
    # The onset across every panel and lane (over the lanes, under the text).
    if view.fault_class and view.first_step <= view.onset_step < view.first_step + span:
        x = int(x0 + (view.onset_step - view.first_step + 0.5) * plot_w / span)
        frame[plot_top:lanes_bottom, max(x - 1, 0) : x + 1] = _ONSET
        texts.append((small, (x + 3, plot_top + 1), "onset", _ONSET, "la"))
    for text, xy, string, fill, anchor in texts:
        text.draw(frame, xy, string, fill, anchor)


def draw_text(
    frame: np.ndarray,
    xy: tuple[float, float],
    text: str,
    size: int = 11,
    fill: tuple[int, int, int] = _TEXT,
    anchor: str = "la",
) -> None:
    """Text into ``frame`` (``uint8 (h, w, 3)``) as the panels' labels are drawn; ``anchor``:
    ``l``/``m``/``r`` then ``a`` (top) or ``d`` (bottom)."""
    require_pillow()
    _text(size).draw(frame, xy, text, fill, anchor)


def text_width(text: str, size: int = 11) -> int:
    """Width in pixels of ``text`` as :func:`draw_text` draws it."""
    require_pillow()
    return _text(size).width(text)


def frame(view: EpisodeView, width: int = FRAME_WIDTH, height: int = FRAME_HEIGHT) -> np.ndarray:
    """``view`` as an RGB frame, ``uint8 (height, width, 3)`` (what ``render()`` returns)."""
    require_pillow()
    out = np.full((height, width, 3), 250, dtype=np.uint8)
    draw_episode(out, (0, 0, width, height), view)
    return out


def signals_of(
    spec_signals: Mapping[str, tuple[str, str]], names: Sequence[str]
) -> tuple[Signal, ...]:
    """The :class:`Signal` of each observation entry from a spec's ``signals``."""
    return tuple(Signal(name, spec_signals[name][0]) for name in names)
