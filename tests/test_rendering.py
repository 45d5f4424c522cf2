"""Rendering in Gymnasium's idiom (fdi_gym.rendering, fdi_gym.envs.render): frames, what they
mark, that rendering never touches observations, RecordVideo, the human mode's display rule,
and that an env without a render mode does no rendering work."""

from __future__ import annotations

import dataclasses
import re
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest

import fdi_gym
from fdi_gym.rendering import (
    FALSE_ALARM,
    FRAME_HEIGHT,
    FRAME_WIDTH,
    MISSED,
    OUTCOME_COLOURS,
    RIGHT,
    WRONG_CLASS,
    decision_outcomes,
)

ENV_IDS = list(fdi_gym.SPECS)
STEPS = 400


def _early_fault(env):
    """A drawn faulty scenario of the env, moved to onset step 150."""
    scenario = env.unwrapped.catalogue.draw(np.random.default_rng(0), 0.0)
    return dataclasses.replace(scenario, onset_step=150)


def _run(env, actions, scenario, seed=7):
    """Observations (bytes), rewards and infos of an episode, rendering after every step if the
    env has a render mode."""
    obs, info = env.reset(seed=seed, options={"scenario": scenario})
    out = [obs.tobytes()]
    rewards, infos = [], [info]
    for action in actions:
        if env.render_mode is not None:
            env.render()
        obs, reward, _, _, info = env.step(int(action))
        out.append(obs.tobytes())
        rewards.append(reward)
        infos.append(info)
    return out, rewards, infos


def _pixels(frame: np.ndarray, rgb: tuple[int, int, int]) -> int:
    return int(np.all(frame == np.array(rgb, np.uint8), axis=-1).sum())


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_a_frame_is_an_rgb_image_that_changes_as_the_episode_runs(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=0, options={"scenario": _early_fault(env)})
    first = env.render()
    assert first.shape == (FRAME_HEIGHT, FRAME_WIDTH, 3) and first.dtype == np.uint8
    frames = [first]
    for step in range(300):
        env.step(0)
        if step in (9, 299):
            frames.append(env.render())
    assert all(f.shape == first.shape and f.dtype == np.uint8 for f in frames)
    assert not np.array_equal(frames[0], frames[1])
    assert not np.array_equal(frames[1], frames[2])
    # Deterministic: the same episode draws the same frame.
    again = gym.make(env_id, render_mode="rgb_array")
    again.reset(seed=0, options={"scenario": _early_fault(env)})
    for _ in range(300):
        again.step(0)
    assert np.array_equal(again.render(), frames[2])


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_rendering_never_changes_observations_rewards_or_infos(env_id):
    rng = np.random.default_rng(1)
    plain = gym.make(env_id)
    scenario = _early_fault(plain)
    actions = rng.integers(0, plain.action_space.n, STEPS)
    reference = _run(plain, actions, scenario)
    for mode_kwargs in (
        {"render_mode": "rgb_array"},
        {"render_mode": "rgb_array", "history": 1, "render_window_steps": 7},
    ):
        rendered = _run(gym.make(env_id, **mode_kwargs), actions, scenario)
        assert rendered[0] == reference[0]  # the observations' bytes
        assert rendered[1] == reference[1] and rendered[2] == reference[2]


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_the_vector_env_renders_each_sub_env_as_the_single_env(env_id):
    steps = 120
    envs = gym.make_vec(
        env_id,
        2,
        vectorization_mode="vector_entry_point",
        render_mode="rgb_array",
        max_episode_steps=steps,
    )
    single = gym.make(env_id, render_mode="rgb_array", max_episode_steps=steps)
    plain = gym.make_vec(
        env_id, 2, vectorization_mode="vector_entry_point", max_episode_steps=steps
    )
    obs, _ = envs.reset(seed=5)
    plain_obs, _ = plain.reset(seed=5)
    single.reset(seed=6)
    for k in range(steps + 40):  # across sub-env 1's autoreset at step `steps`
        actions = np.array([0, k % 3])
        obs, *_ = envs.step(actions)
        plain_obs, *_ = plain.step(actions)
        assert obs.tobytes() == plain_obs.tobytes()
        if k == steps:
            single.reset()
        else:
            single.step(int(actions[1]))
        if k in (10, steps - 1, steps, steps + 39):
            frames = envs.render()
            assert isinstance(frames, tuple) and len(frames) == 2
            assert np.array_equal(frames[1], single.render()), k
    with pytest.raises(ValueError, match="HumanRendering"):
        gym.make_vec(env_id, 2, vectorization_mode="vector_entry_point", render_mode="human")


