"""The HTML board's scatter (detection time against false alarms) keeps every row's label
inside the plot and apart from the others (issue 20, point 9): measured in Chromium by the
labels' own bounding boxes, and the placement rule without a browser."""

from __future__ import annotations

import re

import browser
import numpy as np
import pytest
from test_board import _plan, decisions, fake_run

from fdi_gym.benchmark.splits import SECRET_ENV, SECRET_FILE_ENV
from leaderboard.board import render_html
from leaderboard.board.svg import label_width, place_labels

#: Rows crowding one corner (the same quality and no false alarms: one point for four rows),
#: two more near it, and one long name at the far right of the x axis.
ROWS = {
    "alpha": (0.9, 0),
    "bravo": (0.9, 0),
    "charlie": (0.9, 0),
    "delta": (0.9, 0),
    "echo": (0.8, 2),
    "foxtrot": (0.85, 1),
    "a-rather-long-detector-name-at-the-right-edge": (0.5, 1500),
}
BOX = (64, 14, 696, 294)  # the scatter's plot area (left, top, right, bottom)


def _boxes(labels, widths):
    return [
        ((x - w if anchor == "end" else x), y - 12.5, (x if anchor == "end" else x + w), y + 3.5)
        for (x, y, anchor), w in zip(labels, widths, strict=True)
    ]


def test_labels_stay_in_the_plot_and_apart() -> None:
    names = list(ROWS)
    widths = [label_width(n) for n in names]
    points = [(100.0, 280.0, w) for w in widths[:4]] + [
        (104.0, 276.0, widths[4]),
        (102.0, 283.0, widths[5]),
        (690.0, 200.0, widths[6]),
    ]
    boxes = _boxes(place_labels(points, BOX), widths)
    for i, a in enumerate(boxes):
        assert BOX[1] <= a[1] and a[3] <= BOX[3] + 3 and a[0] >= 0 and a[2] <= 720 - 2, a
        for b in boxes[i + 1 :]:
            assert not (a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]), (a, b)
    assert place_labels(points, BOX)[6][2] == "end"  # at the right edge: left of its point


@pytest.fixture(scope="module")
def board_file(tmp_path_factory):
    browser.require()
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv(SECRET_ENV, "browser-test-secret")
        patch.delenv(SECRET_FILE_ENV, raising=False)
        test, env = _plan("test")
        runs = []
        for seed, (name, (quality, false_alarms)) in enumerate(ROWS.items()):
            actions = decisions(test, quality, 0, seed=seed)
            fault_free = np.array([e.scenario.fault_class == 0 for e in test.episodes])
            # false_alarms alarms raised (off-to-on) in each fault-free episode: the x axis.
            actions[fault_free, 200 : 200 + 2 * false_alarms : 2] = 1
            runs.append(fake_run(name, test, env, actions))
        for run_id, run in enumerate(runs, 1):
            run["id"] = run_id
        path = tmp_path_factory.mktemp("board") / "board.html"
        path.write_text(render_html(runs), encoding="utf-8")
    return path


def test_in_chromium_no_label_overlaps_another_or_leaves_the_plot(board_file) -> None:
    assert len(re.findall("class='point-label'", board_file.read_text())) >= len(ROWS)
    with browser.chromium(1400) as context:
        page = context.new_page()
        page.goto(board_file.as_uri())
        figures = page.evaluate("""() => [...document.querySelectorAll('svg')]
            .filter(svg => svg.querySelector('.point-label'))
            .map(svg => ({width: svg.viewBox.baseVal.width,
                          boxes: [...svg.querySelectorAll('.point-label')].map(t => {
                              const b = t.getBBox();
                              return [t.textContent, b.x, b.y, b.x + b.width, b.y + b.height];
                          })}))""")
    assert figures
    right = max(x1 for figure in figures for _, _, _, x1, _ in figure["boxes"])
    assert right > 0.8 * figures[0]["width"]  # the long name sits at the right edge
    for figure in figures:
        boxes = figure["boxes"]
        assert len(boxes) == len(ROWS)
        for i, (name, x0, y0, x1, y1) in enumerate(boxes):
            assert x0 >= 0 and x1 <= figure["width"], (name, x0, x1, figure["width"])
            for other, u0, v0, u1, v1 in boxes[i + 1 :]:
                overlap = min(x1, u1) - max(x0, u0) > 0.5 and min(y1, v1) - max(y0, v0) > 0.5
                assert not overlap, (name, other)
