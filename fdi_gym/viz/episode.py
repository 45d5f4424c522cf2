"""One episode for people: its signals, a detector's decisions, the truth and its indices, as a
PNG (:func:`episode_png`) or a self-contained interactive HTML page (:func:`episode_html`).

Arrays in, pictures out: this module runs no detector. The decisions come from the caller --
the leaderboard's viewer (``python -m leaderboard view``) gets them from the sandboxed detector
process of the evaluator, since a submitted spec is untrusted here too. The observations are
re-simulated from the episode's seed and scenario (:func:`simulate`): a decision never feeds
back into the plant, so they are exactly what the detector saw. Every number shown comes from
:mod:`fdi_gym.metrics` (:func:`~fdi_gym.metrics.episode_values`: patan2007's indices and the
score's terms of this episode).
"""

from __future__ import annotations

import html
import json
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any, cast

import gymnasium as gym
import numpy as np

import fdi_gym
from fdi_gym.envs.base import FaultDetectionEnv
from fdi_gym.faults.catalogue import Scenario
from fdi_gym.metrics import INDEX_KEYS, METRICS, BenchmarkZone, Decisions, episode_values
from fdi_gym.metrics.score import WindowSteps, window_of
from fdi_gym.rendering import (
    FALSE_ALARM,
    MISSED,
    OUTCOME_COLOURS,
    OUTCOME_LABELS,
    QUIET,
    RIGHT,
    TRUTH_COLOURS,
    WRONG_CLASS,
    EpisodeView,
    Signal,
    decision_outcomes,
    draw_episode,
    draw_text,
    require_pillow,
    signals_of,
)

__all__ = ["Episode", "episode_html", "episode_image", "episode_png", "metric_rows", "simulate"]


def simulate(
    env_id: str, scenario: str | Scenario, seed: int, n_steps: int | None = None
) -> np.ndarray:
    """The observations ``(n_steps, obs_dim)`` float32 of the episode
    ``env.reset(seed=seed, options={"scenario": scenario})`` (``n_steps``: the env's episode
    length), as the env returns them."""
    env = cast(FaultDetectionEnv, gym.make(env_id).unwrapped)
    steps = env.episode_steps if n_steps is None else int(n_steps)
    observation, _ = env.reset(seed=int(seed), options={"scenario": scenario})
    out = np.empty((steps, *observation.shape), dtype=np.float32)
    out[0] = observation
    for step in range(1, steps):
        out[step] = env.step(0)[0]  # decisions never reach the plant
    return out


@dataclass(frozen=True)
class Episode:
    """One episode with a detector's decisions, as the viewer draws it.

    Attributes:
        env_id: the env.
        scenario: the scenario's name.
        fault_class, onset_step, magnitude: the truth (``onset_step`` ``-1`` if fault-free).
        samples: ``(n_steps, n_signals)`` float32 observations (``history = 1``).
        decisions: ``(n_steps,)`` the detector's decision for each step.
        zone, detection_window_steps: how the episode is scored (the run's; the window of
            every class id, or one for all).
        seed: the episode's seed (``None`` where withheld).
        index: the episode's index in its split (``None`` outside a split).
        detector: what decided (a name or spec, for the title).
    """

    env_id: str
    scenario: str
    fault_class: int
    onset_step: int
    magnitude: float
    samples: np.ndarray
    decisions: np.ndarray
    zone: BenchmarkZone
    detection_window_steps: WindowSteps
    seed: int | None = None
    index: int | None = None
    detector: str = ""

    @cached_property
    def _env(self) -> Any:
        return gym.make(self.env_id).unwrapped

    @property
    def signals(self) -> tuple[Signal, ...]:
        env = self._env
        return signals_of(env.plant_spec.signals, env.plant.observation_names)

    @property
    def class_names(self) -> tuple[str, ...]:
        return tuple(self._env.catalogue.class_names)

    @cached_property
    def values(self) -> dict[str, float]:
        """Every metric's value on this episode (``fdi_gym.metrics``), by record key."""
        decisions = Decisions(
            np.asarray(self.decisions, dtype=np.int64)[None, :],
            np.array([self.fault_class]),
            np.array([self.onset_step if self.fault_class else -1]),
            self.zone,
            self.detection_window_steps,
        )
        return {key: float(value[0]) for key, value in episode_values(decisions).items()}

    def view(self, first: int = 0, stop: int | None = None) -> EpisodeView:
        """Steps ``first .. stop - 1`` (default: the whole episode)."""
        stop = len(self.samples) if stop is None else stop
        return EpisodeView(
            env_id=self.env_id,
            signals=self.signals,
            class_names=self.class_names,
            scenario=self.scenario,
            fault_class=self.fault_class,
            onset_step=self.onset_step if self.fault_class else -1,
            samples=self.samples[first:stop],
            decisions=self.decisions[first:stop],
            first_step=first,
            span_steps=stop - first,
            sample_period_s=float(self._env.plant.sample_period_s),
        )

    def title(self) -> list[str]:
        """The header lines: what, whose decisions, the truth."""
        where = [
            f"episode {self.index}" if self.index is not None else "",
            f"seed {self.seed}" if self.seed is not None else "seed withheld",
            f"scenario {self.scenario}",
        ]
        truth = (
            f"truth: class {self.fault_class} {self.class_names[self.fault_class]} from "
            f"step {self.onset_step}"
            + (f", magnitude {self.magnitude:g}" if self.magnitude else "")
            if self.fault_class
            else "truth: fault-free"
        )
        counts = np.bincount(
            decision_outcomes(np.asarray(self.decisions), self.view().truth),
            minlength=FALSE_ALARM + 1,
        )
        decided = ", ".join(
            f"{counts[code]} {label}"
            for code, label in (
                (RIGHT, "right class"),
                (WRONG_CLASS, "wrong class"),
                (FALSE_ALARM, "false alarm"),
                (MISSED, "missed"),
            )
        )
        return [
            f"{self.env_id}   " + "   ".join(w for w in where if w),
            f"decisions of {self.detector or 'a detector'}   {truth}",
            f"steps: {decided}   (scored zone {self.zone.t_on}..{self.zone.t_hor}, "
            f"detection window W = {self.window_steps} steps)",
        ]

    @property
    def window_steps(self) -> int:
        """This episode's detection window (its class's; the base window if fault-free)."""
        return window_of(self.detection_window_steps, self.fault_class)