def test_decisions_are_marked_right_wrong_false_and_missed():
    """Each outcome's colour appears in the frame (beyond its legend square) exactly when such
    a decision is in the window."""
    env = gym.make("TwoTanks-Fault-v1", render_mode="rgb_array", render_window_steps=400)
    scenario = _early_fault(env)
    fault = scenario.fault_class
    wrong = 1 if fault != 1 else 2
    env.reset(seed=0, options={"scenario": scenario})
    legend = {
        code: _pixels(env.render(), OUTCOME_COLOURS[code])
        for code in (RIGHT, WRONG_CLASS, FALSE_ALARM, MISSED)
    }
    plan = [
        (range(0, 100), 0),
        (range(100, 120), 1),
        (range(120, 150), 0),
        (range(150, 200), 0),
        (range(200, 250), wrong),
        (range(250, 300), fault),
    ]
    seen = {}
    for steps, action in plan:
        for _ in steps:
            env.step(action)
        seen[steps.start] = {
            code: _pixels(env.render(), OUTCOME_COLOURS[code]) > legend[code] for code in legend
        }
    assert seen[0] == {RIGHT: False, WRONG_CLASS: False, FALSE_ALARM: False, MISSED: False}
    assert seen[100][FALSE_ALARM] and not seen[100][MISSED]
    assert seen[150][MISSED] and not seen[150][RIGHT]
    assert seen[200][WRONG_CLASS] and not seen[200][RIGHT]
    assert seen[250][RIGHT]


def test_decision_outcomes_follow_the_reward_rule():
    truth = np.array([0, 0, 3, 3, 3])
    decisions = np.array([0, 2, 3, 1, 0])
    assert decision_outcomes(decisions, truth).tolist() == [
        0,
        FALSE_ALARM,
        RIGHT,
        WRONG_CLASS,
        MISSED,
    ]


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_check_env_passes_in_rgb_array_mode(env_id, monkeypatch):
    from gymnasium.utils.env_checker import check_env

    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")  # check_env also makes the "human" env
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(gym.make(env_id, render_mode="rgb_array").unwrapped, skip_render_check=False)


def test_record_video_writes_a_playable_video(tmp_path):
    imageio = pytest.importorskip("imageio")
    pytest.importorskip("moviepy")
    steps = 60
    env = gym.wrappers.RecordVideo(
        gym.make("DCMotor-Fault-v1", render_mode="rgb_array", max_episode_steps=steps),
        str(tmp_path / "videos"),
        name_prefix="dc",
        disable_logger=True,
    )
    env.reset(seed=0)
    truncated = False
    while not truncated:
        _, _, _, truncated, _ = env.step(0)
    env.close()
    (video,) = (tmp_path / "videos").glob("dc-episode-0.mp4")
    reader = imageio.get_reader(video)  # ffmpeg, as a video player decodes it
    frames = [frame for frame in reader.iter_data()]
    assert reader.get_meta_data()["fps"] == env.metadata["render_fps"]
    assert len(frames) == steps + 1  # the reset frame and one per step
    assert frames[0].shape == (FRAME_HEIGHT, FRAME_WIDTH, 3)
    assert not np.array_equal(frames[0], frames[-1])


