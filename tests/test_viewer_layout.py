"""The viewer's layout (issue 20, point 9): the interactive page's step axis reads round
numbers (not quarters of the span: 3749 / 4999), and a frame header too long for its width
is wrapped, never clipped at the right edge."""

from __future__ import annotations

import browser
import gymnasium as gym
import numpy as np
from test_viz import _episode

from fdi_gym import rendering
from fdi_gym.viz import episode_html

LONG = (
    "scenario pump1_degradation:onset=3421:magnitude=0.3589, seed 8761234567890123456, "
    "onset 3421, and a detector spec like /home/someone/detectors/my_detector.py:factory"
)


def test_a_header_line_is_wrapped_at_its_fields_and_spaces_within_the_width() -> None:
    text = rendering._text(13)
    width = 400
    lines = rendering._wrap(text, LONG, width)
    assert len(lines) > 1 and all(text.width(line) <= width for line in lines)
    assert " ".join(lines).split() == LONG.split()  # every word kept, in order
    fields = "TwoTanks-Fault-v1   scenario nominal   step 4999 (t = 4999 s)   truth: fault-free"
    assert rendering._wrap(text, fields, 2000) == [fields]  # fits: unchanged
    assert rendering._wrap(text, fields, 300)[0] == "TwoTanks-Fault-v1   scenario nominal"
    word = "x" * 200  # one word wider than the line: cut with an ellipsis, not clipped
    (cut,) = rendering._wrap(text, word, 300)
    assert cut.endswith("...") and text.width(cut) <= 300


def test_a_long_header_leaves_the_right_margin_of_the_panel_blank() -> None:
    """Text clipped at a panel's edge draws into its last columns; wrapped text does not."""
    episode = _episode()
    view = episode.view()
    frame = np.full((360, 700, 3), 250, dtype=np.uint8)
    rendering.draw_episode(frame, (0, 0, 700, 360), view, header=["class 1 x", LONG], legend=False)
    header_rows = frame[: 3 * 18 + 4, 700 - 8 :]
    assert (header_rows == 250).all()


def test_the_pages_step_axis_reads_round_numbers(tmp_path) -> None:
    browser.require()
    steps = gym.make("TwoTanks-Fault-v1").unwrapped.episode_steps
    path = episode_html(_episode(), tmp_path / "episode.html")
    with browser.chromium(1200) as context:
        page = context.new_page()
        # Record every number the page writes on its canvas.
        page.add_init_script("""window.drawn = [];
            const original = CanvasRenderingContext2D.prototype.fillText;
            CanvasRenderingContext2D.prototype.fillText = function (text, x, y, ...rest) {
                window.drawn.push([String(text), y]);
                return original.call(this, text, x, y, ...rest); };""")

        def axis() -> list[int]:  # the texts of the lowest row: the step axis
            drawn = page.evaluate("window.drawn")
            page.evaluate("window.drawn = []")
            lowest = max(y for _, y in drawn)
            return [int(text) for text, y in drawn if y == lowest]

        page.goto(path.as_uri())
        assert axis() == list(range(0, steps, 1000))  # 0, 1000, ..., 4000; not 3749, 4999
        page.locator("#around-onset").click()  # onset 1000, W 500: steps 500..2499
        assert axis() == [500, 1000, 1500, 2000]
        assert page.evaluate("ticks(0, 4999, 8)") == [0, 1000, 2000, 3000, 4000]
        assert page.evaluate("ticks(3, 17, 8)") == [4, 6, 8, 10, 12, 14, 16]
