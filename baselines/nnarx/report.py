"""Reproduction report of messai2005 (NNARX residuals on the two-tank system), paper mode.

    python -m baselines.nnarx.report

writes ``baselines/results/nnarx.md``, ``nnarx.json`` and ``nnarx_*.png`` from the committed
paper-mode weights (``baselines/nnarx/weights/paper/``) on ``TwoTanks-Fault-Paper-v1``: the
models' prediction errors against the noise level, the OBS structure check, and messai2005
Tables 2-7 cell by cell beside our numbers on the same scenarios
(``fdi_gym.faults.two_tanks.PAPER_SCENARIOS``, each run with ``n_seeds`` env seeds), under four
readings of the paper (two readings of its nets' inputs, two of how the nets are used), with
the detection-probability bound of every bias cell at the data level (the level known) and in
each residual, and a headline of every paper cell with its verdict and the rule behind it.
The Markdown is rendered from the JSON as written, so every number of its text is in the JSON
(``tests/test_report_provenance.py``). Deterministic: the same weights give the same files,
except the Markdown's wall-time line (:mod:`baselines.common.reporting`).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import dataclass, fields
from pathlib import Path
from statistics import NormalDist
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from gymnasium.utils.seeding import np_random
from numpy.typing import NDArray
from tqdm.auto import tqdm

from baselines.common.reporting import (
    detection_probability_bound,
    json_safe,
    lag1_autocorrelation,
    wall_time_line,
)
from baselines.common.thresholds import fit_thresholds
from baselines.common.training_run import read_training_run
from baselines.nnarx.data import IDENTIFICATION, THRESHOLD, VALIDATION, controller_mode, simulate
from baselines.nnarx.detector import PAPER_WEIGHTS, NNARXDetector
from baselines.nnarx.train import LOG_FILE, MODEL_FILES, OBS_N_A, OBS_N_B, OBS_N_HIDDEN
from fdi_gym.envs import TwoTanksFaultEnv
from fdi_gym.faults.two_tanks import (
    PAPER_BIAS_ONSETS,
    PAPER_BIAS_SIGMAS,
    PAPER_STUCK_ACTUATORS,
    PAPER_STUCK_ONSETS,
    two_tanks_catalogue,
)
from fdi_gym.metrics import episode_indices
from fdi_gym.plants.two_tanks import ACTUATORS as ACTUATOR_NAMES
from fdi_gym.plants.two_tanks import TwoTanksParameters, TwoTanksPlant
from fdi_gym.simulation import BatchSimulation

RESULTS_DIR = Path(__file__).resolve().parents[1] / "results"
ENV_ID = "TwoTanks-Fault-Paper-v1"
EPISODE_STEPS = TwoTanksFaultEnv.episode_steps
ZONE = TwoTanksFaultEnv.benchmark_zone
PLANT_PARAMETERS = TwoTanksParameters(variation="paper")
NOISE_STD_M = PLANT_PARAMETERS.level_noise_std_m
#: Per-step false-alarm probability of one residual (messai2005's P), hence ARL0 = 1 / P steps.
FALSE_ALARM = 0.01
#: messai2005 counts detection times from 1 s (its smallest entry); we count the onset step
#: itself as 0. Our first crossing + OFFSET_S is the comparable quantity.
OFFSET_S = 1
#: Steps after an onset whose residual the bias enters before the regressor is full of biased
#: samples (the one-step predictor's transient).
TRANSIENT_STEPS = 3
#: Steps after an onset over which the paired residual shift is measured.
SHIFT_HORIZON = 10
#: Verdicts on the sequential-test argument: a single cell "cannot be a reliable detection"
#: when the best possible detection probability within the paper's time is below this ...
RELIABLE_PROBABILITY = 0.5
#: ... and the paper's cells of one size are implausible together when the product of their
#: bounds (independent runs) is below this.
AGGREGATE_PROBABILITY = 0.05
#: messai2005's LM iteration budget per start (section IV.B), against our ``max_iter``.
PAPER_LM_ITERATIONS = 5000
#: The validation run's first seconds, left out of its "after" RMS: it starts at h = 1 m, a
#: region the identification run never visits (``baselines.nnarx.train`` uses the same 300).
VALIDATION_SKIP_S = 300
#: What the provenance test (``tests/test_report_provenance.py``) skips in this report's text:
#: formula fragments, a quoted formula of the paper, the controller-mode code, and the class id
#: column (class ids are the env's, carried as integers the check cannot perturb).
PROVENANCE_WHITELIST = (
    # formula fragments (the paper's, and the bound's)
    r"'n_e = n_a \+ 2 n_b'",
    r"w_q\^2 / \(2 \[H\^-1\]_qq\)",
    r"\^2 / 2",
    r"sqrt\(1 \+ sum",
    r"1 - \(1 - P\)\^n",
    r"1 - \(1 - p\)\^n",
    r"the n - 1 after",
    r"1 / P",
    r"k\.\.k\+1",
    # the controller-mode code (its definition), the fault-free action
    r"codes 8 P1 \+ 4 V1 \+ 2 V3 \+ V4",
    r"action 0",
    # a metric's name: the paper's count from 1 (constants.offset_s) and the first seed
    r"[Ff]irst crossings? \+ 1 s",
    r"\+1 s",
    r"count from 1",
    r"seed 0",
    # the paper's table coordinates, which name a scenario: bias size, blocking value, tank,
    # onset (the JSON's scenario names), and the class id column (the env's ids)
    r"\d+(?:\.\d+)? sigma",
    r"\bat [01]\b",
    r"(?:level )?sensor [12]\b",
    r"^\| [123]000 \|",
    r"^\| [PV]\d \| NN[12] \| [01] \| [35]00 \|",
    r"\| \d+ \((?:level[12]_bias|[PV]\d_stuck_at_[01])\) \|",
)
#: The plant's sampling period (messai2005: 1 s).
SAMPLE_PERIOD_S = PLANT_PARAMETERS.sample_period_s
#: messai2005 section IV.C.1: "initial conditions are h0 = h1 = 0.5" for the sensor-fault runs.
PAPER_SENSOR_RUN_LEVEL_M = 0.5
#: Training-log checkpoints (LM iterations) printed for the kept start.
CHECKPOINTS = (10, 30, 50, 100)
#: Headline verdicts. A paper time is *reproduced* when our median first crossing + 1 s is
#: within the paper's resolution (its entries are whole seconds) ...
PAPER_RESOLUTION_S = 1
#: ... an actuator fault *moves* a residual when its post-onset firing rate exceeds this many
#: times the residual's fault-free rate (otherwise every crossing is one a fault-free run has
#: too) ...
RESPONSE_FACTOR = 2.0
#: ... a single-run paper time is *reproduced* for an actuator fault when it lies inside these
#: quantiles of our seeds' first crossings + 1 s (its run is a plausible draw of ours) ...
SPREAD_QUANTILES = (0.1, 0.9)
#: ... and a paper FD (false detection) when that NN fired before the onset in at least this
#: share of our seeds.
FD_SHARE = 0.5

#: messai2005 Tables 2 and 3: detection time (s) by onset (rows) and bias size (columns).
PAPER_SENSOR = {
    1: {1000: ["ND", 1, 1, 2], 2000: [3, 2, 2, 2], 3000: [2, 2, 2, 2]},
    2: {1000: [2, 2, 1, 1], 2000: ["ND", 1, 1, 1], 3000: [1, 1, 2, 2]},
}
#: messai2005 Tables 4-7: detection time (s) per NN; columns (blocked at, onset) =
#: (0, 300), (0, 500), (1, 300), (1, 500). "FD" = false detection, "ND" = not detected.
PAPER_ACTUATOR = {
    "P1": {1: [85, 100, 20, 97], 2: ["ND", "ND", "ND", "ND"]},
    "V1": {1: ["FD", "FD", "FD", "FD"], 2: ["FD", 71, "FD", 71]},
    "V3": {1: [164, 44, 164, 44], 2: [376, 249, 376, 249]},
    "V4": {1: [59, "FD", 59, "FD"], 2: ["FD", 69, "FD", 69]},
}
ACTUATOR_COLUMNS = [(v, t) for v in (0, 1) for t in PAPER_STUCK_ONSETS]


@dataclass(frozen=True)
class Reading:
    """One reading of how the paper's nets produce residuals."""

    key: str
    level_inputs: str  # "own" or "both" (baselines.nnarx.data.LEVEL_INPUTS)
    free_run: bool
    label: str


READINGS = (
    Reading("one_step_own", "own", False, "one-step, own level"),
    Reading("one_step_both", "both", False, "one-step, both levels"),
    Reading("free_run_own", "own", True, "free-running, own level"),
    Reading("free_run_both", "both", True, "free-running, both levels"),
)
#: The reading the detector (and its patan2007 indices) uses.
MAIN = READINGS[0]


@dataclass
class Args:
    """Report options."""

    n_seeds: int = 20
    out_dir: str = str(RESULTS_DIR)
    weights_dir: str = str(PAPER_WEIGHTS.parent)
    progress: bool = True


# -- simulation ------------------------------------------------------------------------------
def paper_simulation(names: list[str], seeds: list[int]) -> tuple[BatchSimulation, Any]:
    """A batched simulation of the paper-faithful plant, row ``i`` reset to scenario
    ``names[i]`` from env seed ``seeds[i]`` (as ``env.reset(seed=..., options={"scenario":
    ...})``), and its fault catalogue."""
    plant = TwoTanksPlant(PLANT_PARAMETERS)
    catalogue = two_tanks_catalogue(plant)
    sim = BatchSimulation(TwoTanksFaultEnv.plant_spec, len(names), plant, catalogue)
    sim.reset_rows(
        np.arange(len(names)),
        [np_random(s)[0] for s in seeds],
        [catalogue.scenario(n) for n in names],
    )
    return sim, catalogue


def simulate_scenarios(names: list[str], seeds: list[int], progress: bool = True):
    """Observations ``(B, EPISODE_STEPS, 8)`` of the named scenarios, row ``i`` = what
    ``env.reset(seed=seeds[i], options={"scenario": names[i]})`` then action 0 gives (the
    batched simulation reproduces the single env bit for bit; the float32 cast is the env's), on
    the paper-faithful plant (``TwoTanks-Fault-Paper-v1``: the reproduction runs in the paper's
    setting)."""
    sim, catalogue = paper_simulation(names, seeds)
    out = np.empty((len(names), EPISODE_STEPS, 8))
    for k in tqdm(range(EPISODE_STEPS), desc="simulate", disable=not progress, mininterval=2):
        out[:, k] = sim.tick().astype(np.float32)
    return out, catalogue


def first_crossing(fires: NDArray[np.bool_], onset: int) -> float:
    """Steps from ``onset`` to the first firing at or after it (NaN if none before t_hor)."""
    post = np.flatnonzero(fires[onset : ZONE.t_hor + 1])
    return float(post[0]) if post.size else math.nan


def lorden_bound_steps(delta: float) -> float:
    """Lorden's asymptotic lower bound on the worst mean delay of any detector whose mean time
    between false alarms is ARL0 = 1 / FALSE_ALARM steps, for a persistent mean shift of
    ``delta`` residual stds (KL = delta^2 / 2 nats per step)."""
    return math.log(1.0 / FALSE_ALARM) / (delta**2 / 2.0) if delta != 0 else math.inf


def median_or_nan(values: list[float]) -> float:
    finite = [v for v in values if not math.isnan(v)]
    return float(np.median(finite)) if finite else math.nan


def window_false_alarm(n_steps: int) -> float:
    """Probability that a residual at P = FALSE_ALARM per step fires in ``n_steps`` steps."""
    return 1.0 - (1.0 - FALSE_ALARM) ** n_steps


def startup_mode(samples: NDArray[np.floating]) -> NDArray[np.bool_]:
    """Is every controlled actuator (P1, V1, V3, V4) closed at each step (the start-up mode)?"""
    return controller_mode(samples) == 0