def _headless(monkeypatch):
    for name in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setattr(sys, "platform", "linux")


HEADLESS_WARNING = (
    r'render_mode="human" shows no window: there is no display here \(none of '
    r"DISPLAY, WAYLAND_DISPLAY, SDL_VIDEODRIVER is set\)\. Run under a display "
    r"\(DISPLAY or WAYLAND_DISPLAY, e\.g\. xvfb-run\), set SDL_VIDEODRIVER"
)


def test_human_mode_without_a_display_is_made_and_warns_once_when_it_must_draw(monkeypatch):
    _headless(monkeypatch)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gym.make("TwoTanks-Fault-v1", render_mode="human", max_episode_steps=5)
    with pytest.warns(UserWarning, match=HEADLESS_WARNING) as caught:
        env.reset(seed=0)
        for _ in range(5):
            env.step(0)
    assert len(caught) == 1  # once, not per step
    window = env.unwrapped._renderer.window
    assert window.screen is None  # no window opened, no frame drawn
    assert env.render() is None
    env.close()


def _registered_fdi_gym_ids() -> list[str]:
    import fdi_gym  # noqa: F401

    return sorted(
        env_id
        for env_id, spec in gym.registry.items()
        if isinstance(spec.entry_point, str) and spec.entry_point.startswith("fdi_gym")
    )


@pytest.mark.parametrize("env_id", _registered_fdi_gym_ids())
def test_check_env_passes_on_a_headless_machine_for_every_registered_id(env_id, monkeypatch):
    """What CI, clusters and notebooks meet (issue 20): no display variable at all, and
    Gymnasium's checker, which also makes the env in every declared render mode."""
    from gymnasium.utils.env_checker import check_env

    _headless(monkeypatch)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(gym.make(env_id).unwrapped)
    assert any(re.search(HEADLESS_WARNING, str(w.message)) for w in caught)


def test_human_mode_shows_every_step_in_a_window(monkeypatch):
    pytest.importorskip("pygame")
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")  # SDL's headless driver stands in
    env = gym.make("TwoTanks-Fault-v1", render_mode="human", max_episode_steps=5)
    window = env.unwrapped._renderer.window
    env.reset(seed=0)
    shown = []
    monkeypatch.setattr(
        window, "show", lambda frame, show=window.show: (shown.append(frame), show(frame))
    )
    for _ in range(5):
        env.step(0)
    assert env.render() is None  # human mode draws by itself, render() returns nothing
    assert len(shown) == 5 and window.screen.get_size() == (FRAME_WIDTH, FRAME_HEIGHT)
    env.close()
    assert window.screen is None


def test_render_without_a_mode_warns_and_returns_none():
    env = gym.make("TwoTanks-Fault-v1").unwrapped
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


def test_render_before_reset_is_refused():
    env = gym.make("TwoTanks-Fault-v1", render_mode="rgb_array").unwrapped
    with pytest.raises(gym.error.ResetNeeded):
        env.render()


def test_an_env_without_a_render_mode_needs_no_pillow_and_imports_no_renderer():
    """render_mode=None costs nothing: the drawing module and Pillow are never imported, and
    step runs with Pillow made unimportable."""
    code = (
        "import sys; sys.modules['PIL'] = None\n"
        "import gymnasium as gym, fdi_gym\n"
        "env = gym.make('TwoTanks-Fault-v1')\n"
        "env.reset(seed=0)\n"
        "[env.step(0) for _ in range(10)]\n"
        "assert env.unwrapped._renderer is None\n"
        "assert 'fdi_gym.rendering' not in sys.modules, 'renderer imported'\n"
        "try:\n"
        "    gym.make('TwoTanks-Fault-v1', render_mode='rgb_array')\n"
        "except gym.error.DependencyNotInstalled as exc:\n"
        "    print(exc)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert 'pip install "fdi-gym[render]"' in out.stdout
