"""Tests for the messai2005 NNARX baseline: training reproducibility, committed weights,
causality and per-row resets of the batched detector."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("safetensors")

import gymnasium as gym

import fdi_gym  # noqa: F401
from baselines.nnarx import NNARXDetector, make_paper_detector
from baselines.nnarx.data import VALIDATION, simulate
from baselines.nnarx.detector import PAPER_WEIGHTS
from baselines.nnarx.train import LOG_FILE, MODEL_FILES, OBS_FILE, Args, train

pytestmark = pytest.mark.extras

NOISE_STD_M = 0.01
#: Documented bound (baselines/results/nnarx.md): the committed nets' residual std on the
#: fault-free validation run, after its first 300 s, is within this factor of the noise sigma.
VALIDATION_STD_FACTOR = 1.3


@pytest.fixture(scope="module")
def detector() -> NNARXDetector:
    return NNARXDetector()


def episode(name: str, seed: int, n_steps: int, history: int = 1) -> np.ndarray:
    # The paper-faithful plant: these tests check the paper's detector on the paper's plant.
    env = gym.make("TwoTanks-Fault-Paper-v1", history=history).unwrapped
    obs, _ = env.reset(seed=seed, options={"scenario": name})
    rows = [obs]
    for _ in range(n_steps - 1):
        obs, *_ = env.step(0)
        rows.append(obs)
    return np.asarray(rows)


def run_online(det: NNARXDetector, observations: np.ndarray) -> np.ndarray:
    """Step ``predict`` through one episode ``(T, obs_dim)``; actions ``(T,)``."""
    state, actions = None, []
    for k, obs in enumerate(observations):
        a, state = det.predict(obs[None], state, episode_start=np.array([k == 0]))
        actions.append(int(a[0]))
    return np.asarray(actions)


def test_training_is_reproducible_bit_for_bit(tmp_path):
    def tiny(out):
        return Args(
            seed=3,
            n_inits=2,
            max_iter=2,
            obs_inits=1,
            obs_max_iter=2,
            obs_retrain_iter=1,
            obs_max_removals=2,
            n_samples=1500,
            out_dir=str(out),
            progress=False,
        )

    log_a = train(tiny(tmp_path / "a"))
    train(tiny(tmp_path / "b"))
    for name in (*MODEL_FILES.values(), OBS_FILE, LOG_FILE):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
    own = log_a["readings"]["own"]
    assert len(own["tanks"]["1"]["starts"]) == 2
    assert (own["n_in"], log_a["readings"]["both"]["n_in"]) == (21, 24)
    other = train(Args(**{**tiny(tmp_path / "c").__dict__, "seed": 4}))
    assert other["readings"]["own"]["tanks"]["1"]["train_rms_m"] != own["tanks"]["1"]["train_rms_m"]
    # The tiny weights load into the detector, each reading with its own level inputs.
    assert NNARXDetector(tmp_path / "a" / MODEL_FILES["own"]).level_inputs == "own"
    both = NNARXDetector(tmp_path / "a" / MODEL_FILES["both"])
    assert both.level_inputs == "both"
    assert [m.level_columns for m in both.models] == [(0, 1), (0, 1)]


def test_committed_weights_predict_to_the_noise_level(detector):
    assert PAPER_WEIGHTS.stat().st_size < 20_000  # small, committed
    residuals = detector.residuals(simulate(VALIDATION))[300:]
    std = residuals.std(axis=0)
    # A one-step predictor cannot beat the noise of its own target...
    assert np.all(std > NOISE_STD_M)
    # ...and the trained nets come close to it.
    assert np.all(std < VALIDATION_STD_FACTOR * NOISE_STD_M), std
    assert np.all(np.abs(residuals.mean(axis=0)) < 0.1 * NOISE_STD_M)


def test_fault_free_false_alarm_rate_is_about_one_percent_per_residual(detector):
    x = episode("nominal", 11, 5000)
    fires = detector.thresholds.fires(detector.residuals(x))[100:]
    rate = fires.mean(axis=0)
    assert np.all((rate > 0.003) & (rate < 0.03)), rate


def test_online_equals_offline_and_is_causal(detector):
    x = episode("V3_stuck_at_0_t300", 0, 700)
    online = run_online(detector, x)
    np.testing.assert_array_equal(online, detector.episode_actions(x))
    assert np.all(online[:3] == 0)  # no complete regressor yet
    assert np.any(online[300:] != 0)
    # Changing the future never changes a past decision.
    cut = 450
    altered = x.copy()
    altered[cut:, :2] += 0.3
    altered[cut:, 2:] = 1.0 - altered[cut:, 2:]
    changed = run_online(detector, altered)
    np.testing.assert_array_equal(changed[:cut], online[:cut])
    assert np.any(changed[cut:] != online[cut:])  # and the alteration is seen


def test_batch_rows_reset_independently(detector):
    n = 900
    eps = [
        episode(name, s, n)
        for name, s in (("nominal", 1), ("level1_bias_3sigma_t1000", 2), ("P1_stuck_at_1_t300", 3))
    ]
    fresh = episode("level2_bias_3sigma_t1000", 4, n)
    solo = [detector.episode_actions(e) for e in eps]
    solo_fresh = detector.episode_actions(fresh)
    switch = 450  # row 1 starts a new episode at this step
    state, got = None, []
    for k in range(n):
        obs = np.stack([eps[0][k], eps[1][k] if k < switch else fresh[k - switch], eps[2][k]])
        start = np.array([k == 0, k in (0, switch), k == 0])
        actions, state = detector.predict(obs, state, episode_start=start)
        assert actions.shape == (3,) and actions.dtype == np.int64
        got.append(actions)
    got = np.asarray(got)
    np.testing.assert_array_equal(got[:, 0], solo[0])
    np.testing.assert_array_equal(got[:, 2], solo[2])
    np.testing.assert_array_equal(got[:switch, 1], solo[1][:switch])
    np.testing.assert_array_equal(got[switch:, 1], solo_fresh[: n - switch])
    # Meaningful only if the compared decisions include alarms.
    assert all(np.any(got[:, j] != 0) for j in range(3))
    assert np.any(got[switch:, 1] != 0)


def test_detector_abstains_in_modes_absent_from_the_identification_run(detector):
    # The start-up mode (P1, V1, V3, V4 all closed) is not in the identification run.
    assert not detector.known_modes[0]
    x = episode("nominal", 6, 900)
    r = detector.residuals(x)
    closed = (x[:, [2, 4, 6, 7]] == 0).all(axis=1)
    assert closed[:50].all()  # episodes start in it
    after_closed = np.zeros(len(x), dtype=bool)
    for lag in (1, 2, 3):
        after_closed[lag:] |= closed[:-lag]
    assert np.isnan(r[after_closed]).all()
    assert np.isfinite(r[~after_closed][3:]).mean() > 0.9
    assert np.all(detector.episode_actions(x)[after_closed] == 0)


def test_report_simulation_matches_the_env():
    from baselines.nnarx.report import simulate_scenarios

    batch, _ = simulate_scenarios(["P1_stuck_at_1_t300", "nominal"], [3, 8], progress=False)
    np.testing.assert_array_equal(batch[0, :600], episode("P1_stuck_at_1_t300", 3, 600))
    np.testing.assert_array_equal(batch[1, :600], episode("nominal", 8, 600))


def test_make_paper_detector_with_the_env_spaces_and_history():
    env = gym.make("TwoTanks-Fault-v1", history=3)
    det = make_paper_detector("TwoTanks-Fault-v1", env.observation_space, env.action_space)
    obs, _ = env.reset(seed=5, options={"scenario": "nominal"})
    state = None
    for k in range(10):
        action, state = det.predict(obs, state, episode_start=np.array([k == 0]))
        assert action.shape == () and env.action_space.contains(np.int64(action))
        obs, *_ = env.step(np.int64(action))
    with pytest.raises(ValueError, match="TwoTanks-Fault-v1"):
        make_paper_detector("DCMotor-Fault-v1", env.observation_space, env.action_space)
    with pytest.raises(ValueError, match="8 \\* history"):
        make_paper_detector("TwoTanks-Fault-v1", gym.spaces.Box(0, 1, (7,)), env.action_space)
    with pytest.raises(ValueError, match="Discrete"):
        make_paper_detector("TwoTanks-Fault-v1", env.observation_space, gym.spaces.Discrete(3))
    with pytest.raises(ValueError, match="state does not match"):
        det.predict(np.zeros((2, 8)), state)
    with pytest.raises(ValueError, match="episode_start"):
        det.predict(np.zeros((2, 8)), None, episode_start=np.array([True]))


def test_report_command_writes_markdown_json_and_figures(tmp_path):
    import json

    from baselines.nnarx.report import Args as ReportArgs
    from baselines.nnarx.report import report

    report(ReportArgs(n_seeds=1, out_dir=str(tmp_path), progress=False))
    result = json.loads((tmp_path / "nnarx.json").read_text())
    assert len(result["scenarios"]) == 41  # nominal + the 40 paper cells
    assert set(result["sequential_test"]) == {
        "data",
        "one_step_own",
        "one_step_both",
        "free_run_own",
        "free_run_both",
    }
    assert result["headline"]["n_cells"] == 56  # Tables 2-7, cell by cell
    text = (tmp_path / "nnarx.md").read_text()
    assert text.index("## Headline") < text.index("## Setup")
    assert text.count("| 1000 | 0.5 sigma |") == 2  # Tables 2 and 3
    assert text.count("\n| 0.5 sigma |") == 5  # the bound: data level, then per reading
    assert "## Differences from the paper" in text
    assert "## The paper's oddities" in text
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert len(pngs) == 6 and all((tmp_path / p).stat().st_size > 10_000 for p in pngs)


def test_realistic_training_mode_uses_the_ranked_training_set(tmp_path):
    """Realistic mode identifies the nets on fault-free episodes of the ranked env's own
    training set (two_tanks_ranked), not on calibration episodes (kept for the ranked row's
    threshold calibration)."""
    from fdi_gym.benchmark.calibration import calibration_seeds

    log = train(
        Args(
            variation="realistic",
            obs=False,
            n_inits=1,
            max_iter=1,
            n_samples=400,
            out_dir=str(tmp_path),
            progress=False,
        )
    )
    data = log["data"]
    assert data["env_id"] == "TwoTanks-Fault-v1" and data["dataset"] == "two_tanks_ranked"
    assert data["identification"]["fault_free_episodes"] == [0, 3]
    seeds = {
        s for role in ("identification", "validation", "threshold") for s in data[role]["seeds"]
    }
    assert len(seeds) == 10 and not seeds & set(calibration_seeds("TwoTanks-Fault-v1", 1000))
    assert not (tmp_path / OBS_FILE).exists()
    det = NNARXDetector(tmp_path / MODEL_FILES["own"])
    assert det.variation == "realistic" and det.level_inputs == "own"


def test_command_replay_is_the_plants_own_trajectory_under_both_hypotheses():
    # The report's actuator bound rests on the replay: its faulty levels must be the true
    # levels of the run (bit for bit: the same integrator on the same applied actuators), its
    # fault-free levels must differ only from the onset on (before it the hypotheses are one
    # trajectory, and so is the one-step prediction).
    from baselines.nnarx.report import command_replay, paper_simulation

    names, seeds, n_steps = ["V3_stuck_at_0_t300", "P1_stuck_at_1_t500"], [4, 11], 900
    sim, _ = paper_simulation(names, seeds)
    obs = np.empty((len(names), n_steps, 8))
    truth = np.empty((len(names), n_steps, 2))
    for k in range(n_steps):
        truth[:, k, 0] = sim.state_of("level1_m")
        truth[:, k, 1] = sim.state_of("level2_m")
        obs[:, k] = sim.tick().astype(np.float32)
    for row, (actuator, value, onset) in enumerate([("V3", 0, 300), ("P1", 1, 500)]):
        faulty, fault_free, one_step = command_replay(obs[row : row + 1], actuator, value, onset)
        np.testing.assert_array_equal(faulty[0], truth[row])
        np.testing.assert_array_equal(fault_free[0, : onset + 1], truth[row, : onset + 1])
        assert np.abs(fault_free[0, onset + 1 :] - truth[row, onset + 1 :]).max() > 1e-3
        np.testing.assert_array_equal(one_step[0, : onset + 1], truth[row, : onset + 1])


def test_the_paper_test_on_a_perfect_residual():
    from baselines.nnarx.report import (
        FALSE_ALARM,
        paper_test_firing,
        paper_test_probability,
        window_false_alarm,
    )

    # No shift: the test fires at its false-alarm rate, and within n steps as often as a
    # fault-free residual does.
    assert paper_test_firing(np.zeros(3)) == pytest.approx(np.full(3, FALSE_ALARM))
    assert paper_test_probability(0.0, 5) == pytest.approx(window_false_alarm(5))
    # A shift of m stds: symmetric in its sign, growing with its size and with the window.
    fire = paper_test_firing(np.array([-1.5, 1.5, 3.0]))
    assert fire[0] == pytest.approx(fire[1]) and fire[2] > fire[1] > FALSE_ALARM
    assert paper_test_probability(1.5, 2) == pytest.approx(1 - (1 - fire[1]) ** 2)
    assert paper_test_probability(1.5, 3) > paper_test_probability(1.5, 2)