# -- residuals of every reading ---------------------------------------------------------------
class ReadingResiduals:
    """Residuals ``(B, T, 2)`` of one reading on all rows, its thresholds and residual std."""

    def __init__(
        self,
        reading: Reading,
        detector: NNARXDetector,
        obs: NDArray[np.float64],
        threshold_run: NDArray[np.float64],
        progress: bool,
    ) -> None:
        self.reading = reading
        self.detector = detector
        initial = PLANT_PARAMETERS.initial_level_m
        if reading.free_run:
            # The fault runs and the threshold run all start at the paper's h1 = h2 = 0.5 m.
            self.residuals = np.concatenate(
                [
                    detector.simulated_residuals(obs[i : i + 64], initial)
                    for i in tqdm(
                        range(0, len(obs), 64),
                        desc=f"residuals {reading.key}",
                        disable=not progress,
                    )
                ]
            )
            thr = detector.simulated_residuals(threshold_run, initial)[ZONE.t_on :]
            self.thresholds = fit_thresholds(thr, FALSE_ALARM)
        else:
            self.residuals = np.stack(
                [
                    detector.residuals(x)
                    for x in tqdm(obs, desc=f"residuals {reading.key}", disable=not progress)
                ]
            )
            thr = detector.residuals(threshold_run)[ZONE.t_on :]
            self.thresholds = detector.thresholds
        self.std = np.nanstd(thr, axis=0)
        self.lag1 = lag1_autocorrelation(thr)
        self.fires = self.thresholds.fires(self.residuals)


def reading_row_summary(rr: ReadingResiduals, i: int, onset: int) -> dict[str, Any]:
    """Per NN: first crossing, pre-onset firing, post-onset rate and steady shift of row ``i``."""
    fires, r = rr.fires[i], rr.residuals[i]
    out: dict[str, Any] = {}
    for j in (0, 1):
        pre = fires[ZONE.t_on : onset, j]
        out[f"nn{j + 1}"] = {
            "first_crossing_s": first_crossing(fires[:, j], onset),
            "pre_onset_fired": bool(pre.any()),
            "post_onset_rate": float(fires[onset : ZONE.t_hor + 1, j].mean()),
            "steady_shift_in_std": float(
                np.nanmean(r[onset + TRANSIENT_STEPS : ZONE.t_hor + 1, j]) / rr.std[j]
            ),
        }
    return out


def paired_shift(
    rr: ReadingResiduals, fault_rows: list[int], nominal_rows: list[int], onset: int, nn: int
) -> NDArray[np.float64]:
    """Residual of NN ``nn`` after ``onset`` minus the fault-free twin's (same seed, so the same
    sensor noise), in residual stds, steps ``onset .. onset + SHIFT_HORIZON - 1``:
    ``(n_seeds, SHIFT_HORIZON)``. Abstained steps (NaN) carry no information: 0."""
    window = slice(onset, onset + SHIFT_HORIZON)
    diff = rr.residuals[fault_rows, window, nn - 1] - rr.residuals[nominal_rows, window, nn - 1]
    return np.nan_to_num(diff / rr.std[nn - 1], nan=0.0)


# -- the analysis --------------------------------------------------------------------------
def scenario_names() -> tuple[list[str], list[str]]:
    sensor = [
        f"level{s}_bias_{m:g}sigma_t{t}"
        for s in (1, 2)
        for t in PAPER_BIAS_ONSETS
        for m in PAPER_BIAS_SIGMAS
    ]
    actuator = [
        f"{a}_stuck_at_{v}_t{t}" for a in PAPER_STUCK_ACTUATORS for v, t in ACTUATOR_COLUMNS
    ]
    return sensor, actuator


def paper_time(name: str) -> Any:
    """messai2005's entry for scenario ``name``: per NN for actuators, one value for biases."""
    if name.startswith("level"):
        tank = int(name[5])
        size = float(name.split("_")[2].removesuffix("sigma"))
        onset = int(name.rsplit("_t", 1)[1])
        return PAPER_SENSOR[tank][onset][PAPER_BIAS_SIGMAS.index(size)]
    act, _, _, value, onset = name.split("_")
    col = ACTUATOR_COLUMNS.index((int(value), int(onset[1:])))
    return {nn: PAPER_ACTUATOR[act][nn][col] for nn in (1, 2)}


def analyse(args: Args) -> dict[str, Any]:
    weights = Path(args.weights_dir)
    detectors = {li: NNARXDetector(weights / MODEL_FILES[li]) for li in ("own", "both")}
    log = json.loads((weights / LOG_FILE).read_text())
    seeds = list(range(args.n_seeds))
    sensor_names, actuator_names = scenario_names()
    names = ["nominal", *sensor_names, *actuator_names]
    rows = [(n, s) for n in names for s in seeds]
    row_index = {row: i for i, row in enumerate(rows)}
    obs, catalogue = simulate_scenarios([n for n, _ in rows], [s for _, s in rows], args.progress)
    threshold_run = simulate(THRESHOLD)
    validation_run = simulate(VALIDATION)
    readings = {
        r.key: ReadingResiduals(r, detectors[r.level_inputs], obs, threshold_run, args.progress)
        for r in READINGS
    }
    nominal_rows = [row_index[("nominal", s)] for s in seeds]

    # The readings' fault-free behaviour: firing rates, and the free-run fit to the validation
    # run (after its start from h = 1 m, which the identification run never visits).
    fault_free: dict[str, Any] = {}
    for key, rr in readings.items():
        det = rr.detector
        if rr.reading.free_run:
            val = det.simulated_residuals(validation_run)[VALIDATION_SKIP_S:]
        else:
            val = det.residuals(validation_run)[VALIDATION_SKIP_S:]
        fault_free[key] = {
            "thresholds_m": {"low": rr.thresholds.low, "high": rr.thresholds.high},
            "threshold_run_residual_std_m": rr.std,
            "threshold_run_lag1_autocorrelation": rr.lag1,
            "validation_after_300_rms_m": np.sqrt(np.nanmean(val**2, axis=0)),
            "nominal_firing_rate": rr.fires[nominal_rows, ZONE.t_on : ZONE.t_hor + 1].mean(
                axis=(0, 1)
            ),
            "nominal_mean_residual_in_std": np.nanmean(
                rr.residuals[nominal_rows, ZONE.t_on :], axis=(0, 1)
            )
            / rr.std,
        }

    # Per scenario: the detector's indices (main reading) and every reading's NN summaries.
    main = readings[MAIN.key]
    scenarios: dict[str, Any] = {}
    for name in names:
        scenario = catalogue.scenario(name)
        idx_rows = []
        for s in seeds:
            i = row_index[(name, s)]
            actions = main.detector.episode_actions(obs[i])
            idx_rows.append(
                {
                    k: v.item()
                    for k, v in episode_indices(
                        actions, scenario.fault_class, scenario.truth_onset_step, ZONE
                    ).items()
                }
            )
        summary: dict[str, Any] = {
            "fault_class": scenario.fault_class,
            "r_fd_mean": float(np.nanmean([i["r_fd"] for i in idx_rows])),
        }
        if name == "nominal":
            summary["abstained_mean"] = float(
                np.mean(np.isnan(main.residuals[nominal_rows, ZONE.t_on : ZONE.t_hor + 1, 0]))
            )
            scenarios[name] = summary
            continue
        onset = scenario.truth_onset_step
        fault_rows = [row_index[(name, s)] for s in seeds]
        summary.update(
            {
                "paper": paper_time(name),
                "first_alarm_median_s": median_or_nan([i["first_alarm"] for i in idx_rows]),
                "t_dt_median_s": median_or_nan([i["t_dt"] for i in idx_rows]),
                "detected_share": float(np.mean([i["detected"] for i in idx_rows])),
                "pre_onset_alarm_share": float(np.mean([i["r_fd"] > 0 for i in idx_rows])),
                "r_td_mean": float(np.mean([i["r_td"] for i in idx_rows])),
                "r_ti_mean": float(np.nanmean([i["r_ti"] for i in idx_rows]))
                if any(not math.isnan(i["r_ti"]) for i in idx_rows)
                else math.nan,
                "abstained_post_onset_mean": float(
                    np.mean(np.isnan(main.residuals[fault_rows, onset : ZONE.t_hor + 1, 0]))
                ),
                "startup_mode_at_onset_share": float(
                    np.mean(startup_mode(obs[nominal_rows, onset]))
                ),
                "readings": {},
            }
        )
        for key, rr in readings.items():
            per_seed = [reading_row_summary(rr, i, onset) for i in fault_rows]
            out: dict[str, Any] = {}
            for nn in ("nn1", "nn2"):
                crossings = [p[nn]["first_crossing_s"] for p in per_seed]
                out[nn] = {
                    "first_crossing_seed0_s": crossings[0],
                    "first_crossing_median_s": median_or_nan(crossings),
                    "first_crossings_s": crossings,
                    "pre_onset_fired_share": float(
                        np.mean([p[nn]["pre_onset_fired"] for p in per_seed])
                    ),
                    "post_onset_rate_mean": float(
                        np.mean([p[nn]["post_onset_rate"] for p in per_seed])
                    ),
                    "steady_shift_mean": float(
                        np.mean([p[nn]["steady_shift_in_std"] for p in per_seed])
                    ),
                }
                paper = (
                    summary["paper"] if name.startswith("level") else summary["paper"][int(nn[2])]
                )
                if isinstance(paper, int):
                    out[nn]["within_paper_time_share"] = float(
                        np.mean([c + OFFSET_S <= paper for c in crossings])
                    )
            if name.startswith("level"):
                nn = int(name[5])
                shift = paired_shift(rr, fault_rows, nominal_rows, onset, nn)
                out["paired_shift_mean"] = shift.mean(axis=0)
                out["information_per_step_nats"] = (shift**2).mean(axis=0) / 2.0
            summary["readings"][key] = out
        scenarios[name] = summary

    twin_crossings = {
        (nn, onset): [first_crossing(main.fires[i, :, nn - 1], onset) for i in nominal_rows]
        for nn in (1, 2)
        for onset in PAPER_STUCK_ONSETS
    }
    sequential = sequential_test(scenarios)
    actuator_info = actuator_information(obs, row_index, seeds)
    return {
        "args": {"n_seeds": args.n_seeds},
        "env_id": ENV_ID,
        "seeds": seeds,
        "zone": {"t_on": ZONE.t_on, "t_hor": ZONE.t_hor},
        "constants": constants(),
        "plant": {
            "pipe_section_m2": PLANT_PARAMETERS.pipe_section_m2,
            "level_noise_std_m": NOISE_STD_M,
            "sample_period_s": SAMPLE_PERIOD_S,
            "paper_sensor_fault_initial_level_m": PAPER_SENSOR_RUN_LEVEL_M,
            "initial_level_m": list(PLANT_PARAMETERS.initial_level_m),
        },
        "training": log,
        "training_convergence": training_convergence(log),
        "training_run": read_training_run(weights),
        "fault_free": fault_free,
        "scenarios": scenarios,
        "class_names": list(catalogue.class_names),
        "sequential_test": sequential,
        "actuator_information": actuator_info,
        "headline": headline(scenarios, fault_free[MAIN.key], sequential["data"], actuator_info),
        "oddities": oddities(scenarios, twin_crossings),
        "readings": {r.key: r.label for r in READINGS},
    }


def constants() -> dict[str, Any]:
    """The method's constants the report's text states, carried by the JSON so that every
    number of the text comes from it (``tests/test_report_provenance.py``)."""
    return {
        "false_alarm": FALSE_ALARM,
        "offset_s": OFFSET_S,
        "transient_steps": TRANSIENT_STEPS,
        "shift_horizon": SHIFT_HORIZON,
        "reliable_probability": RELIABLE_PROBABILITY,
        "aggregate_probability": AGGREGATE_PROBABILITY,
        "paper_lm_iterations": PAPER_LM_ITERATIONS,
        "episode_steps": EPISODE_STEPS,
        "obs": {"n_a": OBS_N_A, "n_b": OBS_N_B, "n_hidden": OBS_N_HIDDEN},
        "lorden_arl0_steps": 1.0 / FALSE_ALARM,
        "lorden_log_arl0_nats": math.log(1.0 / FALSE_ALARM),
        "threshold_quantiles": [FALSE_ALARM / 2, 1.0 - FALSE_ALARM / 2],
        "headline": {
            "paper_resolution_s": PAPER_RESOLUTION_S,
            "response_factor": RESPONSE_FACTOR,
            "spread_quantiles": list(SPREAD_QUANTILES),
            "fd_share": FD_SHARE,
        },
        "validation_skip_s": VALIDATION_SKIP_S,
        "structure": {
            "bias_sigmas": list(PAPER_BIAS_SIGMAS),
            "bias_onsets": list(PAPER_BIAS_ONSETS),
            "stuck_onsets": list(PAPER_STUCK_ONSETS),
            "blocked_values": sorted({v for v, _ in ACTUATOR_COLUMNS}),
            "tanks": [1, 2],
        },
        "n_paper_scenarios": sum(len(names) for names in scenario_names()),
    }


