"""The per-class picture of a run: the worst-scored episode of each class, one panel each."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fdi_gym.metrics import RANKING_METRIC
from fdi_gym.rendering import (
    OUTCOME_COLOURS,
    OUTCOME_LABELS,
    draw_episode,
    draw_text,
    require_pillow,
    text_width,
)
from fdi_gym.viz.episode import Episode


def worst_episodes(records: Sequence[Mapping[str, Any]]) -> dict[int, Mapping[str, Any]]:
    """The worst-scored episode of each class among a run's episode records: the lowest term
    of the ranking score (the record's ``RANKING_METRIC.record_key``, ``isolation_term``), the
    lowest episode index among ties; by class id. The one statement of "worst" for the board's
    per-class views and the viewer."""
    key = RANKING_METRIC.record_key
    worst: dict[int, Mapping[str, Any]] = {}
    for record in records:
        term = record.get(key)
        if term is None:
            continue
        fault_class = int(record["fault_class"])
        best = worst.get(fault_class)
        if best is None or (term, record["index"]) < (best[key], best["index"]):
            worst[fault_class] = record
    return dict(sorted(worst.items()))


def per_class_image(
    episodes: Sequence[Episode],
    title: Sequence[str],
    columns: int = 2,
    panel_width: int = 700,
    panel_height: int = 360,
) -> np.ndarray:
    """The per-class picture: one panel per episode (the worst of each class, in the order
    given), ``columns`` per row, under ``title`` and over one legend; ``uint8 (h, w, 3)``."""
    require_pillow()
    rows = -(-len(episodes) // columns)
    top, legend = 22 * len(title) + 10, 26
    width = panel_width * columns
    image = np.full((top + rows * panel_height + legend, width, 3), 250, dtype=np.uint8)
    for i, line in enumerate(title):
        draw_text(image, (10, 8 + 22 * i), line, 15 if i == 0 else 13)
    for i, episode in enumerate(episodes):
        left = (i % columns) * panel_width
        upper = top + (i // columns) * panel_height
        names = episode.class_names
        term = episode.values.get(RANKING_METRIC.record_key, float("nan"))
        seed = "seed withheld" if episode.seed is None else f"seed {episode.seed}"
        onset = f"onset {episode.onset_step}" if episode.fault_class else "fault-free"
        header = [
            f"class {episode.fault_class} {names[episode.fault_class]}: worst episode "
            f"{episode.index} (term {term:+.3f})",
            f"scenario {episode.scenario}, {seed}, {onset}",
        ]
        draw_episode(
            image,
            (left, upper, left + panel_width, upper + panel_height),
            episode.view(),
            header=header,
            legend=False,
        )
        image[upper : upper + panel_height, left + panel_width - 1] = 200  # panel divider
    # One legend for every panel.
    legend_top = top + rows * panel_height + 4
    x = 10
    for code, label in OUTCOME_LABELS.items():
        image[legend_top + 3 : legend_top + 14, x : x + 11] = OUTCOME_COLOURS[code]
        draw_text(image, (x + 15, legend_top + 2), label)
        x += 26 + text_width(label)
    return image


def per_class_png(episodes: Sequence[Episode], title: Sequence[str], path: str | Path) -> Path:
    """Write :func:`per_class_image` as a PNG; returns the path."""
    from PIL import Image

    path = Path(path)
    Image.fromarray(per_class_image(episodes, title)).save(path, optimize=True)
    return path
