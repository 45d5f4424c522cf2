"""fdi_gym.viz: the viewer's drawings from arrays -- the worst-episode rule, re-simulated
observations, the PNGs, and a self-contained interactive page (driven in Chromium where it
is available, see tests/browser.py)."""

from __future__ import annotations

import json
import re

import browser
import gymnasium as gym
import numpy as np
import pytest

from fdi_gym.viz import Episode, episode_html, episode_png, per_class_png, simulate
from fdi_gym.viz.episode import metric_rows
from fdi_gym.viz.per_class import worst_episodes

ENV = "TwoTanks-Fault-v1"


def _episode(name="level1_bias_3sigma_t1000", seed=3, index=0) -> Episode:
    env = gym.make(ENV).unwrapped
    scenario = env.catalogue.scenario(name)
    decisions = np.zeros(env.episode_steps, dtype=np.int64)
    if scenario.fault_class:
        decisions[scenario.onset_step + 150 :] = scenario.fault_class
    decisions[400:420] = 2  # a false alarm
    return Episode(
        ENV,
        scenario.name,
        scenario.fault_class,
        scenario.onset_step,
        scenario.magnitude,
        simulate(ENV, scenario, seed),
        decisions,
        env.benchmark_zone,
        env.detection_window_steps,
        seed=seed,
        index=index,
        detector="hand-made",
    )


def test_the_worst_episode_of_a_class_is_its_lowest_term_first_index_on_ties():
    records = [
        {"index": 0, "fault_class": 1, "isolation_term": 0.5},
        {"index": 1, "fault_class": 1, "isolation_term": -0.2},
        {"index": 2, "fault_class": 1, "isolation_term": -0.2},
        {"index": 3, "fault_class": 0, "isolation_term": None},
        {"index": 4, "fault_class": 0, "isolation_term": -0.01},
        {"index": 5, "fault_class": 2, "isolation_term": None},
    ]
    worst = worst_episodes(records)
    assert list(worst) == [0, 1] and worst[1]["index"] == 1 and worst[0]["index"] == 4


def test_re_simulated_observations_are_what_any_detector_saw():
    """Decisions never reach the plant: the episode under random decisions has the bytes of
    simulate()'s."""
    env = gym.make(ENV).unwrapped
    scenario = env.catalogue.scenario("V1_stuck_at_1_t500")
    observation, _ = env.reset(seed=9, options={"scenario": scenario})
    seen = [observation]
    rng = np.random.default_rng(0)
    for _ in range(env.episode_steps - 1):
        seen.append(env.step(int(rng.integers(env.action_space.n)))[0])
    assert np.array(seen).tobytes() == simulate(ENV, scenario, 9).tobytes()


def test_the_episode_png_shows_the_episode_and_its_indices(tmp_path):
    from PIL import Image

    episode = _episode()
    path = episode_png(episode, tmp_path / "episode.png")
    image = np.asarray(Image.open(path))
    assert image.shape == (860, 1400, 3)
    rows = {key: value for _, key, value, _ in metric_rows(episode)}
    assert rows["t_dt"] == "150" and rows["first_alarm"] == "150"
    assert float(rows["r_fd"]) == pytest.approx(20 / (1000 - 100), abs=5e-4)


def test_the_per_class_png_has_a_panel_per_episode(tmp_path):
    from PIL import Image

    episodes = [
        _episode("nominal", 1, 0),
        _episode("level2_frozen_t1000", 2, 1),
        _episode("V1_stuck_at_1_t500", 4, 2),
    ]
    path = per_class_png(episodes, ["title"], tmp_path / "per-class.png")
    height, width, _ = np.asarray(Image.open(path)).shape
    assert width == 1400 and height > 2 * 360


def test_the_interactive_page_is_self_contained_and_carries_the_arrays(tmp_path):
    episode = _episode()
    page = episode_html(episode, tmp_path / "episode.html").read_text(encoding="utf-8")
    assert not re.search(r"(src|href)\s*=\s*['\"]?(https?:)?//", page)  # nothing fetched
    data = json.loads(re.search(r"id='episode-data'>(.*?)</script>", page, re.S).group(1))
    assert data["decisions"] == episode.decisions.tolist()
    for i, signal in enumerate(data["signals"]):
        assert (
            np.array(signal["values"], np.float32).tobytes()
            == np.ascontiguousarray(episode.samples[:, i]).tobytes()
        )
    assert data["onset"] == 1000 and data["truth"][999:1001] == [0, 1]


def test_the_interactive_page_draws_and_responds_in_chromium(tmp_path):
    browser.require()
    path = episode_html(_episode(), tmp_path / "episode.html")
    with browser.chromium(1200) as context:
        page = context.new_page()
        errors = []
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(path.as_uri())
        canvas = page.locator("#plot")
        box = canvas.bounding_box()
        assert box["width"] > 1000 and box["height"] > 300
        lit = page.evaluate("""() => { const c = document.getElementById('plot');
            const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
            let dark = 0; for (let i = 0; i < d.length; i += 4) dark += d[i] < 100;
            return dark; }""")
        assert lit > 1000  # lines and lanes drawn, not a blank canvas
        page.mouse.move(box["x"] + box["width"] / 2, box["y"] + 40)
        assert re.match(r"step \d+ +truth: 1 level1_bias", page.locator("#readout").inner_text())
        page.locator("#around-onset").click()
        page.mouse.move(box["x"] + 150.2, box["y"] + 40)
        assert page.locator("#readout").inner_text().startswith("step 500 ")  # onset - W
        page.mouse.dblclick(box["x"] + 300, box["y"] + 40)
        page.mouse.move(box["x"] + 150.2, box["y"] + 40)
        assert page.locator("#readout").inner_text().startswith("step 0 ")
        assert errors == []