def metric_rows(episode: Episode) -> list[tuple[str, str, str, str]]:
    """``(group, record key, value, description)`` of every metric of the episode: patan2007's
    indices first, then the score's terms (one row per record key, registry order)."""
    seen, rows = set(), []
    for metric in METRICS:
        key = metric.record_key
        if key in seen:
            continue
        seen.add(key)
        value = episode.values.get(key, float("nan"))
        text = (
            "-"
            if np.isnan(value)
            else (f"{value:.0f}" if key in ("t_dt", "first_alarm") else f"{value:.3f}")
        )
        group = "patan2007 (5.4) indices" if key in INDEX_KEYS else "score terms"
        rows.append((group, key, text, metric.description))
    return sorted(rows, key=lambda row: row[0] != "patan2007 (5.4) indices")


# -- PNG ------------------------------------------------------------------------------------------
def episode_image(episode: Episode, width: int = 1400, height: int = 860) -> np.ndarray:
    """The episode as an RGB image ``uint8 (height, width, 3)``: the whole episode on the left,
    its indices on the right."""
    require_pillow()
    image = np.full((height, width, 3), 250, dtype=np.uint8)
    side = 330
    draw_episode(image, (0, 0, width - side, height), episode.view(), header=episode.title())
    x, y = width - side + 10, 70
    group = None
    for row_group, key, value, _ in metric_rows(episode):
        if row_group != group:
            group = row_group
            y += 8
            draw_text(image, (x, y), group, 13)
            y += 20
        draw_text(image, (x + 4, y), key, 11, (60, 60, 60))
        draw_text(image, (width - 16, y), value, 11, anchor="ra")
        y += 16
    return image


def episode_png(episode: Episode, path: str | Path) -> Path:
    """Write :func:`episode_image` as a PNG; returns the path."""
    from PIL import Image

    path = Path(path)
    Image.fromarray(episode_image(episode)).save(path, optimize=True)
    return path


# -- HTML -----------------------------------------------------------------------------------------
def _hex(rgb: Sequence[int]) -> str:
    return "#" + "".join(f"{c:02x}" for c in rgb)


def _json_for_script(payload: Any) -> str:
    """JSON safe inside ``<script>`` (no ``</`` can end it)."""
    return json.dumps(payload, allow_nan=False, separators=(",", ":")).replace("</", "<\\/")


