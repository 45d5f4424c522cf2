"""ThreeTanks-Fault-v0 in closed loop: what each fault class does to the observations (against the
fault-free run of the same seed), the per-episode rig, the catalogue's stable ids and its onset
range against the scorer's rules."""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import fdi_gym
from fdi_gym.metrics.score import check_detection_window

ENV = "ThreeTanks-Fault-v0"
SEED = 21
ONSET = 2000
#: The steps after the onset over which the faulty run's effect is averaged (the loops settle).
SETTLED = slice(ONSET + 600, 5000)
L1, L2, L3, U1, U2 = range(5)


@cache
def stream(scenario: str, seed: int = SEED, **kwargs: float) -> np.ndarray:
    """Observations ``(5000, 5)`` of a whole episode, never alarming."""
    env = gym.make(ENV, **kwargs)
    observation, _ = env.reset(seed=seed, options={"scenario": scenario})
    out = [observation]
    for _ in range(4999):
        out.append(env.step(0)[0])
    return np.array(out, dtype=np.float64)


def shift(scenario: str) -> np.ndarray:
    """Mean change of every signal over the settled post-onset steps, against the fault-free run
    of the same seed (identical before the onset)."""
    faulty, nominal = stream(scenario), stream("nominal")
    np.testing.assert_array_equal(faulty[:ONSET], nominal[:ONSET])
    return faulty[SETTLED].mean(axis=0) - nominal[SETTLED].mean(axis=0)


def test_class_ids_are_stable():
    names = gym.make(ENV).unwrapped.catalogue.class_names
    assert names == (
        "nominal",
        "tank1_leak",
        "tank2_leak",
        "tank3_leak",
        "pipe13_clog",
        "pipe32_clog",
        "pump1_degradation",
        "pump2_degradation",
        "level1_bias",
        "level2_bias",
        "level3_bias",
        "level1_drift",
        "level2_drift",
        "level3_drift",
        "level1_frozen",
        "level2_frozen",
        "level3_frozen",
    )


def test_onsets_leave_commissioning_room_and_fit_the_scorers_window():
    env = gym.make(ENV).unwrapped
    spec = fdi_gym.SPECS[ENV]
    first, last = env.catalogue.onset_range
    zone = spec.benchmark_zone
    check_detection_window((first, last), zone, spec.detection_window_steps, ENV)
    assert first - zone.t_on >= 800
    assert last + spec.detection_window_steps <= zone.t_hor - 499
    # The observation-ignoring bound of fdi_gym.metrics.score needs n R > L, with margin.
    n, span, length = env.catalogue.n_classes, last - first + 1, zone.length
    assert n * span > 5 * length


@pytest.mark.parametrize(
    ("scenario", "signal", "low", "high"),
    [
        # A leak is made up by its pump: the command rises by the leak's flow a sqrt(2 g h).
        ("tank1_leak_0.1Sn_t2000", U1, 1.4e-5, 1.7e-5),
        ("tank2_leak_0.1Sn_t2000", U2, 0.8e-5, 1.1e-5),
        # A leak in the middle tank: pump 1 feeds it, pump 2 gets less through T3 -> T2.
        ("tank3_leak_0.1Sn_t2000", U1, 0.3e-5, 1.0e-5),
        # A clogged pipe T1 -> T3 starves the middle tank; a clogged pipe T3 -> T2 backs it up.
        ("pipe13_clog_50pct_t2000", L3, -0.12, -0.05),
        ("pipe32_clog_50pct_t2000", L3, 0.05, 0.12),
        # A worn pump is commanded more: 1 / (1 - 0.3) of its flow.
        ("pump1_degradation_30pct_t2000", U1, 1.4e-5, 1.9e-5),
        ("pump2_degradation_30pct_t2000", U2, 0.7e-5, 1.0e-5),
        # A level-1 sensor reading 2 cm high: the loop lowers the true h1 by 2 cm, h3 follows.
        ("level1_bias_2cm_t2000", L3, -0.013, -0.007),
        # The middle tank's sensor is in no loop: its reading moves by the bias, nothing else.
        ("level3_bias_2cm_t2000", L3, 0.0199, 0.0201),
    ],
)
def test_faults_move_the_closed_loop_as_the_physics_says(scenario, signal, low, high):
    assert low <= shift(scenario)[signal] <= high


def test_loop_sensor_bias_is_hidden_in_its_reading_and_level3_faults_leave_the_loops_alone():
    # The controller holds the biased reading at its set point.
    assert abs(shift("level1_bias_2cm_t2000")[L1]) < 5e-4
    assert abs(shift("level2_bias_2cm_t2000")[L2]) < 5e-4
    # Level 3 feeds no controller: its faults leave the levels 1, 2 and the commands bit for bit.
    for scenario in ("level3_bias_2cm_t2000", "level3_drift_2cm_t2000", "level3_frozen_t2000"):
        np.testing.assert_array_equal(
            stream(scenario)[:, [L1, L2, U1, U2]], stream("nominal")[:, [L1, L2, U1, U2]]
        )