def training_convergence(log: dict[str, Any]) -> dict[str, Any]:
    """What the training log says about convergence, per reading and tank: the kept start's
    training RMS at :data:`CHECKPOINTS` and at the end, its relative decrease over the last
    half and the last tenth of the iterations, and how every start stopped (the LM stop
    criterion, ``baselines.common.lm``: ``tolerance`` means converged by that criterion,
    ``max_iter`` that the budget ended first)."""
    out: dict[str, Any] = {}
    for li, reading in log["readings"].items():
        for t, entry in reading["tanks"].items():
            starts = entry["starts"]
            kept = min(starts, key=lambda s: s["validation_rms_m"])
            hist = kept["train_rms_history_m"]
            n = len(hist) - 1  # hist[0] is the start, hist[i] after i iterations
            half, tenth = hist[n - n // 2], hist[n - n // 10]
            stops = sorted({s["stop_reason"] for s in starts})
            out[f"{li}/{t}"] = {
                "n_starts": len(starts),
                "validation_rms_sorted_m": sorted(s["validation_rms_m"] for s in starts),
                "iterations": n,
                "checkpoints": [[i, hist[i]] for i in CHECKPOINTS if i < len(hist)],
                "final_train_rms_m": hist[-1],
                "stop_reason_kept": kept["stop_reason"],
                "stop_reasons": {r: sum(s["stop_reason"] == r for s in starts) for r in stops},
                "last_half_from_iteration": n - n // 2,
                "last_half_relative_decrease": 1.0 - hist[-1] / half,
                "last_tenth_from_iteration": n - n // 10,
                "last_tenth_relative_decrease": 1.0 - hist[-1] / tenth,
            }
    return {"nets": out, "n_nets": len(out)}


def data_information_nats(size_sigma: float, n_steps: int) -> float:
    """Kullback-Leibler divergence (nats) a bias of ``size_sigma`` noise stds puts into
    ``n_steps`` level readings when the true level is known: the readings are the level plus
    i.i.d. Gaussian noise, so each step carries ``size_sigma**2 / 2`` and the steps add. Any
    test on the data knows less than this (it must estimate the level), so the bound it gives
    holds for every detector, whatever its residual."""
    return n_steps * size_sigma**2 / 2.0


def verdict(best: float, joint: float) -> str:
    """The verdict on the paper's cells of one bias size, from the best and the product of the
    cells' detection-probability bounds (see :data:`RELIABLE_PROBABILITY`)."""
    if best < RELIABLE_PROBABILITY:
        return "no cell reliable"
    if joint < AGGREGATE_PROBABILITY:
        return "cells possible, not all together"
    return "possible"


def data_level(scenarios: dict[str, Any]) -> dict[str, Any]:
    """Per bias size: the detection-probability bound of each timed paper cell with the level
    perfectly known (:func:`data_information_nats`; what no test on the data can beat), the
    best and the product over the cells, and the verdict."""
    out: dict[str, Any] = {}
    for m in PAPER_BIAS_SIGMAS:
        cells = []
        for tank in (1, 2):
            for onset in PAPER_BIAS_ONSETS:
                paper = scenarios[f"level{tank}_bias_{m:g}sigma_t{onset}"]["paper"]
                if not isinstance(paper, int):
                    continue
                info = data_information_nats(m, paper)
                cells.append(
                    {
                        "tank": tank,
                        "onset": onset,
                        "paper": paper,
                        "information_nats": info,
                        "detection_bound": detection_probability_bound(
                            info, window_false_alarm(paper)
                        ),
                        "paper_test_probability": paper_test_probability(m, paper),
                    }
                )
        best = max(c["detection_bound"] for c in cells)
        best_cell = max(cells, key=lambda c: c["detection_bound"])
        joint = float(np.prod([c["detection_bound"] for c in cells]))
        out[f"{m:g}sigma"] = {
            "cells": cells,
            "information_per_step_nats": m**2 / 2.0,
            "best_detection_bound": best,
            "best_paper_test_probability": max(c["paper_test_probability"] for c in cells),
            "best_cell_paper_s": best_cell["paper"],
            "joint_detection_bound": joint,
            "n_timed_cells": len(cells),
            "verdict": verdict(best, joint),
        }
    return out


def command_replay(
    samples: NDArray[np.floating], actuator: str, value: int, onset: int
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The true levels ``(B, T, 2)`` of fault runs ``samples`` ``(B, T, 8)`` under both
    hypotheses, from the runs' own commands (command replay).

    In paper mode the plant has no process noise and a known start, and the controller's
    commands are in the observation. Given the readings up to step ``k - 1``, the commands up
    to ``k - 1`` are therefore known, and so is the true level at ``k`` under either
    hypothesis: the plant's integrator (:meth:`TwoTanksPlant.integrate`) from the start with
    the commanded actuators (fault-free) or with ``actuator`` held at ``value`` from ``onset``
    on (the fault). Returns ``(faulty, fault_free, one_step)``: the faulty levels, the
    fault-free levels under the same commands, and the fault-free plant's one-step prediction
    from the *true faulty* level of the previous step (what a perfect one-step predictor fed
    the true levels would predict)."""
    plant = TwoTanksPlant(PLANT_PARAMETERS)
    x = np.asarray(samples, dtype=np.float64)
    n_rows, n_steps = x.shape[0], x.shape[1]
    physical = np.tile(np.array(list(plant.nominal_parameters().values())), (3 * n_rows, 1))
    column = ACTUATOR_NAMES.index(actuator)
    faulty = np.empty((n_rows, n_steps, 2))
    fault_free = np.empty_like(faulty)
    one_step = np.empty_like(faulty)
    faulty[:, 0] = fault_free[:, 0] = one_step[:, 0] = PLANT_PARAMETERS.initial_level_m
    for k in range(n_steps - 1):
        commanded = x[:, k, 2:]
        applied = commanded.copy()
        if k >= onset:
            applied[:, column] = float(value)
        nxt = plant.integrate(
            np.concatenate([faulty[:, k], fault_free[:, k], faulty[:, k]]),
            np.concatenate([applied, commanded, commanded]),
            physical,
        )
        faulty[:, k + 1], fault_free[:, k + 1], one_step[:, k + 1] = np.split(nxt, 3)
    return faulty, fault_free, one_step


_ERFC = np.frompyfunc(math.erfc, 1, 1)


def paper_test_firing(shift_in_sigma: NDArray[np.float64]) -> NDArray[np.float64]:
    """Per-step firing probability of the paper's test (a two-sided threshold at P =
    :data:`FALSE_ALARM` on a residual of the noise's std) when the residual's mean is shifted
    by ``shift_in_sigma`` noise stds: ``Phi(m - z) + Phi(-m - z)``."""
    z = NormalDist().inv_cdf(1.0 - FALSE_ALARM / 2.0)
    m = np.asarray(shift_in_sigma, dtype=np.float64)
    upper = np.asarray(_ERFC((z - m) / math.sqrt(2.0)), dtype=np.float64)
    lower = np.asarray(_ERFC((z + m) / math.sqrt(2.0)), dtype=np.float64)
    return 0.5 * (upper + lower)


def actuator_information(
    obs: NDArray[np.floating], row_index: dict[tuple[str, int], int], seeds: list[int]
) -> dict[str, Any]:
    """Per actuator scenario and NN: the information the fault puts into the readings within
    the paper's time (timed cells) or over the benchmark zone (ND and FD cells), from
    :func:`command_replay`, and the detection-probability bound it gives.

    * **data**: the readings are the true level plus i.i.d. Gaussian noise, so given the
      readings so far the fault shifts the next reading's mean by (faulty - fault-free level),
      and the Kullback-Leibler divergence of the whole record is the mean over the runs of the
      sum of ``|shift|^2 / (2 sigma^2)`` over both sensors (the chain rule). No test on the
      data beats the bound it gives; sensor clipping can only lower it.
    * **one-step**: the same with the shift a perfect one-step predictor sees (faulty level
      minus the fault-free plant's one-step prediction from the previous true level): the
      fault's effect within one sample, not its accumulation. A predictor fed noisy levels sees
      less, so this is an optimistic figure for a one-step residual, not a bound on it.
    """
    out: dict[str, Any] = {}
    for act in PAPER_STUCK_ACTUATORS:
        for value, onset in ACTUATOR_COLUMNS:
            name = f"{act}_stuck_at_{value}_t{onset}"
            rows = [row_index[(name, s)] for s in seeds]
            faulty, fault_free, one_step = command_replay(obs[rows], act, value, onset)
            shifts = {
                "data": (faulty - fault_free) / NOISE_STD_M,
                "one_step": (faulty - one_step) / NOISE_STD_M,
            }
            per_step = {level: shift**2 / 2.0 for level, shift in shifts.items()}
            # The paper's test on a perfect model's residual of each level, after the onset:
            # the simulation residual (reading - fault-free replay) and the one-step one.
            zone = slice(onset, ZONE.t_hor + 1)
            firing = {
                level: paper_test_firing(shift[:, zone]).mean(axis=(0, 1))
                for level, shift in shifts.items()
            }
            # Mean over the runs of the information summed from the onset: index j holds
            # steps onset .. onset + j, both sensors and each sensor alone.
            cumulative = {
                level: {
                    "both": per_step[level][:, onset:].sum(axis=2).cumsum(axis=1).mean(axis=0),
                    "own": [
                        per_step[level][:, onset:, i].cumsum(axis=1).mean(axis=0) for i in (0, 1)
                    ],
                }
                for level in per_step
            }
            replayed = obs[rows, :, :2] - faulty
            cells: dict[str, Any] = {
                "replay_reading_error_std_m": float(np.std(replayed)),
                "replay_reading_error_mean_m": float(np.mean(replayed)),
            }
            paper = paper_time(name)
            for nn in (1, 2):
                entry = paper[nn]
                if isinstance(entry, int):
                    n = entry  # steps onset .. onset + n - 1 (the paper counts from 1)
                    cell = {"steps": n, "window": "paper time"}
                else:
                    n = ZONE.t_hor + 1 - onset
                    cell = {"steps": n, "window": "zone"}
                for level in ("data", "one_step"):
                    info = float(cumulative[level]["both"][n - 1])
                    cell[f"{level}_information_nats"] = info
                    cell[f"{level}_own_level_information_nats"] = float(
                        cumulative[level]["own"][nn - 1][n - 1]
                    )
                    # Over the whole zone a per-step P alarms almost surely (alpha_n = 1 in
                    # floats): a bound only within a paper time.
                    cell[f"{level}_bound"] = (
                        detection_probability_bound(info, window_false_alarm(n))
                        if isinstance(entry, int)
                        else math.nan
                    )
                    cell[f"{level}_perfect_firing_rate"] = float(firing[level][nn - 1])
                # How far the fault moves the NN's own level from the fault-free replay, on
                # average over the steps from the onset to t_hor and the seeds (m).
                cell["mean_level_shift_m"] = float(
                    np.mean(np.abs(faulty - fault_free)[:, zone, nn - 1])
                )
                cell["window_false_alarm"] = window_false_alarm(n)
                cells[f"nn{nn}"] = cell
            out[name] = cells
    return out


def paper_test_probability(size_sigma: float, n_steps: int) -> float:
    """Probability that the paper's own test -- a per-step two-sided threshold at P =
    :data:`FALSE_ALARM` -- fires within ``n_steps`` steps on a residual that knows the true
    level (the reading's noise, shifted by a persistent bias of ``size_sigma`` noise stds):
    ``1 - (1 - p)^n`` with ``p`` the per-step firing probability (:func:`paper_test_firing`)."""
    p = float(paper_test_firing(np.array([size_sigma]))[0])
    return 1.0 - (1.0 - p) ** n_steps


def sequential_test(scenarios: dict[str, Any]) -> dict[str, Any]:
    """The information behind the sequential-test argument, per bias size: at the data level
    (:func:`data_level`) and, per reading, in the residual: the residual shift on the onset
    step, the information (nats) in the one-step transient and within the paper's time of each
    cell, the best detection probability any test on that residual at P = 1 % per step can
    have within that time, our measured share, and the verdict."""
    out: dict[str, Any] = {"data": data_level(scenarios)}
    for reading in READINGS:
        per_size: dict[str, Any] = {}
        for m in PAPER_BIAS_SIGMAS:
            cells = []
            for tank in (1, 2):
                for onset in PAPER_BIAS_ONSETS:
                    s = scenarios[f"level{tank}_bias_{m:g}sigma_t{onset}"]
                    r = s["readings"][reading.key]
                    info = np.asarray(r["information_per_step_nats"])
                    paper = s["paper"]
                    cell = {
                        "tank": tank,
                        "onset": onset,
                        "paper": paper,
                        "shift_onset_step": float(r["paired_shift_mean"][0]),
                        "information_transient_nats": float(info[:TRANSIENT_STEPS].sum()),
                    }
                    if isinstance(paper, int):
                        n = paper  # steps onset .. onset + paper - 1, with the +1 s offset
                        cell["information_within_paper_time_nats"] = float(info[:n].sum())
                        cell["window_false_alarm"] = window_false_alarm(n)
                        cell["detection_bound"] = detection_probability_bound(
                            cell["information_within_paper_time_nats"], window_false_alarm(n)
                        )
                        cell["measured_share"] = r[f"nn{tank}"]["within_paper_time_share"]
                    cells.append(cell)
            timed = [c for c in cells if "detection_bound" in c]
            best = max(c["detection_bound"] for c in timed)
            joint = float(np.prod([c["detection_bound"] for c in timed]))
            steady = [
                scenarios[f"level{t}_bias_{m:g}sigma_t{o}"]["readings"][reading.key][f"nn{t}"][
                    "steady_shift_mean"
                ]
                for t in (1, 2)
                for o in PAPER_BIAS_ONSETS
            ]
            per_size[f"{m:g}sigma"] = {
                "cells": cells,
                "shift_onset_step_mean": float(np.mean([c["shift_onset_step"] for c in cells])),
                "information_transient_nats_mean": float(
                    np.mean([c["information_transient_nats"] for c in cells])
                ),
                "best_detection_bound": best,
                "joint_detection_bound": joint,
                "n_timed_cells": len(timed),
                "verdict": verdict(best, joint),
                "measured_share_mean": float(np.mean([c["measured_share"] for c in timed])),
                "steady_shift_in_std_mean": float(np.mean(steady)),
                "lorden_bound_steady_steps": lorden_bound_steps(float(np.mean(steady))),
            }
        out[reading.key] = per_size
    return out


#: messai2005's table numbers of the actuator faults.
ACTUATOR_TABLES = {"P1": 4, "V1": 5, "V3": 6, "V4": 7}


def headline_cell(
    paper: Any,
    nn_summary: dict[str, Any],
    fault_free_rate: float,
    data_bound: float | None,
    actuator: bool = False,
) -> dict[str, Any]:
    """One paper cell against the detector's reading (NN summary of :func:`analyse`), with
    the verdict by the rules of :data:`PAPER_RESOLUTION_S` .. :data:`FD_SHARE`:

    * a time, bias fault: *reproduced* if our median first crossing + 1 s is within the
      paper's resolution of it; else *explained* if the data-level bound of the cell
      (``data_bound``) is below :data:`RELIABLE_PROBABILITY` (no test detects reliably within
      the paper's time, so its single run is no reproducible target); else *not reproduced*;
    * a time, actuator fault: *reproduced* if the residual responds to the fault (post-onset
      firing rate above :data:`RESPONSE_FACTOR` times the fault-free rate) and the paper's time
      lies inside the :data:`SPREAD_QUANTILES` of our seeds' first crossings + 1 s; else
      *explained* if the cell's data-level bound (command replay,
      :func:`actuator_information`) is below :data:`RELIABLE_PROBABILITY`, as for a bias;
    * ND: *reproduced* if the residual does not respond (its crossings are those of a fault-free
      run);
    * FD: *reproduced* if the NN fired before the onset in at least :data:`FD_SHARE` of the
      seeds.
    """
    rate = nn_summary["post_onset_rate_mean"]
    responds = rate > RESPONSE_FACTOR * fault_free_rate
    cell: dict[str, Any] = {
        "paper": paper,
        "post_onset_rate": rate,
        "fault_free_rate": fault_free_rate,
        "responds": bool(responds),
    }
    if paper == "FD":
        share = nn_summary["pre_onset_fired_share"]
        cell.update(
            kind="FD",
            pre_onset_fired_share=share,
            verdict="reproduced" if share >= FD_SHARE else "not reproduced",
        )
        return cell
    if paper == "ND":
        cell.update(kind="ND", verdict="not reproduced" if responds else "reproduced")
        return cell
    median = nn_summary["first_crossing_median_s"]
    ours = median + OFFSET_S if not math.isnan(median) else math.nan
    cell.update(kind="time", ours_median_s=ours)
    if data_bound is not None:
        cell["data_bound"] = data_bound
    if not actuator:  # a bias cell
        if not math.isnan(ours) and abs(ours - paper) <= PAPER_RESOLUTION_S:
            cell["verdict"] = "reproduced"
        elif data_bound is not None and data_bound < RELIABLE_PROBABILITY:
            cell["verdict"] = "explained"
        else:
            cell["verdict"] = "not reproduced"
        return cell
    finite = [c + OFFSET_S for c in nn_summary["first_crossings_s"] if not math.isnan(c)]
    low, high = (
        (float(np.quantile(finite, q)) for q in SPREAD_QUANTILES)
        if finite
        else (math.nan, math.nan)
    )
    cell.update(spread_s=[low, high])
    inside = bool(finite) and low <= paper <= high
    if responds and inside:
        cell["verdict"] = "reproduced"
    elif data_bound is not None and data_bound < RELIABLE_PROBABILITY:
        cell["verdict"] = "explained"
    else:
        cell["verdict"] = "not reproduced"
    return cell


def headline(
    scenarios: dict[str, Any],
    fault_free: dict[str, Any],
    data: dict[str, Any],
    actuator_info: dict[str, Any],
) -> dict[str, Any]:
    """The paper's Tables 2-7 row by row (a row of the paper's table: one onset of a bias, or
    one NN of an actuator), each cell with :func:`headline_cell`'s verdict, and the count of
    each verdict."""
    rates = fault_free["nominal_firing_rate"]
    rows = []
    for tank, table in ((1, 2), (2, 3)):
        for onset in PAPER_BIAS_ONSETS:
            cells = []
            for m in PAPER_BIAS_SIGMAS:
                s = scenarios[f"level{tank}_bias_{m:g}sigma_t{onset}"]
                data_cell = next(
                    (
                        c
                        for c in data[f"{m:g}sigma"]["cells"]
                        if c["tank"] == tank and c["onset"] == onset
                    ),
                    None,
                )
                bound = None if data_cell is None else data_cell["detection_bound"]
                cells.append(
                    {
                        "column": f"{m:g} sigma",
                        **headline_cell(
                            s["paper"],
                            s["readings"][MAIN.key][f"nn{tank}"],
                            float(rates[tank - 1]),
                            bound,
                        ),
                        **(
                            {}
                            if data_cell is None
                            else {"paper_test_probability": data_cell["paper_test_probability"]}
                        ),
                    }
                )
            rows.append(
                {
                    "table": table,
                    "fault": f"sensor {tank} bias",
                    "nn": tank,
                    "onset": onset,
                    "cells": cells,
                }
            )
    for act in PAPER_STUCK_ACTUATORS:
        for nn in (1, 2):
            cells = []
            for value, onset in ACTUATOR_COLUMNS:
                name = f"{act}_stuck_at_{value}_t{onset}"
                s = scenarios[name]
                info = actuator_info[name][f"nn{nn}"]
                cells.append(
                    {
                        "column": f"at {value}, t{onset}",
                        **headline_cell(
                            s["paper"][nn],
                            s["readings"][MAIN.key][f"nn{nn}"],
                            float(rates[nn - 1]),
                            info["data_bound"] if info["window"] == "paper time" else None,
                            actuator=True,
                        ),
                        "perfect_simulation_rate": info["data_perfect_firing_rate"],
                        "perfect_one_step_rate": info["one_step_perfect_firing_rate"],
                    }
                )
            rows.append(
                {
                    "table": ACTUATOR_TABLES[act],
                    "fault": f"{act} blocked",
                    "nn": nn,
                    "onset": None,
                    "cells": cells,
                }
            )
    verdicts = [c["verdict"] for r in rows for c in r["cells"]]
    return {
        "rows": rows,
        "n_cells": len(verdicts),
        "counts": {v: verdicts.count(v) for v in ("reproduced", "explained", "not reproduced")},
    }


def oddities(
    scenarios: dict[str, Any],
    twin_crossings: dict[tuple[int, int], list[float]],
) -> dict[str, Any]:
    """messai2005 gives identical times for blocked-at-0 and blocked-at-1 in several cells.
    Per actuator, NN and onset (main reading): the paper's entries, the share of seeds whose
    first crossings are identical for both blocking values, and the share of seeds whose
    crossings are identical AND equal to the fault-free twin's first crossing after the same
    instant (``twin_crossings[(nn, onset)]``, one per seed: a crossing neither fault caused)."""
    out: dict[str, Any] = {}
    for act in PAPER_STUCK_ACTUATORS:
        for nn in (1, 2):
            for onset in PAPER_STUCK_ONSETS:
                at = [scenarios[f"{act}_stuck_at_{v}_t{onset}"] for v in (0, 1)]
                c0, c1 = (a["readings"][MAIN.key][f"nn{nn}"]["first_crossings_s"] for a in at)
                twin = twin_crossings[(nn, onset)]
                same = [a == b for a, b in zip(c0, c1, strict=True)]
                chance = [a == b == t for a, b, t in zip(c0, c1, twin, strict=True)]
                out[f"{act}/NN{nn}/t{onset}"] = {
                    "actuator": act,
                    "nn": nn,
                    "onset": onset,
                    "paper": [at[0]["paper"][nn], at[1]["paper"][nn]],
                    "paper_identical": at[0]["paper"][nn] == at[1]["paper"][nn],
                    "identical_share": float(np.mean(same)),
                    "identical_fault_free_share": float(np.mean(chance)),
                    "startup_mode_at_onset_share": at[0]["startup_mode_at_onset_share"],
                }
    return out


# -- figures ---------------------------------------------------------------------------------
def figure_prediction(detector: NNARXDetector, runs: dict[str, np.ndarray], out: Path) -> None:
    t = np.arange(next(iter(runs.values())).shape[0])
    for tank in (1, 2):
        fig, axes = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
        for row, name in enumerate(("identification", "validation")):
            x = runs[name]
            r = detector.residuals(x)[:, tank - 1]
            ax = axes[2 * row]
            ax.plot(t, x[:, tank - 1], lw=0.5, color="0.5", label="measurement")
            ax.plot(t, x[:, tank - 1] - r, lw=0.7, color="C0", label="one-step prediction")
            ax.set_ylabel(f"h{tank} (m)")
            spec = {"identification": IDENTIFICATION, "validation": VALIDATION}[name]
            ax.set_title(f"NN{tank}, {name} set (h0 = {spec.initial_level_m[0]:g} m)", fontsize=9)
            ax.legend(fontsize=7, loc="upper right")
            axes[2 * row + 1].plot(t, r, lw=0.4, color="C3")
            axes[2 * row + 1].set_ylabel("residual (m)")
        axes[-1].set_xlabel("time (s)")
        fig.tight_layout()
        fig.savefig(out / f"nnarx_tank{tank}_prediction.png", dpi=110)
        plt.close(fig)


def figure_histograms(detector: NNARXDetector, runs: dict[str, np.ndarray], out: Path) -> None:
    fig, axes = plt.subplots(2, 3, figsize=(11, 5.5))
    for tank in (1, 2):
        for col, name in enumerate(("identification", "validation", "threshold")):
            r = detector.residuals(runs[name])[:, tank - 1]
            r = r[np.isfinite(r)]
            ax = axes[tank - 1, col]
            ax.hist(r, bins=80, range=(-6 * NOISE_STD_M, 6 * NOISE_STD_M), color="C0")
            for v in (detector.thresholds.low[tank - 1], detector.thresholds.high[tank - 1]):
                ax.axvline(v, color="C3", lw=0.8)
            ax.set_title(f"NN{tank}, {name} run: std {r.std():.4f} m", fontsize=9)
            ax.set_xlabel("residual (m)")
    fig.suptitle(
        "Fault-free residuals; red: thresholds (0.5 % / 99.5 % quantiles of the threshold run)",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(out / "nnarx_residual_histograms.png", dpi=110)
    plt.close(fig)


def figure_fig4(
    detector: NNARXDetector, name: str, seed: int, out: Path, zoom: tuple[int, int] | None = None
) -> None:
    obs, catalogue = simulate_scenarios([name], [seed], progress=False)
    x = obs[0]
    scenario = catalogue.scenario(name)
    r = detector.residuals(x)
    actions = detector.episode_actions(x)
    idx = episode_indices(actions, scenario.fault_class, scenario.truth_onset_step, ZONE)
    t = np.arange(x.shape[0])
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for j in (0, 1):
        ax = axes[j]
        ax.plot(t, r[:, j], lw=0.5, color="C0", label=f"r{j + 1} = h{j + 1} - NN{j + 1}")
        ax.axhline(detector.thresholds.low[j], color="C3", lw=0.8)
        ax.axhline(detector.thresholds.high[j], color="C3", lw=0.8, label="thresholds")
        ax.set_ylabel("residual (m)")
        ax.legend(fontsize=7, loc="upper right")
    ax = axes[2]
    ax.step(t, actions, where="post", lw=0.6, color="k", label="decision (class id)")
    ax.set_ylabel("action")
    ax.set_xlabel("time (s)")
    onset = scenario.truth_onset_step
    for a in axes:
        for v, style in ((ZONE.t_on, ":"), (onset, "--"), (ZONE.t_hor, ":")):
            a.axvline(v, color="C2", ls=style, lw=1.0)
        if zoom:
            a.set_xlim(*zoom)
    ymax = ax.get_ylim()[1]
    for v, label in ((ZONE.t_on, "t_on"), (onset, "t_from"), (ZONE.t_hor, "t_hor")):
        if not zoom or zoom[0] <= v <= zoom[1]:
            ax.text(v, ymax, label, fontsize=7, color="C2", va="bottom")
    first, tdt = idx["first_alarm"].item(), idx["t_dt"].item()
    axes[0].set_title(
        f"{name}, seed {seed}: true class {scenario.fault_class} "
        f"({catalogue.class_names[scenario.fault_class]}); first alarm {fmt(first)} s after "
        f"t_from, t_dt {fmt(tdt)} s",
        fontsize=9,
    )
    fig.tight_layout()
    suffix = "_zoom" if zoom else ""
    fig.savefig(out / f"nnarx_fig4_{name}{suffix}.png", dpi=110)
    plt.close(fig)


#: The Fig. 4-style plots the report draws: (scenario, seed, zoom).
FIG4 = (
    ("V3_stuck_at_0_t300", 0, None),
    ("P1_stuck_at_1_t300", 0, None),
    ("level1_bias_3sigma_t1000", 0, (950, 1100)),
)


# -- Markdown --------------------------------------------------------------------------------
def fmt(value: Any, digits: int = 0) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "ND"
    return f"{value:.{digits}f}" if isinstance(value, float) else str(value)


def bound_text(value: float | None) -> str:
    """A detection-probability bound, '-' where there is none (a window over the zone)."""
    if value is None or math.isnan(value):
        return "-"
    return f"{value:.3f}"


def pct(value: float | None, digits: int = 1) -> str:
    return "-" if value is None or math.isnan(value) else f"{100 * value:.{digits}f} %"


def plus_offset(value: float | None, digits: int = 0, offset: float = OFFSET_S) -> str:
    """A first crossing (0 = the onset step) on the paper's scale (+ ``offset`` s)."""
    return "ND" if value is None or math.isnan(value) else f"{value + offset:.{digits}f}"


#: What the verdicts of :func:`verdict` mean, in the text.
VERDICT_TEXT = {
    "no cell reliable": "no test {on} detects any of the paper's cells within its time with "
    "probability {reliable} or more",
    "cells possible, not all together": "a single cell is possible, but all {n} cells within their "
    "times together have probability below {aggregate} "
    "(independent runs)",
    "possible": "the paper's times are possible {on}",
}


def verdict_text(key: str, n: int | str, c: dict[str, Any], on: str) -> str:
    """The sentence for verdict ``key`` over ``n`` cells, ``on`` the data or a residual."""
    return VERDICT_TEXT[key].format(
        n=n,
        on=on,
        reliable=pct(c["reliable_probability"], 0),
        aggregate=pct(c["aggregate_probability"], 0),
    )


def bound_markdown(result: dict[str, Any]) -> list[str]:
    """The bias section: the detection-probability bound at the data level (the level known)
    and in each reading's residual, Lorden's delay as the order of magnitude it is, and the
    verdict per size where it holds."""
    c, seq, labels = result["constants"], result["sequential_test"], result["readings"]
    transient = c["transient_steps"]
    lines = [
        "## Sensor biases: what the data, and our residual, allow within the paper's times\n",
        "**Data level.** With the true level known, a bias of m sigma shifts each reading "
        "by m noise stds; the readings are the level plus i.i.d. Gaussian noise, so the "
        "bias carries m^2 / 2 nats per step, and n m^2 / 2 within a paper time of n s (the "
        "onset step and the n - 1 after it, given the +1 s offset). Any test whose "
        "false-alarm probability over those n steps is alpha_n = 1 - (1 - P)^n detects "
        "with probability at most beta, the largest beta with d(beta || alpha_n) <= that "
        "information (data-processing inequality, "
        "`baselines.common.reporting.detection_probability_bound`). A test that must "
        "estimate the level knows less, and the controller's commands are functions of "
        "the readings, so this bounds every detector, whatever its residual. Verdicts "
        "(here and per residual below): "
        + "; ".join(
            f"'{k}': {verdict_text(k, 'the', c, 'on the data (or residual)')}" for k in VERDICT_TEXT
        )
        + ".\n",
        "| bias | information per step (nats) | timed paper cells | best bound over the "
        "cells | its paper time (s) | product of the cells' bounds | verdict | the "
        "paper's per-step test, level known: best cell |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for size, q in seq["data"].items():
        lines.append(
            f"| {size.replace('sigma', ' sigma')} | {q['information_per_step_nats']:.3f}"
            f" | {q['n_timed_cells']} | {q['best_detection_bound']:.3f} | "
            f"{q['best_cell_paper_s']} | {q['joint_detection_bound']:.2e} | "
            f"{q['verdict']} | {q['best_paper_test_probability']:.3f} |"
        )
    lines += [
        "",
        "**The paper's own test.** The bound holds for any test, including one that pools "
        "the steps after the onset, which a per-step test does not. The last column is the "
        "probability that the paper's detector, a per-step two-sided threshold at P = "
        f"{pct(c['false_alarm'], 0)}, fires within the paper's time on a residual that "
        "knows the true level (the reading's own noise, shifted by the bias from the onset "
        "on): 1 - (1 - p)^n with p the per-step exceedance "
        "(`baselines.nnarx.report.paper_test_probability`). It is what a perfect model "
        "gives under the paper's definition, and it is below the bound: "
        + "; ".join(
            f"{size.replace('sigma', ' sigma')} {q['best_paper_test_probability']:.2f} "
            f"against {q['best_detection_bound']:.2f}"
            for size, q in seq["data"].items()
            if q["best_detection_bound"] < 1.0
        )
        + ".\n",
        "**Residual level.** The information the fault puts into each reading's "
        "residual: the paired shift (fault run minus its fault-free twin, same seed and so "
        f"the same noise, in residual stds) over the first {c['shift_horizon']} steps after "
        "the onset, shift^2 / 2 nats per step, summed over the paper's time and put "
        "through the same bound. The one-step predictor sees the bias as a transient: from "
        f"t_from + {transient} on the biased level is in the regressor and the prediction "
        "follows it. Summing per-step divergences assumes independent residual steps, "
        "which a one-step residual is not (lag-1 autocorrelation in the thresholds "
        "section), so this bound is approximate. Lorden's ln(ARL0) / KL (ARL0 = 1 / P = "
        f"{c['lorden_arl0_steps']:.0f} steps, ln ARL0 = {c['lorden_log_arl0_nats']:.1f} "
        "nats) is the worst-case mean delay of the best sequential test for a persistent "
        "shift of independent residuals asymptotically, as ARL0 grows; at this ARL0 and "
        "with correlated residuals it is an order of magnitude, not a bound.\n",
    ]
    for key, label in labels.items():
        lines += [
            f"Reading `{key}` ({label}):\n",
            "| bias | shift on the onset step (residual stds) | information in the "
            f"transient (first {transient} steps, nats) | steady shift (residual stds) | "
            "Lorden's asymptotic delay for the steady shift (steps) | best bound over the "
            "cells | product of the cells' bounds | measured share within the paper's "
            "time (mean) | verdict |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for size, q in seq[key].items():
            lines.append(
                f"| {size.replace('sigma', ' sigma')} | "
                f"{q['shift_onset_step_mean']:.2f} | "
                f"{q['information_transient_nats_mean']:.2f} | "
                f"{q['steady_shift_in_std_mean']:+.3f} | "
                f"{fmt(q['lorden_bound_steady_steps'])} | "
                f"{q['best_detection_bound']:.3f} | {q['joint_detection_bound']:.2e} | "
                f"{pct(q['measured_share_mean'])} | {q['verdict']} |"
            )
        lines.append("")
    main = seq[next(iter(labels))]
    lines.append("Per size, for the detector's reading:\n")
    for size, q in seq["data"].items():
        r = main[size]
        lines.append(
            f"* {size.replace('sigma', ' sigma')}: on the data, "
            f"{verdict_text(q['verdict'], q['n_timed_cells'], c, 'on the data')} (best "
            f"cell {q['best_detection_bound']:.2f} within {q['best_cell_paper_s']} s); "
            "on our residual, "
            f"{verdict_text(r['verdict'], r['n_timed_cells'], c, 'on this residual')} "
            f"(best cell {r['best_detection_bound']:.2f}); measured share within the "
            "paper's "
            f"time {pct(r['measured_share_mean'])}."
        )
    lost = [
        s.replace("sigma", " sigma")
        for s, q in seq["data"].items()
        if main[s]["best_detection_bound"] < q["best_detection_bound"]
    ]
    if lost:
        lines.append(
            f"\nFor {', '.join(lost)} our residual's bound is below the data's: the "
            "one-step predictor keeps only the transient of the bias (steady shift "
            "column), so a detector on this residual cannot reach what the data allow."
        )
    lines.append("")
    return lines


def verdict_words(cell: dict[str, Any]) -> str:
    """A headline cell's verdict, with the measured reason where it is not 'reproduced'."""
    v = cell["verdict"]
    if v == "explained":
        return f"explained (bound {cell['data_bound']:.2f})"
    if v == "not reproduced" and "paper_test_probability" in cell:
        return (
            f"not reproduced (data bound {cell['data_bound']:.2f}; the paper's test with the "
            f"level known {cell['paper_test_probability']:.2f})"
        )
    if v == "not reproduced" and cell["kind"] == "time" and "spread_s" in cell:
        perfect = (
            f"a perfect model fires {pct(cell['perfect_one_step_rate'])} one-step, "
            f"{pct(cell['perfect_simulation_rate'])} simulating"
        )
        if not cell["responds"]:
            return f"not reproduced (no response; {perfect})"
        return f"not reproduced (outside our spread; {perfect})"
    if v == "not reproduced" and cell["kind"] == "ND":
        return (
            f"not reproduced (responds; a perfect model fires "
            f"{pct(cell['perfect_one_step_rate'])} one-step, "
            f"{pct(cell['perfect_simulation_rate'])} simulating)"
        )
    return v


def ours_words(cell: dict[str, Any]) -> str:
    """A headline cell's measured value: the median first crossing + 1 s for a time, the
    post-onset firing rate for ND, the pre-onset firing share for FD."""
    if cell["kind"] == "FD":
        return f"fired before onset {pct(cell['pre_onset_fired_share'])}"
    if cell["kind"] == "ND":
        return f"rate {pct(cell['post_onset_rate'])} (fault-free {pct(cell['fault_free_rate'])})"
    out = fmt(cell["ours_median_s"], 1)
    if "spread_s" in cell:
        out += f" [{fmt(cell['spread_s'][0], 1)}, {fmt(cell['spread_s'][1], 1)}]"
        if not cell["responds"]:
            out += f", rate {pct(cell['post_onset_rate'])}"
    return out


def headline_markdown(result: dict[str, Any]) -> list[str]:
    """The headline table: each row of the paper's Tables 2-7 beside ours, with the verdicts
    and the rules they follow."""
    h, c = result["headline"], result["constants"]
    hc = c["headline"]
    q = hc["spread_quantiles"]
    lines = [
        "## Headline: the paper's cells against ours\n",
        "Detector reading `one_step_own`, first crossing + 1 s of that table's NN (the "
        "paper's scale), statistics over the seeds as defined below. Rules: a bias time is "
        f"**reproduced** when our median is within {hc['paper_resolution_s']} s of the "
        "paper's (its resolution: whole seconds), **explained** when it is not but no test "
        "on the data can detect within the paper's time with probability "
        f"{pct(c['reliable_probability'], 0)} or more (the data-level bound printed, section "
        "'Sensor biases'; the paper's single run is then no reproducible target), "
        "otherwise **not reproduced**. An actuator time is reproduced when the residual "
        f"responds to the fault (post-onset firing rate above {hc['response_factor']:g} "
        "times its fault-free rate) and the paper's time lies inside our seeds' "
        f"{100 * q[0]:.0f}-{100 * q[1]:.0f} % quantiles (shown in brackets), and "
        "explained by the same data-level rule as a bias (its bound from the command "
        "replay, section 'Blocked actuators: what the data allow'). Beside an actuator "
        "cell not reproduced: the firing rates of the paper's test with a perfect one-step "
        "model and with a perfect simulator (same section); beside a bias cell not "
        "reproduced: its data bound and the paper's test with the level known. 'ND' is "
        "reproduced when the residual does not respond (the rate beside it), 'FD' when "
        f"the NN fired before the onset in at least {pct(hc['fd_share'], 0)} of the seeds.\n",
        "| paper table, row | columns | paper | ours | verdict |",
        "|---|---|---|---|---|",
    ]
    for row in h["rows"]:
        where = (
            f"Table {row['table']}: {row['fault']}, NN{row['nn']}, onset {row['onset']} s"
            if row["onset"] is not None
            else f"Table {row['table']}: {row['fault']}, NN{row['nn']}"
        )
        cells = row["cells"]
        lines.append(
            f"| {where} | "
            + " / ".join(x["column"] for x in cells)
            + " | "
            + " / ".join(str(x["paper"]) for x in cells)
            + " | "
            + " / ".join(ours_words(x) for x in cells)
            + " | "
            + " / ".join(verdict_words(x) for x in cells)
            + " |"
        )
    n = h["counts"]
    lines.append(
        f"\nOf the {h['n_cells']} cells: {n['reproduced']} reproduced, "
        f"{n['explained']} explained, {n['not reproduced']} not reproduced.\n"
    )
    return lines


def title_markdown(result: dict[str, Any], wall_s: float) -> list[str]:
    """The title, where the report comes from and its wall time."""
    run = result["training_run"]
    lines: list[str] = []
    add = lines.append
    add(f"# messai2005 reproduction: NNARX residual detector on {result['env_id']}\n")
    add(
        "Generated by `python -m baselines.nnarx.report` (or `python -m baselines.report`) from "
        "the committed paper-mode weights (`baselines/nnarx/weights/paper/`; "
        f"`{run['command']}` retrains them bit for bit in {run['train_wall_s']:.0f} s wall time "
        f"on a shared {run['machine']['cpu_count']}-core machine, `training_run.json`). Do not "
        "edit by hand.\n"
    )
    add(wall_time_line(wall_s, "this report") + "\n")
    return lines


def setup_markdown(result: dict[str, Any]) -> list[str]:
    """## Setup: the plant, the training data, the models, the detector, the fault runs."""
    log = result["training"]
    c = result["constants"]
    false_alarm = c["false_alarm"]
    n_seeds = result["args"]["n_seeds"]
    a = log["args"]
    d = log["data"]
    own = log["readings"]["own"]
    labels = result["readings"]
    plant = result["plant"]
    h0_fault = "({:g}, {:g})".format(*plant["initial_level_m"])
    lines: list[str] = []
    add = lines.append
    add("## Setup\n")
    add(
        f"* Plant: `{result['env_id']}` (messai2005's fixed plant: A = "
        f"{plant['pipe_section_m2']:g} m^2, level noise sigma = {plant['level_noise_std_m']:g} m,"
        f" {plant['sample_period_s']:g} s sampling, Table 1 controller with the documented "
        "swap of two cells; observations equal `TwoTanks-Fault-v0`'s bit for bit)."
    )
    h0 = {
        role: "h1 = h2 = {:g} m".format(*d[role]["initial_level_m"])
        for role in ("identification", "validation", "threshold")
    }
    add(
        f"* Training data (fault-free, action 0): identification run seed "
        f"{d['identification']['seed']} from {h0['identification']}, validation run seed "
        f"{d['validation']['seed']} from {h0['validation']}, threshold run seed "
        f"{d['threshold']['seed']} from {h0['threshold']}; {a['n_samples']} samples each."
    )
    add(
        f"* Models, two readings of the paper's 'twenty-one input neurons that receive the last "
        "three outputs of the sensors as well as last three state of the valves': per tank a "
        f"{own['n_in']}-{own['n_hidden']}-1 net on that tank's own level (three lags) and the "
        "six actuator commands (three lags each), the paper's count, and a "
        f"{log['readings']['both']['n_in']}-{own['n_hidden']}-1 net on both levels (NN1 cannot "
        "see h2, which drives the V3 and V4 flows). Delay n_k = one step (the commands "
        "observed at step k act on k..k+1), tanh hidden units, linear output; "
        f"Levenberg-Marquardt from {a['n_inits']} random starts, at most {a['max_iter']} "
        f"iterations each (the paper: {c['paper_lm_iterations']}; see below), best start by "
        f"validation RMS. Training seed {a['seed']}."
    )
    add(
        "* Two readings of how the nets are used ('used in order to simulate the system "
        "behaviour', §IV.C): one-step predictors fed the measured levels (the detector), and "
        "free-running simulators fed their own level predictions from the fault runs' start "
        f"h = {h0_fault} m (thresholds refitted the same way on the threshold run). Four "
        "readings in all: " + "; ".join(f"`{k}` = {v}" for k, v in labels.items()) + "."
    )
    qlo, qhi = c["threshold_quantiles"]
    add(
        f"* Detector (reading `one_step_own`): r_i(k) = h_i(k) - NN_i(k); r_i fires outside its "
        f"[{pct(qlo)}, {pct(qhi)}] fault-free quantiles (threshold run), i.e. P = "
        f"{pct(false_alarm, 0)} per step per residual. Class: NN1 only -> `level1_bias`, NN2 "
        "only -> `level2_bias`, both -> `V3_stuck_at_0` if V3 was commanded open at the "
        "previous step, else `V3_stuck_at_1`."
    )
    add(
        f"* Fault runs: the {c['n_paper_scenarios']} scenarios of Tables 2-7 "
        "(`fdi_gym.faults.two_tanks.PAPER_SCENARIOS`) and `nominal`, each with env seeds "
        f"{result['seeds'][0]}..{result['seeds'][-1]} ({n_seeds} episodes per scenario; the "
        f"same seeds for every scenario), {c['episode_steps']} steps, benchmark zone t_on = "
        f"{result['zone']['t_on']} .. t_hor = {result['zone']['t_hor']}.\n"
    )
    return lines


def metric_definitions_markdown(result: dict[str, Any]) -> list[str]:
    """## Metric definitions."""
    c = result["constants"]
    offset = c["offset_s"]
    lines: list[str] = []
    add = lines.append
    add("## Metric definitions\n")
    add(
        '* **first crossing + 1 s** (our reading of the paper\'s "detection time", on the '
        "paper's scale): the steps from the onset t_from to the first step k >= t_from at "
        "which that NN's residual is outside its thresholds, plus the paper's count from 1: "
        f"its smallest entry is one second where ours would be zero (the onset step itself), "
        f"so we add {offset} s. ND: no crossing before t_hor."
    )
    add(
        "* **share within the paper's time**: share of seeds whose first crossing + 1 s is at "
        "most the paper's entry."
    )
    add(
        "* **first alarm** (`fdi_gym.metrics`, counted from zero): the detector's decision "
        "(either residual), any class. **t_dt**: from t_from to the start of the *permanent* "
        "alarm (the final alarm-on run lasting to t_hor); ND if the alarm is off at t_hor."
    )
    add(
        "* **r_fd**: share of alarm-on steps in [t_on, t_from) (whole zone for nominal runs); "
        "**r_td**: share of alarm-on steps in [t_from, t_hor]; **r_ti**: share of the "
        "alarm-on steps after the onset with the right class."
    )
    add(
        "* **pre-onset fired**: share of episodes in which that NN fired at least once in "
        "[t_on, t_from) -- what the paper may have called FD (false detection).\n"
    )
    return lines


def training_markdown(result: dict[str, Any]) -> list[str]:
    """## Identification and validation error against the noise level, and the LM budget."""
    log = result["training"]
    run = result["training_run"]
    c = result["constants"]
    a = log["args"]
    own = log["readings"]["own"]
    plant = result["plant"]
    lines: list[str] = []
    add = lines.append
    add("## Identification and validation error against the noise level\n")
    add(
        f"sigma = {plant['level_noise_std_m']:g} m is the sensor noise. A one-step predictor "
        "from noisy past levels cannot beat sigma * sqrt(1 + sum (d yhat / d y_j(k-i))^2) over "
        "its level inputs (its own target's noise plus the noise it propagates; sensitivities "
        f"averaged over the validation set). 'after {c['validation_skip_s']} s' leaves out the "
        "validation run's start, a region the identification run never visits.\n"
    )
    add(
        "| inputs | model | train RMS (m) | validation RMS (m) | validation after "
        f"{c['validation_skip_s']} s (m) | threshold-run residual std (m) | noise-limited "
        "bound (m) |"
    )
    add("|---|---|---|---|---|---|---|")
    for li, reading in log["readings"].items():
        for t in ("1", "2"):
            e = reading["tanks"][t]
            add(
                f"| {li} ({reading['n_in']}) | NN{t} | {e['train_rms_m']:.5f} | "
                f"{e['validation_rms_m']:.5f} | {e['validation_rms_after_300_m']:.5f} | "
                f"{e['threshold_run_residual_std_m']:.5f} | {e['ideal_residual_std_m']:.5f} |"
            )
    add("")
    conv = result["training_convergence"]["nets"]
    for t in ("1", "2"):
        e = conv[f"own/{t}"]
        vals = e["validation_rms_sorted_m"]
        add(
            f"NN{t} (own level): validation RMS over the {e['n_starts']} starts: best "
            f"{vals[0]:.5f}, median {vals[len(vals) // 2]:.5f}, worst {vals[-1]:.5f} m. Training "
            "RMS of the kept start after "
            + ", ".join(f"{i} iterations: {v:.6f}" for i, v in e["checkpoints"])
            + f"; final {e['final_train_rms_m']:.6f} m (stop: {e['stop_reason_kept']}); it fell "
            f"by {pct(e['last_half_relative_decrease'], 2)} from iteration "
            f"{e['last_half_from_iteration']} to {e['iterations']} and by "
            f"{pct(e['last_tenth_relative_decrease'], 2)} from iteration "
            f"{e['last_tenth_from_iteration']}."
        )
    lm = run["timings"]
    stops = sorted({r for e in conv.values() for r in e["stop_reasons"]})
    n_nets = result["training_convergence"]["n_nets"]
    add(
        f"\nIteration budget: the paper allows {c['paper_lm_iterations']} LM iterations per "
        f"start; here one iteration of the {own['n_in']}-{own['n_hidden']}-1 net on "
        f"{lm['n_train_samples']} samples took {lm['lm_seconds_per_iteration']:.3f} s "
        f"(measured in the training run: {lm['lm_own']['iterations']} iterations in "
        f"{lm['lm_own']['wall_s']:.0f} s, shared machine), so the paper's budget would take "
        f"{c['paper_lm_iterations'] * a['n_inits'] * lm['lm_seconds_per_iteration'] / 3600:.1f}"
        f" h per net. The cap is {a['max_iter']}: a time budget, not a convergence criterion. "
        f"Every start of the {n_nets} nets stopped by "
        + " or ".join(f"`{r}`" for r in stops)
        + (
            " (none by the LM tolerance), so the training is not shown to have converged; the "
            "decreases above are what the last iterations still gained."
            if stops == ["max_iter"]
            else "."
        )
        + " Figures: `nnarx_tank1_prediction.png`, `nnarx_tank2_prediction.png` (like the "
        "paper's Figs. 1-2 a/b), `nnarx_residual_histograms.png` (Figs. 1-2 c).\n"
    )
    return lines


def obs_markdown(result: dict[str, Any]) -> list[str]:
    """## Optimal Brain Surgeon structure check (nothing if the training ran no OBS)."""
    log = result["training"]
    c = result["constants"]
    a = log["args"]
    if not log["obs"]:
        return []
    lines: list[str] = []
    add = lines.append
    add("## Optimal Brain Surgeon structure check\n")
    o = c["obs"]
    add(
        f"Oversized start: {o['n_a']} lags of the tank's level and {o['n_b']} lags of all "
        f"six actuators ({o['n_a'] + 6 * o['n_b']} inputs; the paper's 'n_e = n_a + 2 n_b' "
        f"cannot be read literally with six actuators), {o['n_hidden']} tanh units; LM from "
        f"{a['obs_inits']} starts (at most {a['obs_max_iter']} iterations); then OBS "
        "(saliency w_q^2 / (2 [H^-1]_qq), Gauss-Newton Hessian, exact inverse), one "
        f"connection at a time, {a['obs_retrain_iter']} LM iterations after each removal, "
        "biases never removed, stop when the validation RMS exceeds the best seen by more "
        f"than {pct(a['obs_tolerance'], 0)}.\n"
    )
    add(
        "| model | weights start -> kept | validation RMS start -> kept (m) | live hidden "
        "units | inputs still connected |"
    )
    add("|---|---|---|---|---|")
    for t, o in log["obs"].items():
        add(
            f"| NN{t} | {o['n_weights_start']} -> {o['n_weights_kept']} | "
            f"{o['validation_rms_start_m']:.5f} -> {o['validation_rms_kept_m']:.5f} | "
            f"{o['live_hidden_units']} | {', '.join(o['inputs_used'])} |"
        )
    add(
        "\nThe detector uses the paper's chosen nets (fully connected), not the pruned "
        "oversized nets; the OBS run is the structure check the paper describes.\n"
    )
    return lines


def thresholds_markdown(result: dict[str, Any]) -> list[str]:
    """## Thresholds and fault-free false alarms."""
    log = result["training"]
    sc = result["scenarios"]
    c = result["constants"]
    false_alarm = c["false_alarm"]
    ff = result["fault_free"]
    plant = result["plant"]
    lines: list[str] = []
    add = lines.append
    add("## Thresholds and fault-free false alarms\n")
    nominal = sc["nominal"]
    add(
        f"Known controller modes (codes 8 P1 + 4 V1 + 2 V3 + V4 present in the identification "
        f"run): {log['modes_seen']}. The one-step detector abstains (no residual, no alarm) "
        f"while its regressor holds any other mode: on {pct(1 - log['threshold_run_known_share'])}"
        f" of the threshold run and on {pct(nominal['abstained_mean'])} of the zone of the "
        "nominal fault runs (mostly the start-up mode, all of P1, V1, V3, V4 closed, which the "
        "identification run never visits). The free-running readings never abstain.\n"
    )
    add(
        "| reading | thresholds NN1 (m) | thresholds NN2 (m) | residual std NN1, NN2 (m) | "
        "lag-1 autocorrelation NN1, NN2 | validation after "
        f"{c['validation_skip_s']} s RMS NN1, NN2 (m) | nominal firing rate NN1, NN2 | mean "
        "nominal residual (residual stds) |"
    )
    add("|---|---|---|---|---|---|---|---|")
    for key, f in ff.items():
        th = f["thresholds_m"]
        ac = f["threshold_run_lag1_autocorrelation"]
        add(
            f"| {key} | [{th['low'][0]:.4f}, {th['high'][0]:.4f}] | "
            f"[{th['low'][1]:.4f}, {th['high'][1]:.4f}] | "
            f"{f['threshold_run_residual_std_m'][0]:.4f}, "
            f"{f['threshold_run_residual_std_m'][1]:.4f} | {ac[0]:+.3f}, {ac[1]:+.3f} | "
            f"{f['validation_after_300_rms_m'][0]:.4f}, {f['validation_after_300_rms_m'][1]:.4f}"
            f" | {pct(f['nominal_firing_rate'][0])}, {pct(f['nominal_firing_rate'][1])} | "
            f"{f['nominal_mean_residual_in_std'][0]:+.3f}, "
            f"{f['nominal_mean_residual_in_std'][1]:+.3f} |"
        )
    main_ff = ff["one_step_own"]
    add(
        f"\nThe detector (either residual) alarms on r_fd = {pct(nominal['r_fd_mean'])} of the "
        f"nominal runs' zone steps. A per-step rule with P = {pct(false_alarm, 0)} alarms every "
        f"~{1 / false_alarm:.0f} s on average in a fault-free run, so before an onset "
        "pre-onset alarms are the rule, and the alarm flaps after an onset too. The one-step "
        "residual is not white: its std "
        f"({main_ff['threshold_run_residual_std_m'][0]:.4f}, "
        f"{main_ff['threshold_run_residual_std_m'][1]:.4f} m) exceeds the noise sigma "
        f"({plant['level_noise_std_m']:g} m) and consecutive residuals are correlated (lag-1 "
        f"autocorrelation {main_ff['threshold_run_lag1_autocorrelation'][0]:+.3f}, "
        f"{main_ff['threshold_run_lag1_autocorrelation'][1]:+.3f} on the threshold run): the "
        "prediction carries the noise of its lagged level inputs.\n"
    )
    return lines


def bias_tables_markdown(result: dict[str, Any]) -> list[str]:
    """## Tables 2 and 3: the sensor biases, per NN and reading."""
    sc = result["scenarios"]
    c = result["constants"]
    offset = c["offset_s"]
    labels = result["readings"]
    lines: list[str] = []
    add = lines.append
    keys = list(labels)
    main_key = keys[0]
    for tank, table in ((1, 2), (2, 3)):
        add(f"## Table {table}: bias on level sensor {tank}, detected by NN{tank}\n")
        add(
            "First crossing + 1 s (the paper's scale): seed 0 and the median over the seeds for "
            "the detector's reading, the median for the three other readings; 'within' = share "
            "of seeds within the paper's time.\n"
        )
        add(
            f"| onset (s) | bias | paper (s) | {main_key} seed 0 | {main_key} median | "
            "within | "
            + " | ".join(f"{k} median | within" for k in keys[1:])
            + " | NN pre-onset fired | detector first alarm median |"
        )
        add("|---|---|---|---|---|---|" + "---|---|" * (len(keys) - 1) + "---|---|")
        for onset in PAPER_BIAS_ONSETS:
            for m in PAPER_BIAS_SIGMAS:
                s = sc[f"level{tank}_bias_{m:g}sigma_t{onset}"]
                nn = f"nn{tank}"
                r0 = s["readings"][main_key][nn]
                cells = [
                    plus_offset(s["readings"][k][nn]["first_crossing_median_s"], 1, offset)
                    + f" | {pct(s['readings'][k][nn].get('within_paper_time_share'))}"
                    for k in keys[1:]
                ]
                add(
                    f"| {onset} | {m:g} sigma | {s['paper']} | "
                    f"{plus_offset(r0['first_crossing_seed0_s'], 0, offset)} | "
                    f"{plus_offset(r0['first_crossing_median_s'], 1, offset)} | "
                    f"{pct(r0.get('within_paper_time_share'))} | "
                    + " | ".join(cells)
                    + f" | {pct(r0['pre_onset_fired_share'])} | "
                    f"{fmt(s['first_alarm_median_s'], 1)} |"
                )
        add("")
    return lines


def actuator_tables_markdown(result: dict[str, Any]) -> list[str]:
    """## Tables 4-7: the blocked actuators, per NN."""
    sc = result["scenarios"]
    c = result["constants"]
    offset = c["offset_s"]
    labels = result["readings"]
    keys = list(labels)
    main_key = keys[0]
    lines: list[str] = []
    add = lines.append
    add("## Tables 4-7: blocked actuators, per NN\n")
    t1, t2 = c["structure"]["stuck_onsets"]
    add(
        f"Columns of the paper's tables: blocked at 0 / at 1, from t1 = {t1} s / t2 = {t2} s. "
        "First crossings + 1 s (medians over the seeds). 'post-onset rate' is the share of "
        "steps in [t_from, t_hor] at which that NN fires (detector reading; about the "
        "fault-free rate above when the fault leaves the residual unchanged); 'steady shift' "
        "the mean residual after the onset in residual stds.\n"
    )
    add(
        "| fault | NN | blocked at | onset (s) | paper (s) | "
        + " | ".join(keys)
        + " | pre-onset fired | post-onset rate | steady shift |"
    )
    add("|---|---|---|---|---|" + "---|" * len(keys) + "---|---|---|")
    for act in PAPER_STUCK_ACTUATORS:
        for nn in (1, 2):
            for value, onset in ACTUATOR_COLUMNS:
                s = sc[f"{act}_stuck_at_{value}_t{onset}"]
                key = f"nn{nn}"
                r0 = s["readings"][main_key][key]
                add(
                    f"| {act} | NN{nn} | {value} | {onset} | {s['paper'][str(nn)]} | "
                    + " | ".join(
                        plus_offset(s["readings"][k][key]["first_crossing_median_s"], 1, offset)
                        for k in keys
                    )
                    + f" | {pct(r0['pre_onset_fired_share'])} | "
                    f"{pct(r0['post_onset_rate_mean'])} | {r0['steady_shift_mean']:+.3f} |"
                )
    add("")
    return lines


def actuator_information_markdown(result: dict[str, Any]) -> list[str]:
    """## Blocked actuators: what the data allow (command replay)."""
    info, c = result["actuator_information"], result["constants"]
    errors = [cells["replay_reading_error_std_m"] for cells in info.values()]
    factor = c["headline"]["response_factor"]
    lines = [
        "## Blocked actuators: what the data allow (command replay)\n",
        "In paper mode the plant has no process noise and a known start, and every command "
        "the controller gives is in the observation. Given the readings so far, the true "
        "level of the next step is therefore known under either hypothesis: the plant's "
        "integrator run from the start with the commanded actuators (fault-free) or with "
        "the blocked one held from the onset (the fault), on the fault run's own commands "
        "(`baselines.nnarx.report.command_replay`). The replayed faulty levels match the "
        "runs: the readings minus them have std "
        f"{min(errors):.5f} to {max(errors):.5f} m over the scenarios (the noise: "
        f"{result['plant']['level_noise_std_m']:g} m).\n",
        "Three figures per cell, each of that NN's own level:\n",
        "* **perfect simulation**: the paper's per-step test (two-sided, P = "
        f"{pct(c['false_alarm'], 0)}) on the residual of a perfect simulator of the plant "
        "(reading minus the fault-free replay): its mean firing rate from the onset to "
        "t_hor;",
        "* **perfect one-step**: the same test on the residual of a perfect one-step "
        "predictor (reading minus the fault-free plant's step from the previous *true* "
        "level; one fed the noisy levels has a wider residual): the fault's effect within "
        "one sample, without its accumulation;",
        "* **data bound**: the fault's Kullback-Leibler divergence over both sensors within "
        "the paper's time (the mean over the seeds of the sum of shift^2 / (2 sigma^2), "
        "the chain rule) through the bias section's inequality, with the false-alarm "
        "probability alpha_n of a per-step test over that window. It bounds every "
        "detector; where alpha_n is itself near one (long paper times) it says nothing.\n",
        "| fault | NN | blocked at | onset (s) | paper (s) | our post-onset rate | perfect "
        "one-step rate | perfect simulation rate | data information in the paper's time "
        "(nats) | alpha_n | data bound | headline verdict |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    # The headline's actuator rows are NN1 then NN2 per actuator (keyed by position: the
    # provenance test perturbs every number of the JSON, the NN's too).
    actuator_rows = [row for row in result["headline"]["rows"] if row["onset"] is None]
    verdicts = {
        (row["fault"].split()[0], 1 + i % 2, cell["column"]): cell["verdict"]
        for i, row in enumerate(actuator_rows)
        for cell in row["cells"]
    }
    main = next(iter(result["readings"]))
    v3: dict[str, list[float]] = {"ours": [], "one_step": [], "simulation": [], "shift_m": []}
    p1_nn2: dict[str, list[float]] = {"ours": [], "one_step": [], "simulation": []}
    for name, cells in info.items():
        act, _, _, value, onset = name.split("_")
        for nn in (1, 2):
            q = cells[f"nn{nn}"]
            paper = result["scenarios"][name]["paper"][str(nn)]
            ours = result["scenarios"][name]["readings"][main][f"nn{nn}"]["post_onset_rate_mean"]
            timed = q["window"] == "paper time"
            lines.append(
                f"| {act} | NN{nn} | {value} | {onset[1:]} | {paper} | {pct(ours)} | "
                f"{pct(q['one_step_perfect_firing_rate'])} | "
                f"{pct(q['data_perfect_firing_rate'])} | "
                + (
                    f"{q['data_information_nats']:.1f} | {q['window_false_alarm']:.3f} | "
                    f"{bound_text(q['data_bound'])} | "
                    if timed
                    else "- | - | - | "
                )
                + f"{verdicts[(act, nn, f'at {value}, {onset}')]} |"
            )
            if act == "P1" and nn == 2:
                p1_nn2["ours"].append(ours)
                p1_nn2["one_step"].append(q["one_step_perfect_firing_rate"])
                p1_nn2["simulation"].append(q["data_perfect_firing_rate"])
            if act == "V3":
                v3["shift_m"].append(q["mean_level_shift_m"])
                v3["ours"].append(ours)
                v3["one_step"].append(q["one_step_perfect_firing_rate"])
                v3["simulation"].append(q["data_perfect_firing_rate"])
    rates = result["fault_free"][main]["nominal_firing_rate"]
    limit = factor * max(rates)

    def span(values: list[float]) -> str:
        low, high = pct(min(values)), pct(max(values))
        return low if low == high else f"{low} to {high}"

    free_run_std = [
        result["fault_free"][key]["threshold_run_residual_std_m"]
        for key in result["readings"]
        if key.startswith("free_run")
    ]
    free_run_std_m = [float(v) for stds in free_run_std for v in stds]

    lines += [
        "",
        "On the V3 cells a perfect one-step model fires at "
        f"{span(v3['one_step'])} after the onset and a perfect simulator at "
        f"{span(v3['simulation'])}; our one-step reading fires at {span(v3['ours'])} "
        f"(fault-free: {pct(min(rates))} to {pct(max(rates))}; the headline's 'responds' "
        f"asks for {factor:g} times that, up to {pct(limit)}). A blocked V3 changes a "
        "level by little per sample, so the difference only accumulates: a one-step "
        "predictor, re-fed the measured levels each step, cannot show it however good its "
        "model, while a simulation from the start would. Our free-running readings keep "
        "the accumulation but drift from the plant by more than the fault moves it: the "
        "fault moves the NN's own level from the fault-free replay by "
        f"{min(v3['shift_m']):.4f} to {max(v3['shift_m']):.4f} m on average after the onset, "
        "while their fault-free residual std is "
        f"{min(free_run_std_m):.4f} to {max(free_run_std_m):.4f} m (thresholds section). "
        "So V3 is detectable on the data; a "
        "detector that detects it needs a simulation model accurate over hundreds of "
        "seconds, neither of our nets is one, and no one-step reading can be. The paper's "
        "V3 times are the same for both blocking values (section below), as a crossing "
        "that the fault does not cause would give.\n",
        f"P1 and NN2 (the paper: ND): a perfect one-step model of tank 2 fires at "
        f"{span(p1_nn2['one_step'])} after a P1 blockage (its fault-free rate: P), so the "
        "paper's ND is what a one-step reading with an exact model gives; a perfect "
        f"simulator fires at {span(p1_nn2['simulation'])}. Our NN2 fires at "
        f"{span(p1_nn2['ours'])}. With the same inputs an exact one-step model would not "
        "fire, so that response is our NN2's own model error in the region the blockage "
        "drives the plant to, not a detection the paper missed.\n",
    ]
    one_step_blind_v3 = max(v3["one_step"]) <= limit
    simulator_sees_p1 = min(p1_nn2["simulation"]) > limit
    if one_step_blind_v3 and simulator_sees_p1:
        lines.append(
            "Together: with an exact model, the paper's ND for P1 on NN2 is what a one-step "
            "reading gives (a simulator responds), and its V3 detections are what a "
            "simulating reading gives (a one-step one does not). No single reading with an "
            "exact model gives both.\n"
        )
    return lines


def oddities_markdown(result: dict[str, Any]) -> list[str]:
    """## The paper's oddities: identical times for blocked at 0 and at 1."""
    lines: list[str] = []
    add = lines.append
    add("## The paper's oddities: identical times for blocked at 0 and blocked at 1\n")
    add(
        "messai2005 gives the same time for both blocking values in several cells (below: "
        "'paper identical'). Two different faults giving the same first crossing to the second "
        "is unlikely unless the crossing is not caused by either fault. Measured (detector "
        "reading): the share of seeds whose first crossings are identical for both values, and "
        "the share identical *and* equal to the fault-free twin's first crossing after the same "
        "instant (a crossing neither fault caused).\n"
    )
    add(
        "| actuator | NN | onset (s) | paper at 0, at 1 | paper identical | ours identical | "
        "ours identical and fault-free | start-up mode at the onset |"
    )
    add("|---|---|---|---|---|---|---|---|")
    for o in result["oddities"].values():
        add(
            f"| {o['actuator']} | NN{o['nn']} | {o['onset']} | {o['paper'][0]}, {o['paper'][1]} "
            f"| {'yes' if o['paper_identical'] else 'no'} | {pct(o['identical_share'])} | "
            f"{pct(o['identical_fault_free_share'])} | {pct(o['startup_mode_at_onset_share'])} |"
        )
    add("")
    return lines


def paper_scenarios_markdown(result: dict[str, Any]) -> list[str]:
    """## The detector on the paper scenarios (``fdi_gym.metrics``)."""
    sc = result["scenarios"]
    c = result["constants"]
    lines: list[str] = []
    add = lines.append
    add(f"## The detector on the {c['n_paper_scenarios']} paper scenarios (`fdi_gym.metrics`)\n")
    add(
        "| scenario | class | first alarm median (s) | t_dt median (s) | detected share | "
        "r_fd | r_td | r_ti | abstained after onset |"
    )
    add("|---|---|---|---|---|---|---|---|---|")
    names = result["class_names"]
    for name, s in sc.items():
        if name == "nominal":
            continue
        cls = s["fault_class"]
        add(
            f"| {name} | {cls} ({names[cls]}) | {fmt(s['first_alarm_median_s'], 1)} | "
            f"{fmt(s['t_dt_median_s'], 1)} | {pct(s['detected_share'])} | {pct(s['r_fd_mean'])}"
            f" | {pct(s['r_td_mean'])} | {pct(s['r_ti_mean'])} | "
            f"{pct(s['abstained_post_onset_mean'])} |"
        )
    add("")
    return lines


def differences_markdown(result: dict[str, Any]) -> list[str]:
    """## Differences from the paper, and why; the Fig. 4-style plots."""
    log = result["training"]
    sc = result["scenarios"]
    c = result["constants"]
    n_seeds = result["args"]["n_seeds"]
    a = log["args"]
    labels = result["readings"]
    ff = result["fault_free"]
    plant = result["plant"]
    h0_fault = "({:g}, {:g})".format(*plant["initial_level_m"])
    qlo, qhi = c["threshold_quantiles"]
    keys = list(labels)
    main_key = keys[0]
    lines: list[str] = []
    add = lines.append
    add("## Differences from the paper, and why\n")
    faulty = [n for n in sc if n != "nominal"]
    pre_fired = float(np.mean([sc[n]["pre_onset_alarm_share"] for n in faulty]))
    add(
        "* **Plant.** The pipe section A is not in the paper (ours above); two cells of the "
        "garbled controller table are swapped (documented in the env). The paper starts its "
        f"sensor-fault runs at h1 = h2 = {plant['paper_sensor_fault_initial_level_m']:g} m "
        "(§IV.C.1) and gives no start for its actuator-"
        f"fault runs; ours all start at h = {h0_fault} m with the controlled actuators closed "
        "(the controller's start-up mode, which the paper does not state), a mode absent from "
        "the identification run (the one-step detector abstains there; the free-running "
        "readings run through it)."
    )
    add(
        f"* **Training budget.** At most {a['max_iter']} LM iterations per start instead of "
        f"{c['paper_lm_iterations']}, ended by the budget, not by the LM tolerance (training "
        f"log above); {a['n_inits']} starts as in the paper."
    )
    add(
        "* **Thresholds.** The paper gives P but not how the thresholds were set; ours are the "
        f"empirical {pct(qlo)} / {pct(qhi)} quantiles of a held-out fault-free run."
    )
    add(
        "* **Detection time.** The paper does not define it. Our closest reading is the first "
        "threshold crossing at or after the onset, shifted by the paper's apparent +1 s; we "
        "report it for seed 0 (one run, like the paper) and as the median over the seeds. With "
        "a memoryless per-step test the alarm flaps, t_dt is rarely defined, and the detector "
        f"alarms before the onset in {pct(pre_fired)} of the fault runs -- by that criterion "
        "most cells would read FD."
    )
    v3 = [sc[n]["r_ti_mean"] for n in faulty if n.startswith("V3_")]
    v3_rates = [
        sc[n]["readings"][main_key][nn]["post_onset_rate_mean"]
        for n in faulty
        if n.startswith("V3_")
        for nn in ("nn1", "nn2")
    ]
    ff_rates = ff[main_key]["nominal_firing_rate"]
    others = sorted(
        {sc[n]["r_ti_mean"] for n in faulty if n[0] in "PV" and not n.startswith("V3_")}
    )
    add(
        "* **Isolation.** The paper's NN1-only / NN2-only / both logic outputs the sensor-bias "
        "classes and the two V3 classes only, so the other actuator faults are never isolated "
        "(r_ti " + ", ".join(pct(v) for v in others) + "), and V3, the one actuator the logic "
        f"can name, is isolated on {pct(min(v3))} to {pct(max(v3))} of its alarm-on steps: "
        "both residuals rarely fire together (after a V3 onset they fire on "
        f"{pct(min(v3_rates))} to {pct(max(v3_rates))} of the steps, against fault-free "
        f"{pct(ff_rates[0])} and {pct(ff_rates[1])})."
    )
    add(
        f"* **Statistics.** The paper shows one run per cell; we run {n_seeds} seeds per cell, "
        "the same seeds for every cell, and report seed 0 beside the median.\n"
    )
    add(
        "Fig. 4-style plots (residuals, thresholds, decision with t_on, t_from, t_hor): "
        + ", ".join(f"`nnarx_fig4_{n}{'_zoom' if z else ''}.png`" for n, _, z in FIG4)
        + ".\n"
    )
    return lines


def markdown(result: dict[str, Any], wall_s: float) -> str:
    """The Markdown report, from the result as the JSON holds it (``report`` passes the
    parsed JSON: every number of the text comes from the JSON): its sections in order."""
    lines = title_markdown(result, wall_s)
    for section in (
        headline_markdown,
        setup_markdown,
        metric_definitions_markdown,
        training_markdown,
        obs_markdown,
        thresholds_markdown,
        bias_tables_markdown,
        bound_markdown,
        actuator_tables_markdown,
        actuator_information_markdown,
        oddities_markdown,
        paper_scenarios_markdown,
        differences_markdown,
    ):
        lines += section(result)
    return "\n".join(lines) + "\n"


def trim_for_json(result: dict[str, Any]) -> dict[str, Any]:
    """The result without the per-iteration training histories and the OBS paths (they stay
    in the weight directory; :func:`training_convergence` keeps what the text cites)."""
    training = json.loads(json.dumps(result["training"]))
    for reading in training["readings"].values():
        for entry in reading["tanks"].values():
            for start in entry["starts"]:
                start.pop("train_rms_history_m", None)
    for entry in training["obs"].values():
        entry.pop("steps", None)
    return {**result, "training": training}


def report(args: Args) -> dict[str, Any]:
    began = time.perf_counter()
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    result = json_safe(analyse(args))
    detector = NNARXDetector(Path(args.weights_dir) / MODEL_FILES[MAIN.level_inputs])
    runs = {spec.name: simulate(spec) for spec in (IDENTIFICATION, VALIDATION, THRESHOLD)}
    figure_prediction(detector, runs, out)
    figure_histograms(detector, runs, out)
    for name, seed, zoom in FIG4:
        figure_fig4(detector, name, seed, out, zoom)
    text = json.dumps(trim_for_json(result), indent=1) + "\n"
    (out / "nnarx.json").write_text(text)
    # The Markdown is rendered from the JSON as written, so that its every number is there.
    (out / "nnarx.md").write_text(markdown(json.loads(text), time.perf_counter() - began))
    return result


def parse_args(argv: list[str] | None = None) -> Args:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    for f in fields(Args):
        if isinstance(f.default, bool):
            parser.add_argument(
                f"--{f.name.replace('_', '-')}",
                default=f.default,
                type=lambda s: s.lower() in ("1", "true", "yes"),
            )
        else:
            parser.add_argument(
                f"--{f.name.replace('_', '-')}", type=type(f.default), default=f.default
            )
    return Args(**vars(parser.parse_args(argv)))


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    report(args)
    print(f"wrote {Path(args.out_dir) / 'nnarx.md'}")


if __name__ == "__main__":
    main()