def episode_payload(episode: Episode) -> dict[str, Any]:
    """What the interactive page draws (the arrays and their meaning), JSON-serialisable."""
    view = episode.view()
    truth = view.truth
    samples = np.asarray(episode.samples, dtype=np.float64)
    return {
        "title": episode.title(),
        "steps": len(samples),
        "signals": [
            {
                "name": s.name,
                "unit": s.unit,
                "onOff": s.on_off,
                "values": [None if not np.isfinite(v) else float(v) for v in samples[:, i]],
            }
            for i, s in enumerate(view.signals)
        ],
        "truth": truth.tolist(),
        "decisions": np.asarray(episode.decisions).astype(int).tolist(),
        "outcomes": decision_outcomes(np.asarray(episode.decisions), truth).astype(int).tolist(),
        "onset": view.onset_step,
        "zone": [episode.zone.t_on, episode.zone.t_hor],
        "window": episode.window_steps,
        "classNames": list(view.class_names),
        "outcomeColours": {str(k): _hex(v) for k, v in OUTCOME_COLOURS.items()},
        "outcomeLabels": {str(k): v for k, v in OUTCOME_LABELS.items()},
        "truthColours": [_hex(c) for c in TRUTH_COLOURS],
    }


_PAGE_SCRIPT = r"""
const data = JSON.parse(document.getElementById('episode-data').textContent);
const canvas = document.getElementById('plot'), ctx = canvas.getContext('2d');
const readout = document.getElementById('readout');
let view = [0, data.steps], cursor = null, dragFrom = null;
const LABEL = 150, RIGHT = 12, LANE = 12, GAP = 8;

function layout(width) {
  const lines = data.signals.filter(s => !s.onOff), lanes = data.signals.filter(s => s.onOff);
  const panel = Math.max(60, Math.min(150, Math.floor(640 / Math.max(lines.length, 1))));
  let y = 6; const items = [];
  for (const s of lines) { items.push({kind: 'line', s, y, h: panel}); y += panel + GAP; }
  for (const s of lanes) { items.push({kind: 'onoff', s, y, h: LANE}); y += LANE + 2; }
  y += GAP;
  items.push({kind: 'truth', y, h: LANE + 4}); y += LANE + 6;
  items.push({kind: 'decision', y, h: LANE + 4}); y += LANE + 6;
  return {items, height: y + 24, x0: LABEL, x1: width - RIGHT};
}

// Round step numbers in [first, last]: multiples of 1, 2 or 5 times a power of ten, at most
// `most` of them (fdi_gym.rendering._ticks, the PNG's axis), not quarters of the span.
function ticks(first, last, most) {
  const base = Math.pow(10, Math.floor(Math.log10(Math.max(last - first, 1))));
  for (const step of [base / 10, base / 5, base / 2, base, 2 * base, 5 * base, 10 * base]) {
    if (step < 1 || step !== Math.round(step)) continue;
    const out = [];
    for (let s = Math.ceil(first / step) * step; s <= last; s += step) out.push(s);
    if (out.length <= most) return out;
  }
  return [first, last];
}

function stepAt(px, L) {
  const span = view[1] - view[0];
  return Math.min(view[1] - 1, Math.max(view[0],
    view[0] + Math.floor((px - L.x0) / (L.x1 - L.x0) * span)));
}

function draw() {
  const width = canvas.parentElement.clientWidth, L = layout(width);
  const ratio = window.devicePixelRatio || 1;
  canvas.width = width * ratio; canvas.height = L.height * ratio;
  canvas.style.width = width + 'px'; canvas.style.height = L.height + 'px';
  ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
  ctx.fillStyle = '#fafafa'; ctx.fillRect(0, 0, width, L.height);
  ctx.font = '11px sans-serif'; ctx.textBaseline = 'top';
  const [a, b] = view, span = b - a, w = L.x1 - L.x0;
  const columns = Math.max(1, Math.floor(w));
  const colStart = c => a + Math.floor(c * span / columns);
  const colEnd = c => Math.max(colStart(c) + 1, a + Math.floor((c + 1) * span / columns));
  const xOf = s => L.x0 + (s - a + 0.5) * w / span;
  for (const it of L.items) {
    ctx.fillStyle = '#222';
    if (it.kind === 'line') {
      const v = it.s.values.slice(a, b).filter(x => x !== null);
      let lo = Math.min(...v), hi = Math.max(...v);
      const pad = (hi - lo) * 0.1 || Math.max(Math.abs(hi) * 0.01, 1e-3); lo -= pad; hi += pad;
      ctx.fillStyle = '#fff'; ctx.fillRect(L.x0, it.y, w, it.h);
      ctx.strokeStyle = '#aaa'; ctx.strokeRect(L.x0, it.y, w, it.h);
      ctx.strokeStyle = '#005aa0'; ctx.beginPath();
      const yOf = x => it.y + it.h - (x - lo) / (hi - lo) * it.h;
      if (span <= columns) {
        for (let s = a; s < b; s++) { const x = it.s.values[s]; if (x === null) continue;
          if (s === a) ctx.moveTo(xOf(s), yOf(x)); else ctx.lineTo(xOf(s), yOf(x)); }
      } else {  // min-max envelope per pixel column
        for (let c = 0; c < columns; c++) {
          let mn = Infinity, mx = -Infinity;
          for (let s = colStart(c); s < colEnd(c); s++) { const x = it.s.values[s];
            if (x !== null) { mn = Math.min(mn, x); mx = Math.max(mx, x); } }
          if (mn === Infinity) continue;
          ctx.moveTo(L.x0 + c + 0.5, yOf(mx)); ctx.lineTo(L.x0 + c + 0.5, yOf(mn) + 0.5);
        }
      }
      ctx.stroke();
      ctx.fillStyle = '#222'; ctx.fillText(it.s.name, 8, it.y + 1);
      ctx.fillStyle = '#666'; ctx.fillText('[' + it.s.unit + ']', 8, it.y + 15);
      ctx.fillText(hi.toPrecision(4), L.x0 + 3, it.y + 2);
      ctx.fillText(lo.toPrecision(4), L.x0 + 3, it.y + it.h - 13);
    } else {
      for (let c = 0; c < columns; c++) {
        const s0 = colStart(c), s1 = colEnd(c);
        let colour;
        if (it.kind === 'onoff') {
          let on = 0; for (let s = s0; s < s1; s++) on += it.s.values[s] > 0.5;
          const g = Math.round(235 - on / (s1 - s0) * 175); colour = `rgb(${g},${g},${g})`;
        } else if (it.kind === 'truth') {
          let f = 0; for (let s = s0; s < s1; s++) f = Math.max(f, data.truth[s] ? 1 : 0);
          colour = data.truthColours[f];
        } else {
          let worst = -1; for (let s = s0; s < s1; s++) worst = Math.max(worst, data.outcomes[s]);
          colour = data.outcomeColours[String(worst)];
        }
        ctx.fillStyle = colour; ctx.fillRect(L.x0 + c, it.y, 1.02, it.h);
      }
      ctx.fillStyle = '#222'; ctx.textAlign = 'right';
      ctx.fillText(it.kind === 'onoff' ? it.s.name : it.kind, L.x0 - 4, it.y + 1);
      ctx.textAlign = 'left';
    }
  }
  const bottom = L.items[L.items.length - 1].y + LANE + 4;
  if (data.onset >= a && data.onset < b) {
    ctx.fillStyle = '#333'; ctx.fillRect(xOf(data.onset) - 1, 4, 2, bottom - 4);
    ctx.fillText('onset', xOf(data.onset) + 3, 6);
  }
  ctx.fillStyle = '#666'; ctx.textAlign = 'center';
  for (const s of ticks(a, b - 1, Math.max(2, Math.min(8, Math.floor(w / 90))))) {
    ctx.fillRect(xOf(s) - 0.5, bottom + 1, 1, 4);
    ctx.fillText(String(s), Math.min(Math.max(xOf(s), L.x0 + 14), L.x1 - 14), bottom + 6); }
  ctx.textAlign = 'left';
  if (dragFrom !== null && cursor !== null) {
    const x0 = xOf(Math.min(dragFrom, cursor)), x1 = xOf(Math.max(dragFrom, cursor));
    ctx.fillStyle = 'rgba(0,114,178,0.15)'; ctx.fillRect(x0, 0, x1 - x0, bottom);
  } else if (cursor !== null) {
    ctx.fillStyle = 'rgba(0,0,0,0.6)'; ctx.fillRect(xOf(cursor) - 0.5, 0, 1, bottom);
  }
  canvas.layout = L;
}

function showReadout(step) {
  const name = c => c + ' ' + (data.classNames[c] || '');
  const rows = data.signals.map(s => `${s.name}: ${s.values[step] === null ? '-' :
    Number(s.values[step].toPrecision(5))} ${s.unit}`);
  readout.textContent = `step ${step}   truth: ${name(data.truth[step])}   decision: ` +
    `${name(data.decisions[step])} (${data.outcomeLabels[String(data.outcomes[step])]})   ` +
    rows.join('   ');
}

canvas.addEventListener('mousemove', e => {
  const L = canvas.layout, r = canvas.getBoundingClientRect();
  cursor = stepAt(e.clientX - r.left, L); showReadout(cursor); draw();
});
canvas.addEventListener('mouseleave', () => { cursor = null; dragFrom = null; draw(); });
canvas.addEventListener('mousedown', () => { dragFrom = cursor; });
canvas.addEventListener('mouseup', () => {
  if (dragFrom !== null && cursor !== null && Math.abs(cursor - dragFrom) >= 2)
    view = [Math.min(dragFrom, cursor), Math.max(dragFrom, cursor) + 1];
  dragFrom = null; draw();
});
canvas.addEventListener('dblclick', () => { view = [0, data.steps]; draw(); });
document.getElementById('whole').onclick = () => { view = [0, data.steps]; draw(); };
const onsetButton = document.getElementById('around-onset');
if (data.onset < 0) onsetButton.disabled = true;
onsetButton.onclick = () => {
  view = [Math.max(0, data.onset - data.window),
          Math.min(data.steps, data.onset + 3 * data.window)];
  draw();
};
window.addEventListener('resize', draw);
draw();
"""