def test_frozen_and_drifting_sensors():
    frozen = stream("level2_frozen_t2000")
    assert (frozen[ONSET:, L2] == frozen[ONSET - 1, L2]).all()
    drift = stream("level3_drift_2cm_t2000")[:, L3] - stream("nominal")[:, L3]
    np.testing.assert_allclose(drift[ONSET + 1000], 0.02, rtol=1e-3)
    np.testing.assert_allclose(drift[ONSET + 500], 0.01, rtol=1e-3)


def test_every_episode_is_its_own_rig_and_a_fixed_rig_can_be_asked_for():
    levels3 = {seed: stream("nominal", seed)[200:, L3].mean() for seed in (1, 2, 3)}
    assert len({round(v, 4) for v in levels3.values()}) == 3
    fixed = {"coefficient_spread": 0.0, "pump_gain_spread": 0.0, "section_spread": 0.0}
    a, b = stream("nominal", 1, **fixed), stream("nominal", 2, **fixed)
    plant = gym.make(ENV).unwrapped.plant
    levels, _ = plant.steady_state(plant.nominal_parameter_values)
    for run in (a, b):
        np.testing.assert_allclose(run[200:, L3].mean(), levels[2], atol=0.002)


def test_dataset_recipes_label_every_named_scenario_and_replay_in_the_env():
    from fdi_gym.datasets import generate

    env = gym.make(ENV).unwrapped
    faults = generate("three_tanks_faults", seed=0, n_steps=2050, progress=False)
    names = faults.metadata["scenario"]
    assert names[0] == "nominal" and sorted(names) == sorted(env.catalogue.scenarios)
    e = names.index("pipe32_clog_30pct_t2000")
    labels = faults.arrays["active_fault_class"][e]
    assert set(labels[:ONSET]) == {0} and set(labels[ONSET:]) == {5}
    single = gym.make(ENV)
    observation, _ = single.reset(
        seed=int(faults.arrays["episode_seed"][e]), options={"scenario": names[e]}
    )
    rows = [observation] + [single.step(0)[0] for _ in range(2049)]
    np.testing.assert_array_equal(
        np.array(rows), faults.arrays["observations"][e].astype(np.float32)
    )
    free = generate("three_tanks_fault_free", seed=0, n_steps=400, progress=False)
    level3 = free.arrays["observations"][:, 200:, L3].mean(axis=1)
    assert len(level3) == 20 and len(np.unique(level3.round(4))) == 20  # 20 different rigs
    assert not free.arrays["active_fault_class"].any()


# -- goldens: the env's streams are pinned (an unintended change of any shared code shows) ------
GOLDEN_FILE = Path(__file__).resolve().parent / "fixtures" / "three_tanks_sha256.json"
GOLDEN_CASES = {
    "nominal": 0,
    "tank1_leak_0.03Sn_t2000": 1,
    "pipe32_clog_30pct_t2000": 2,
    "level1_bias_1cm_t2000": 3,
    "level2_frozen_t2000": 4,
    "level3_drift_1cm_t2000": 5,
}


def golden_digests() -> dict[str, str]:
    """SHA-256 of each case's whole stream, single env and (one batch) native vector env."""
    from goldens import digest, single_env_stream, vector_env_streams

    names = list(GOLDEN_CASES)
    out = {
        f"single/{name}": digest(single_env_stream(ENV, seed, {"scenario": name}))
        for name, seed in GOLDEN_CASES.items()
    }
    vector = vector_env_streams(ENV, list(GOLDEN_CASES.values()), names)
    out.update({f"vector/{name}": digest(s) for name, s in zip(names, vector, strict=True)})
    return out


def test_streams_match_their_recorded_goldens():
    recorded = json.loads(GOLDEN_FILE.read_text(encoding="utf-8"))
    digests = golden_digests()
    assert digests == recorded["sha256"]
    # The vector env's rows are the single envs' streams.
    for name in GOLDEN_CASES:
        assert digests[f"vector/{name}"] == digests[f"single/{name}"]


if __name__ == "__main__":
    # python tests/test_three_tanks_env.py: re-record, only for an intended change of the env.
    import subprocess

    commit = subprocess.run(
        ["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True
    ).stdout.strip()
    GOLDEN_FILE.write_text(
        json.dumps(
            {"recorded_at_commit": commit, "sha256": golden_digests()}, indent=1, sort_keys=True
        )
        + "\n",
        encoding="utf-8",
    )
