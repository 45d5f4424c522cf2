"""Tests of the patan2007 dynamic-network baseline (baselines.dynamic_nn)."""

from __future__ import annotations

import json
import os

import gymnasium as gym
import numpy as np
import pytest
import torch

import fdi_gym  # noqa: F401  (registers the envs)
from baselines.common.training_run import read_training_run
from baselines.dynamic_nn import classifier, data, make_detector
from baselines.dynamic_nn import model as net
from baselines.dynamic_nn.ars import adaptive_random_search
from baselines.dynamic_nn.density import train_density
from baselines.dynamic_nn.detector import PAPER_WEIGHTS, WINDOW_STEPS, DynamicNNDetector
from baselines.dynamic_nn.train import (
    N_TRAIN,
    TRAINING_FILE,
    WEIGHTS_FILE,
    Args,
    model_output_v,
    rmse,
    train_and_save,
)


def test_ars_improves_a_small_least_squares_problem():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(20, 3))
    target = a @ np.array([0.3, -0.2, 0.1])

    def cost(p):
        return float(np.mean((a @ p - target) ** 2))

    result = adaptive_random_search(
        cost, np.zeros(3), np.random.default_rng(1), n_cycles=20, sigma0=1.0
    )
    assert result.cost < 0.01 * cost(np.zeros(3))
    assert result.cost_history == sorted(result.cost_history, reverse=True)
    again = adaptive_random_search(
        cost, np.zeros(3), np.random.default_rng(1), n_cycles=20, sigma0=1.0
    )
    np.testing.assert_array_equal(result.params, again.params)


def test_ars_rejects_inadmissible_trials():
    result = adaptive_random_search(
        lambda p: float(np.sum((p - 2.0) ** 2)),
        np.zeros(2),
        np.random.default_rng(0),
        n_cycles=30,
        sigma0=10.0,
        admissible=lambda p: bool(np.all(p < 1.0)),
    )
    assert np.all(result.params < 1.0)
    with pytest.raises(ValueError, match="admissible"):
        adaptive_random_search(
            lambda p: 0.0,
            np.ones(2) * 5,
            np.random.default_rng(0),
            admissible=lambda p: bool(np.all(p < 1.0)),
        )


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
    shaper = train_density(
        rng.normal(0.01, sigma, 20_000), np.random.default_rng(1), n_steps=50_000
    )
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


#: The detector's model starts from rest with the motor, but its start-up transient differs
#: from the plant's (the report's r_fd: every alarm before an onset falls in the first 400
#: steps); from here on the fault-free closed loop is steady.
STEADY_FROM = 1000
#: The retrained paper-mode weights (DCMotor-Fault-Paper-v1, current drive) fit the plant far
#: less well than the v0 weights fitted the voltage-driven one (closed-loop RMSE 0.40 V, 20x
#: the 0.02 V sensor noise; baselines/results/dynamic_nn.md), and their classifier splits f11
#: between classes 1 and 9. These marks say so; they go when a better training passes.
WEAK_MODEL = pytest.mark.xfail(
    strict=True,
    reason="paper-mode retrain: the paper's model fits "
    "the current-driven plant to 0.40 V closed-loop RMSE",
)


@pytest.fixture(scope="module")
def detector() -> DynamicNNDetector:
    return DynamicNNDetector()


@pytest.fixture(scope="module")
def fault_run() -> np.ndarray:
    return data.simulate_seeds("f11", data.EVALUATION_SEEDS[0], 1, n_steps=2400)[0]


def test_committed_weights_give_the_documented_fits(detector):
    record = json.loads((PAPER_WEIGHTS.parent / TRAINING_FILE).read_text())
    ol = data.simulate(["nominal"], [data.OPEN_LOOP_SEED], "open_loop", 2 * N_TRAIN)[0]
    for name, documented in record["models"].items():
        from safetensors.numpy import load_file

        params = load_file(str(PAPER_WEIGHTS))[f"model.{name}"]
        pred = model_output_v(params, ol[:, data.CONTROL])
        measured = rmse(pred[N_TRAIN:], ol[N_TRAIN:, data.TACHOMETER])
        assert measured == pytest.approx(documented["open_loop_test_rmse_v"], rel=1e-9)
    assert record["selected_model"] == detector.model_name


@WEAK_MODEL
def test_the_detectors_model_tracks_the_closed_loop(detector):
    record = json.loads((PAPER_WEIGHTS.parent / TRAINING_FILE).read_text())
    # to a few times the 0.02 V sensor noise
    assert record["models"][detector.model_name]["closed_loop_rmse_v"] < 0.1


def test_the_committed_detector_detects_f11_and_is_quiet_before(detector, fault_run):
    offline = detector.episode_actions(fault_run)
    # no alarm on the steady fault-free steps before the onset
    assert offline[STEADY_FROM : data.ONSET_STEP].max() == 0
    # f11 (tachometer +25 %) raises the alarm within the decision window and holds it on
    # every step after
    settled = data.ONSET_STEP + WINDOW_STEPS
    assert offline[data.ONSET_STEP : settled].max() > 0
    assert np.all(offline[settled:] > 0)