_PAGE_STYLE = """
body{font-family:system-ui,sans-serif;margin:0 auto;padding:1em;max-width:1500px;color:#222}
h1{font-size:1.3em;margin:.2em 0} p.title{margin:.1em 0;color:#333}
#plot-box{width:100%;overflow:hidden} canvas{display:block;cursor:crosshair}
#readout{font-family:monospace;font-size:12px;min-height:3em;white-space:pre-wrap;
 background:#f3f3f8;padding:.3em .5em;margin:.4em 0}
.legend span{display:inline-block;padding:1px 8px;margin:2px 4px 2px 0;font-size:.85em;
 border:1px solid #aaa}
table{border-collapse:collapse;margin-top:1em} td,th{border:1px solid #ccc;padding:2px 6px}
td.value{text-align:right;font-variant-numeric:tabular-nums} td.what{color:#555;font-size:.9em}
"""


def episode_html(episode: Episode, path: str | Path) -> Path:
    """Write the episode as one self-contained interactive page (a canvas drawn by an inline
    script from the embedded arrays; nothing fetched): hover for the values at a step, drag
    to zoom, double-click or "whole episode" to reset. Returns the path."""
    payload = episode_payload(episode)
    legend = "".join(
        f"<span style='background:{_hex(OUTCOME_COLOURS[code])};color:"
        f"{'#fff' if code in (FALSE_ALARM, RIGHT) else '#111'}'>{html.escape(label)}</span>"
        for code, label in OUTCOME_LABELS.items()
        if code != QUIET
    ) + (f"<span style='background:{_hex(TRUTH_COLOURS[1])};color:#fff'>truth: fault</span>")
    rows = "".join(
        f"<tr><td>{html.escape(group)}</td><td><code>{html.escape(key)}</code></td>"
        f"<td class='value'>{html.escape(value)}</td><td class='what'>{html.escape(what)}</td>"
        "</tr>"
        for group, key, value, what in metric_rows(episode)
    )
    title = payload["title"]
    page = (
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><meta name='viewport' "
        "content='width=device-width,initial-scale=1'><title>"
        f"{html.escape(title[0])}</title><style>{_PAGE_STYLE}</style></head><body>"
        f"<h1>{html.escape(title[0])}</h1>"
        + "".join(f"<p class='title'>{html.escape(line)}</p>" for line in title[1:])
        + "<p><button id='whole'>whole episode</button> <button id='around-onset'>around the "
        "onset</button> <small>hover: values at a step; drag: zoom; double-click: reset"
        "</small></p><div id='plot-box'><canvas id='plot'></canvas></div>"
        f"<div id='readout'></div><p class='legend'>{legend}</p>"
        "<table><thead><tr><th>group</th><th>index</th><th>value</th><th>what</th></tr>"
        f"</thead><tbody>{rows}</tbody></table>"
        f"<p><small>fdi-gym {html.escape(fdi_gym.__version__)}: fdi_gym.viz.episode</small>"
        f"</p><script type='application/json' id='episode-data'>"
        f"{_json_for_script(payload)}</script><script>{_PAGE_SCRIPT}</script></body></html>"
    )
    path = Path(path)
    path.write_text(page, encoding="utf-8")
    return path
