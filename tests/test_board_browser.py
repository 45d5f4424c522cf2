"""The HTML board in a real browser (headless system Chromium through Playwright, see
tests/browser.py): sorting reorders the rows, a row's per-class view opens and closes, no
console error, no horizontal overflow of the page at 1400 px and at phone width (tables scroll
in their own container). Skipped locally without Chromium or Playwright; fails in CI."""

from __future__ import annotations

import browser
import pytest
from test_board import _plan, decisions, fake_run

from fdi_gym.benchmark.splits import SECRET_ENV, SECRET_FILE_ENV
from leaderboard.board import render_html

PHONE, DESKTOP = 390, 1400
ANCHOR = "twotanks-fault-v1-ranked"
#: Detector -> (share of faulty episodes detected right from the onset, false-alarm steps in
#: every fault-free episode). Names include markup, which must show as text.
DETECTORS = {
    "strong": (0.9, 0),
    "middle": (0.5, 20),
    "weak": (0.2, 0),
    "<b>bold</b>-name": (0.35, 400),
}


@pytest.fixture(scope="module")
def board_file(tmp_path_factory):
    browser.require()
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv(SECRET_ENV, "browser-test-secret")
        patch.delenv(SECRET_FILE_ENV, raising=False)
        test, env = _plan("test")
        dev, _ = _plan("dev")
        runs = []
        for seed, (name, (quality, false_alarms)) in enumerate(DETECTORS.items()):
            for plan in (test, dev):
                runs.append(
                    fake_run(name, plan, env, decisions(plan, quality, false_alarms, seed=seed))
                )
        for run_id, run in enumerate(runs, 1):
            run["id"] = run_id
        path = tmp_path_factory.mktemp("board") / "board.html"
        path.write_text(render_html(runs), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def chromium_context(board_file):
    """One Chromium for the module (a launch costs about a second)."""
    with browser.chromium(DESKTOP) as context:
        yield context


@pytest.fixture
def page_at(board_file, chromium_context):
    """Open the board in a new page of a given width; console errors and page errors are
    collected in ``page.errors``."""
    pages = []

    def open_at(width):
        page = chromium_context.new_page()
        pages.append(page)
        page.set_viewport_size({"width": width, "height": 900})
        page.errors = []
        page.on("console", lambda m: page.errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: page.errors.append(str(e)))
        page.goto(board_file.as_uri())
        return page

    yield open_at
    for page in pages:
        page.close()


def _names(page):
    return page.locator(f"#scores-{ANCHOR} tbody tr td:nth-child(2)").all_inner_texts()


def _page_overflow(page) -> int:
    return page.evaluate("document.documentElement.scrollWidth - window.innerWidth")


def test_sorting_reorders_the_rows(page_at):
    page = page_at(DESKTOP)
    ranked = _names(page)
    assert ranked[0] == "strong" and sorted(ranked) == sorted(DETECTORS)
    header = page.locator(f"#scores-{ANCHOR} thead th")
    header.nth(1).click()  # detector: alphabetical
    assert _names(page) == sorted(ranked, key=str.lower)
    header.nth(1).click()
    assert _names(page) == sorted(ranked, key=str.lower, reverse=True)
    header.nth(2).click()  # the isolation score, ascending: the ranking reversed
    assert _names(page) == ranked[::-1]
    assert page.locator(f"#scores-{ANCHOR} thead th").nth(2).get_attribute("data-order") == "asc"
    assert page.errors == []


def test_the_per_class_view_opens_and_closes(page_at):
    page = page_at(DESKTOP)
    view = page.locator(f"#pc-{ANCHOR}-0")
    assert not view.is_visible()
    page.locator(f"#scores-{ANCHOR} a.per-class-link").first.click()
    assert view.is_visible()
    assert "strong: per fault class" in view.locator("h3").inner_text()
    rows = view.locator("table.worst tbody tr")
    n_classes = page.locator(f"#per-class-{ANCHOR} thead th").count() - 1
    assert rows.count() == n_classes  # the worst episode of every class, fault-free included
    assert view.locator("svg").count() == 1
    box = view.locator(".panel").bounding_box()
    assert box["x"] >= 0 and box["x"] + box["width"] <= DESKTOP
    view.locator("a.close").click()
    assert not view.is_visible()
    # The heatmap's names link to the same views.
    page.locator(f"#per-class-{ANCHOR} a.per-class-link").nth(3).click()
    assert page.locator(f"#pc-{ANCHOR}-3").is_visible()
    assert page.errors == []


def test_markup_in_a_name_shows_as_text(page_at):
    page = page_at(DESKTOP)
    assert "<b>bold</b>-name" in _names(page)
    assert page.locator(f"#scores-{ANCHOR} b").count() == 0
    assert page.errors == []


@pytest.mark.parametrize("width", [DESKTOP, PHONE])
def test_it_lays_out_without_horizontal_overflow(page_at, width, tmp_path):
    page = page_at(width)
    assert _page_overflow(page) <= 0, "the page body scrolls sideways"
    # Wide tables scroll inside their own container instead.
    container = page.locator(f"#scores-{ANCHOR}").locator("xpath=..")
    assert "scroll" in container.get_attribute("class")
    if width == PHONE:
        assert page.evaluate(f"document.querySelector('#scores-{ANCHOR}').scrollWidth") > width
    figure = page.locator(f"#{ANCHOR} figure svg").first.bounding_box()
    assert figure["x"] >= 0 and figure["x"] + figure["width"] <= width
    page.locator(f"#scores-{ANCHOR} a.per-class-link").first.click()
    panel = page.locator(f"#pc-{ANCHOR}-0 .panel").bounding_box()
    assert panel["x"] >= 0 and panel["x"] + panel["width"] <= width
    assert _page_overflow(page) <= 0
    shot = tmp_path / f"board-{width}.png"
    page.screenshot(path=str(shot), full_page=True)
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert page.errors == []


def test_the_plots_mark_every_row(page_at):
    page = page_at(DESKTOP)
    interval_plot = page.locator(f"#{ANCHOR} figure svg").nth(0)
    assert interval_plot.locator("circle").count() + interval_plot.locator("path").count() == len(
        DETECTORS
    )
    tradeoff = page.locator(f"#{ANCHOR} figure svg").nth(1)
    labels = tradeoff.locator("text").all_text_contents()
    assert all(name in labels for name in DETECTORS), labels
    # Error bars: one horizontal and one vertical line per point at most, some present.
    assert tradeoff.locator("line").count() > 2
    heat = page.locator(f"#per-class-{ANCHOR} td.heat")
    colours = {
        heat.nth(i).evaluate("e => getComputedStyle(e).backgroundColor")
        for i in range(heat.count())
    }
    assert len(colours) > 3  # a heatmap, not a plain table
