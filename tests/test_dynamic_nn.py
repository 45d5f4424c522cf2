"""Tests of the patan2007 dynamic-network baseline (baselines.dynamic_nn)."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
import torch

import fdi_gym  # noqa: F401  (registers the envs)
from baselines.dynamic_nn import classifier, data, make_detector
from baselines.dynamic_nn import model as net
from baselines.dynamic_nn.ars import adaptive_random_search
from baselines.dynamic_nn.density import train_density
from baselines.dynamic_nn.detector import DEFAULT_WEIGHTS, DynamicNNDetector
from baselines.dynamic_nn.train import N_TRAIN, TRAINING_FILE, model_output_v, rmse


def test_ars_improves_a_small_least_squares_problem():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(20, 3))
    target = a @ np.array([0.3, -0.2, 0.1])

    def cost(p):
        return float(np.mean((a @ p - target) ** 2))

    result = adaptive_random_search(cost, np.zeros(3), np.random.default_rng(1), n_cycles=20,
                                    sigma0=1.0)
    assert result.cost < 0.01 * cost(np.zeros(3))
    assert result.cost_history == sorted(result.cost_history, reverse=True)
    again = adaptive_random_search(cost, np.zeros(3), np.random.default_rng(1), n_cycles=20,
                                   sigma0=1.0)
    np.testing.assert_array_equal(result.params, again.params)


def test_ars_rejects_inadmissible_trials():
    result = adaptive_random_search(lambda p: float(np.sum((p - 2.0) ** 2)), np.zeros(2),
                                    np.random.default_rng(0), n_cycles=30, sigma0=10.0,
                                    admissible=lambda p: bool(np.all(p < 1.0)))
    assert np.all(result.params < 1.0)
    with pytest.raises(ValueError, match="admissible"):
        adaptive_random_search(lambda p: 0.0, np.ones(2) * 5, np.random.default_rng(0),
                               admissible=lambda p: bool(np.all(p < 1.0)))


def test_three_network_evaluations_agree():
    rng = np.random.default_rng(3)
    params = net.initial_params(rng)
    u = rng.normal(size=(2, 300))
    compiled = net.simulate(params, u)
    autograd = net.simulate_torch(torch.tensor(params), torch.tensor(u)).numpy()
    np.testing.assert_allclose(autograd, compiled, atol=1e-12)
    step_net, state, outs = net.StepNet(params), net.StepNet.rest(2), []
    for k in range(u.shape[1]):
        y, state = step_net.step(state, u[:, k])
        outs.append(y)
    np.testing.assert_allclose(np.stack(outs, axis=1), compiled, atol=1e-12)


def test_density_shaping_recovers_a_gaussian_spread():
    rng = np.random.default_rng(0)
    sigma = 0.03
    shaper = train_density(rng.normal(0.01, sigma, 20_000), np.random.default_rng(1),
                           n_steps=50_000)
    low, high = shaper.cutoffs
    # 2.5 % / 97.5 % points of N(0.01, sigma) are 0.01 -+ 1.96 sigma; a logistic fit of a
    # Gaussian puts them within ~15 %.
    assert low == pytest.approx(0.01 - 1.96 * sigma, abs=0.3 * sigma)
    assert high == pytest.approx(0.01 + 1.96 * sigma, abs=0.3 * sigma)
    x = np.array([low - 1e-6, 0.01, high + 1e-6])
    np.testing.assert_array_equal(shaper.density(x) < shaper.threshold, [True, False, True])
    np.testing.assert_array_equal(shaper.exceeds(x), [True, False, True])


def test_nearest_code_decoding_eq28():
    codes = classifier.class_codes(np.arange(11))
    assert codes.shape == (11, 4)
    np.testing.assert_array_equal(codes[5], [0, 1, 0, 1])
    assert classifier.nearest_code(codes[7] * 0.8 + 0.1, np.arange(11)) == 7
    # an output nearest to code 0 decodes to the nearest allowed code when 0 is excluded
    assert classifier.nearest_code([0.0, 0.0, 0.0, 0.2], np.arange(1, 11)) == 1
    with pytest.raises(ValueError, match="class ids"):
        classifier.class_codes([16])


#: The committed weights were trained on DCMotor-Fault-v0's voltage-driven plant with its
#: 100 ohm generator load; v1 drives the motor by its armature current (patan2007 §2) with zero
#: load in paper mode, so the networks no longer model the plant. Retraining them on
#: DCMotor-Fault-Paper-v1 is the reproduction task (issue 13 item 5); these tests then pass and
#: the marks must go (strict: a pass without retraining fails the suite).
STALE_WEIGHTS = pytest.mark.xfail(strict=True, reason="weights trained on v0's voltage drive; "
                                  "retrain on DCMotor-Fault-Paper-v1 (issue 13 item 5)")


@pytest.fixture(scope="module")
def detector() -> DynamicNNDetector:
    return DynamicNNDetector()


@pytest.fixture(scope="module")
def fault_run() -> np.ndarray:
    return data.simulate_seeds("f11", data.EVALUATION_SEEDS[0], 1, n_steps=2400)[0]


@STALE_WEIGHTS
def test_committed_weights_give_the_documented_fits(detector):
    record = json.loads((DEFAULT_WEIGHTS.parent / TRAINING_FILE).read_text())
    ol = data.simulate(["nominal"], [data.OPEN_LOOP_SEED], "open_loop", 2 * N_TRAIN)[0]
    for name, documented in record["models"].items():
        from safetensors.numpy import load_file

        params = load_file(str(DEFAULT_WEIGHTS))[f"model.{name}"]
        pred = model_output_v(params, ol[:, data.CONTROL])
        measured = rmse(pred[N_TRAIN:], ol[N_TRAIN:, data.TACHOMETER])
        assert measured == pytest.approx(documented["open_loop_test_rmse_v"], rel=1e-9)
    assert record["selected_model"] == detector.model_name
    # the detector's model tracks the closed loop to a few times the 0.02 V sensor noise
    assert record["models"][detector.model_name]["closed_loop_rmse_v"] < 0.1


@STALE_WEIGHTS
def test_the_committed_detector_detects_f11(detector, fault_run):
    offline = detector.episode_actions(fault_run)
    assert offline[:2000].max() == 0 or offline[:2000].mean() < 0.05
    assert offline[2100:].mean() > 0  # f11 (tachometer +25 %) is detected


def test_predict_is_causal_and_matches_the_offline_path(detector, fault_run):
    offline = detector.episode_actions(fault_run)
    assert set(np.unique(offline)) <= set(range(11))
    # two rows: the fault run and the same run cut at step 1500 (row 1 restarts there)
    state, acts = None, []
    for k in range(fault_run.shape[0]):
        obs = np.stack([fault_run[k], fault_run[k - 1500 if k >= 1500 else k]])
        start = np.array([k == 0, k in (0, 1500)])
        a, state = detector.predict(obs.astype(np.float32), state, start)
        acts.append(a)
    acts = np.stack(acts)
    np.testing.assert_array_equal(acts[:, 0], offline)
    # row 1 after its restart equals a fresh episode of the first 900 samples
    np.testing.assert_array_equal(acts[1500:, 1], offline[:900])


def test_make_detector_checks_its_arguments():
    env = gym.make("DCMotor-Fault-v1", history=2)
    det = make_detector("DCMotor-Fault-v1", env.observation_space, env.action_space)
    obs, _ = env.reset(seed=0)
    action, _ = det.predict(obs)
    assert action.shape == () and env.action_space.contains(int(action))
    with pytest.raises(ValueError, match="DCMotor-Fault-v1"):
        make_detector("TwoTanks-Fault-v1", env.observation_space, env.action_space)
    with pytest.raises(ValueError, match="observation"):
        det.predict(np.zeros((2, 7)))
    env.close()


def test_literal_window_rule_steps_like_its_offline_path(fault_run):
    literal = DynamicNNDetector(min_exceed=50)
    offline = literal.episode_actions(fault_run)
    state, acts = None, []
    for k in range(fault_run.shape[0]):
        a, state = literal.predict(fault_run[k][None], state, np.array([k == 0]))
        acts.append(a[0])
    np.testing.assert_array_equal(acts, offline)
    with pytest.raises(ValueError, match="min_exceed"):
        DynamicNNDetector(min_exceed=51)


def test_report_command_writes_its_files(tmp_path):
    from baselines.dynamic_nn.report import Args, report

    result = report(Args(n_seeds=1, out_dir=str(tmp_path)))
    assert (tmp_path / "dynamic_nn.md").read_text().startswith("# patan2007")
    assert json.loads((tmp_path / "dynamic_nn.json").read_text())["args"]["n_seeds"] == 1
    assert len(list(tmp_path.glob("dynamic_nn_*.png"))) == 5
    assert len(result["table2"]) == 10