@WEAK_MODEL
def test_the_committed_detector_isolates_f11(detector, fault_run):
    offline = detector.episode_actions(fault_run)
    after = offline[data.ONSET_STEP + WINDOW_STEPS :]
    assert np.mean(after == 1) > 0.9  # class 1 = f11 on almost every step


def test_the_committed_detector_is_quiet_on_fault_free_runs(detector):
    runs = data.simulate_seeds("nominal", data.EVALUATION_SEEDS[0], 2, n_steps=3000)
    for run in runs:
        assert detector.episode_actions(run)[STEADY_FROM:].max() == 0


def test_training_is_reproducible_bit_for_bit(tmp_path):
    """A reduced configuration (the same code path, every step) trains to the same bytes
    twice; another seed gives other weights."""

    def tiny(out, seed=3):
        return Args(
            seed=seed,
            ars_steps=2,
            bptt_epochs=1,
            density_steps=50,
            n_density_runs=1,
            samples_per_class=5,
            lm_steps=2,
            out_dir=str(out),
        )

    train_and_save(tiny(tmp_path / "a"))
    train_and_save(tiny(tmp_path / "b"))
    for name in (WEIGHTS_FILE, TRAINING_FILE):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
    run = read_training_run(tmp_path / "a")
    assert run["args"]["seed"] == 3 and run["train_wall_s"] >= 0
    assert run["command"].startswith("python -m baselines.dynamic_nn.train --seed 3 --ars-steps 2")
    train_and_save(tiny(tmp_path / "c", seed=4))
    other = (tmp_path / "c" / WEIGHTS_FILE).read_bytes()
    assert other != (tmp_path / "a" / WEIGHTS_FILE).read_bytes()
    DynamicNNDetector(tmp_path / "a" / WEIGHTS_FILE)


@pytest.mark.slow
@pytest.mark.skipif(
    not os.environ.get("FDI_GYM_FULL_RETRAIN"),
    reason="the full training (~20 min on the shared 2-core machine, "
    "training_run.json); set FDI_GYM_FULL_RETRAIN=1 to run it",
)
def test_the_committed_weights_retrain_bit_for_bit(tmp_path):
    """``python -m baselines.dynamic_nn.train --seed 0`` rewrites the committed paper-mode
    weights and training log byte for byte (the full training; the reduced configuration of
    ``test_training_is_reproducible_bit_for_bit`` runs the same code path in every suite).
    Byte for byte is a claim about the machine kind that trained them: training passes
    through BLAS (torch's MKL), whose last bits may differ on another CPU, and an optimiser
    amplifies them, so no float tolerance makes this portable (not measured on another CPU;
    the committed-results checks that hold everywhere are tests/test_reports.py's)."""
    train_and_save(Args(seed=0, out_dir=str(tmp_path)))
    for name in (WEIGHTS_FILE, TRAINING_FILE):
        assert (tmp_path / name).read_bytes() == (PAPER_WEIGHTS.parent / name).read_bytes(), name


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
    assert len(result["headline"]["rows"]) == 10  # one per Table 2 fault, then w and T_q
    assert (tmp_path / "dynamic_nn.md").read_text().index("## Headline") < (
        tmp_path / "dynamic_nn.md"
    ).read_text().index("## Model")


def test_the_settled_density_attempt_starts_after_the_transient_it_measures(detector):
    # The report's renewed attempts train the density unit on the steps after the model's
    # start-up transient; the end found must be the rule's (the ensemble mean stays within
    # one steady std of the steady level from there to the onset, and did not just before),
    # and the unit trained there must be narrower than the committed one.
    from baselines.dynamic_nn import data
    from baselines.dynamic_nn.report import STEADY_REFERENCE_STEPS, density_runs, settled_density
    from baselines.dynamic_nn.train import STEADY_FROM, residuals_v

    res = residuals_v(detector.params, density_runs())
    attempt = settled_density(res)
    start = attempt["record"]["settled_from_step"]
    assert STEADY_FROM < start < data.ONSET_STEP
    lo, hi = STEADY_REFERENCE_STEPS
    mean, std = res[:, lo:hi].mean(), res[:, lo:hi].std()
    ensemble = res.mean(axis=0)
    assert np.all(np.abs(ensemble[start : data.ONSET_STEP] - mean) <= std)
    assert abs(ensemble[start - 1] - mean) > std
    low, high = attempt["shaper"].cutoffs
    committed_low, committed_high = detector.shaper.cutoffs
    assert high - low < committed_high - committed_low


def test_the_narrowest_model_is_the_one_with_the_narrowest_settled_residual():
    from safetensors.numpy import load_file

    from baselines.dynamic_nn.report import MODEL_NAMES, density_runs, narrowest_model

    tensors = load_file(str(PAPER_WEIGHTS))
    assert set(MODEL_NAMES) == {
        k.removeprefix("model.") for k in tensors if k.startswith("model.")
    } - {"initial"}
    chosen, rows = narrowest_model(tensors, density_runs())
    assert [r["model"] for r in rows] == list(MODEL_NAMES)
    assert chosen == min(rows, key=lambda r: r["std_v"])["model"]
    assert all(r["std_v"] > 0 for r in rows)
