"""Reproduction report of messai2005 (NNARX residuals on the two-tank system), paper mode.

    python -m baselines.nnarx.report

writes ``baselines/results/nnarx.md``, ``nnarx.json`` and ``nnarx_*.png`` from the committed
paper-mode weights (``baselines/nnarx/weights/paper/``) on ``TwoTanks-Fault-Paper-v1``: the
models' prediction errors against the noise level, the OBS structure check, and messai2005
Tables 2-7 cell by cell beside our numbers on the same scenarios
(``fdi_gym.faults.two_tanks.PAPER_SCENARIOS``, each run with ``n_seeds`` env seeds), under four
readings of the paper (two readings of its nets' inputs, two of how the nets are used), with
the information measure behind the sequential-test argument computed from the runs.
Deterministic: the same weights give the same files, except the Markdown's wall-time line
(:mod:`baselines.common.reporting`).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import dataclass, fields
from pathlib import Path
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
    Reading("one_step_own", "own", False, "one-step, own level (21 inputs)"),
    Reading("one_step_both", "both", False, "one-step, both levels (24 inputs)"),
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
def simulate_scenarios(names: list[str], seeds: list[int], progress: bool = True):
    """Observations ``(B, EPISODE_STEPS, 8)`` of the named scenarios, row ``i`` = what
    ``env.reset(seed=seeds[i], options={"scenario": names[i]})`` then action 0 gives (the
    batched simulation reproduces the single env bit for bit; the float32 cast is the env's), on
    the paper-faithful plant (``TwoTanks-Fault-Paper-v1``: the reproduction runs in the paper's
    setting)."""
    plant = TwoTanksPlant(PLANT_PARAMETERS)
    catalogue = two_tanks_catalogue(plant)
    sim = BatchSimulation(TwoTanksFaultEnv.plant_spec, len(names), plant, catalogue)
    sim.reset_rows(np.arange(len(names)), [np_random(s)[0] for s in seeds],
                   [catalogue.scenario(n) for n in names])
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

    def __init__(self, reading: Reading, detector: NNARXDetector, obs: NDArray[np.float64],
                 threshold_run: NDArray[np.float64], progress: bool) -> None:
        self.reading = reading
        self.detector = detector
        initial = PLANT_PARAMETERS.initial_level_m
        if reading.free_run:
            # The fault runs and the threshold run all start at the paper's h1 = h2 = 0.5 m.
            self.residuals = np.concatenate([
                detector.simulated_residuals(obs[i : i + 64], initial)
                for i in tqdm(range(0, len(obs), 64), desc=f"residuals {reading.key}",
                              disable=not progress)])  # fmt: skip
            thr = detector.simulated_residuals(threshold_run, initial)[ZONE.t_on :]
            self.thresholds = fit_thresholds(thr, FALSE_ALARM)
        else:
            self.residuals = np.stack([detector.residuals(x) for x in tqdm(
                obs, desc=f"residuals {reading.key}", disable=not progress)])
            thr = detector.residuals(threshold_run)[ZONE.t_on :]
            self.thresholds = detector.thresholds
        self.std = np.nanstd(thr, axis=0)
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
            "steady_shift_in_std": float(np.nanmean(r[onset + TRANSIENT_STEPS : ZONE.t_hor + 1,
                                                      j]) / rr.std[j]),
        }  # fmt: skip
    return out


def paired_shift(rr: ReadingResiduals, fault_rows: list[int], nominal_rows: list[int],
                 onset: int, nn: int) -> NDArray[np.float64]:
    """Residual of NN ``nn`` after ``onset`` minus the fault-free twin's (same seed, so the same
    sensor noise), in residual stds, steps ``onset .. onset + SHIFT_HORIZON - 1``:
    ``(n_seeds, SHIFT_HORIZON)``. Abstained steps (NaN) carry no information: 0."""
    window = slice(onset, onset + SHIFT_HORIZON)
    diff = (rr.residuals[fault_rows, window, nn - 1] - rr.residuals[nominal_rows, window, nn - 1])
    return np.nan_to_num(diff / rr.std[nn - 1], nan=0.0)


# -- the analysis --------------------------------------------------------------------------
def scenario_names() -> tuple[list[str], list[str]]:
    sensor = [f"level{s}_bias_{m:g}sigma_t{t}" for s in (1, 2) for t in PAPER_BIAS_ONSETS
              for m in PAPER_BIAS_SIGMAS]
    actuator = [f"{a}_stuck_at_{v}_t{t}" for a in PAPER_STUCK_ACTUATORS
                for v, t in ACTUATOR_COLUMNS]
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
    obs, catalogue = simulate_scenarios([n for n, _ in rows], [s for _, s in rows],
                                        args.progress)
    threshold_run = simulate(THRESHOLD)
    validation_run = simulate(VALIDATION)
    readings = {r.key: ReadingResiduals(r, detectors[r.level_inputs], obs, threshold_run,
                                        args.progress) for r in READINGS}
    nominal_rows = [row_index[("nominal", s)] for s in seeds]

    # The readings' fault-free behaviour: firing rates, and the free-run fit to the validation
    # run (after its start from h = 1 m, which the identification run never visits).
    fault_free: dict[str, Any] = {}
    for key, rr in readings.items():
        det = rr.detector
        if rr.reading.free_run:
            val = det.simulated_residuals(validation_run)[300:]
        else:
            val = det.residuals(validation_run)[300:]
        fault_free[key] = {
            "thresholds_m": {"low": rr.thresholds.low, "high": rr.thresholds.high},
            "threshold_run_residual_std_m": rr.std,
            "validation_after_300_rms_m": np.sqrt(np.nanmean(val**2, axis=0)),
            "nominal_firing_rate": rr.fires[nominal_rows, ZONE.t_on : ZONE.t_hor + 1].mean(
                axis=(0, 1)),
            "nominal_mean_residual_in_std": np.nanmean(
                rr.residuals[nominal_rows, ZONE.t_on :], axis=(0, 1)) / rr.std,
        }  # fmt: skip

    # Per scenario: the detector's indices (main reading) and every reading's NN summaries.
    main = readings[MAIN.key]
    scenarios: dict[str, Any] = {}
    for name in names:
        scenario = catalogue.scenario(name)
        idx_rows = []
        for s in seeds:
            i = row_index[(name, s)]
            actions = main.detector.episode_actions(obs[i])
            idx_rows.append({k: v.item() for k, v in episode_indices(
                actions, scenario.fault_class, scenario.truth_onset_step, ZONE).items()})
        summary: dict[str, Any] = {"fault_class": scenario.fault_class,
                                   "r_fd_mean": float(np.nanmean([i["r_fd"] for i in idx_rows]))}
        if name == "nominal":
            summary["abstained_mean"] = float(np.mean(np.isnan(
                main.residuals[nominal_rows, ZONE.t_on : ZONE.t_hor + 1, 0])))
            scenarios[name] = summary
            continue
        onset = scenario.truth_onset_step
        fault_rows = [row_index[(name, s)] for s in seeds]
        summary.update({
            "paper": paper_time(name),
            "first_alarm_median_s": median_or_nan([i["first_alarm"] for i in idx_rows]),
            "t_dt_median_s": median_or_nan([i["t_dt"] for i in idx_rows]),
            "detected_share": float(np.mean([i["detected"] for i in idx_rows])),
            "pre_onset_alarm_share": float(np.mean([i["r_fd"] > 0 for i in idx_rows])),
            "r_td_mean": float(np.mean([i["r_td"] for i in idx_rows])),
            "r_ti_mean": float(np.nanmean([i["r_ti"] for i in idx_rows]))
            if any(not math.isnan(i["r_ti"]) for i in idx_rows) else math.nan,
            "abstained_post_onset_mean": float(np.mean(np.isnan(
                main.residuals[fault_rows, onset : ZONE.t_hor + 1, 0]))),
            "startup_mode_at_onset_share": float(np.mean(
                startup_mode(obs[nominal_rows, onset]))),
            "readings": {},
        })  # fmt: skip
        for key, rr in readings.items():
            per_seed = [reading_row_summary(rr, i, onset) for i in fault_rows]
            out: dict[str, Any] = {}
            for nn in ("nn1", "nn2"):
                crossings = [p[nn]["first_crossing_s"] for p in per_seed]
                out[nn] = {
                    "first_crossing_seed0_s": crossings[0],
                    "first_crossing_median_s": median_or_nan(crossings),
                    "first_crossings_s": crossings,
                    "pre_onset_fired_share": float(np.mean([p[nn]["pre_onset_fired"]
                                                            for p in per_seed])),
                    "post_onset_rate_mean": float(np.mean([p[nn]["post_onset_rate"]
                                                           for p in per_seed])),
                    "steady_shift_mean": float(np.mean([p[nn]["steady_shift_in_std"]
                                                        for p in per_seed])),
                }  # fmt: skip
                paper = summary["paper"] if name.startswith("level") else summary["paper"][
                    int(nn[2])]
                if isinstance(paper, int):
                    out[nn]["within_paper_time_share"] = float(np.mean(
                        [c + OFFSET_S <= paper for c in crossings]))
            if name.startswith("level"):
                nn = int(name[5])
                shift = paired_shift(rr, fault_rows, nominal_rows, onset, nn)
                out["paired_shift_mean"] = shift.mean(axis=0)
                out["information_per_step_nats"] = (shift**2).mean(axis=0) / 2.0
            summary["readings"][key] = out
        scenarios[name] = summary

    twin_crossings = {(nn, onset): [first_crossing(main.fires[i, :, nn - 1], onset)
                                    for i in nominal_rows]
                      for nn in (1, 2) for onset in PAPER_STUCK_ONSETS}
    return {"args": {"n_seeds": args.n_seeds}, "env_id": ENV_ID, "seeds": seeds,
            "zone": {"t_on": ZONE.t_on, "t_hor": ZONE.t_hor}, "training": log,
            "training_run": read_training_run(weights), "fault_free": fault_free,
            "scenarios": scenarios, "class_names": list(catalogue.class_names),
            "sequential_test": sequential_test(scenarios),
            "oddities": oddities(scenarios, twin_crossings),
            "readings": {r.key: r.label for r in READINGS}}


def sequential_test(scenarios: dict[str, Any]) -> dict[str, Any]:
    """The information behind the sequential-test argument, per reading and bias size: the
    residual shift on the onset step, the information (nats) in the one-step transient and
    within the paper's time of each cell, the best detection probability any test at P = 1 %
    per step can have within that time, our measured share, and the verdict."""
    out: dict[str, Any] = {}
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
                    cell = {"tank": tank, "onset": onset, "paper": paper,
                            "shift_onset_step": float(r["paired_shift_mean"][0]),
                            "information_transient_nats": float(info[:TRANSIENT_STEPS].sum())}
                    if isinstance(paper, int):
                        n = paper  # steps onset .. onset + paper - 1, with the +1 s offset
                        cell["information_within_paper_time_nats"] = float(info[:n].sum())
                        cell["window_false_alarm"] = window_false_alarm(n)
                        cell["detection_bound"] = detection_probability_bound(
                            cell["information_within_paper_time_nats"], window_false_alarm(n))
                        cell["measured_share"] = r[f"nn{tank}"]["within_paper_time_share"]
                    cells.append(cell)
            timed = [c for c in cells if "detection_bound" in c]
            best = max(c["detection_bound"] for c in timed)
            joint = float(np.prod([c["detection_bound"] for c in timed]))
            if best < RELIABLE_PROBABILITY:
                verdict = "holds"
            elif joint < AGGREGATE_PROBABILITY:
                verdict = "holds only in aggregate"
            else:
                verdict = "does not hold"
            steady = [scenarios[f"level{t}_bias_{m:g}sigma_t{o}"]["readings"][reading.key][
                f"nn{t}"]["steady_shift_mean"] for t in (1, 2) for o in PAPER_BIAS_ONSETS]
            per_size[f"{m:g}sigma"] = {
                "cells": cells,
                "shift_onset_step_mean": float(np.mean([c["shift_onset_step"] for c in cells])),
                "information_transient_nats_mean": float(np.mean(
                    [c["information_transient_nats"] for c in cells])),
                "best_detection_bound": best, "joint_detection_bound": joint,
                "n_timed_cells": len(timed), "verdict": verdict,
                "steady_shift_in_std_mean": float(np.mean(steady)),
                "lorden_bound_steady_steps": lorden_bound_steps(float(np.mean(steady))),
            }  # fmt: skip
        out[reading.key] = per_size
    return out


def oddities(scenarios: dict[str, Any], twin_crossings: dict[tuple[int, int], list[float]],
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
                    "actuator": act, "nn": nn, "onset": onset,
                    "paper": [at[0]["paper"][nn], at[1]["paper"][nn]],
                    "paper_identical": at[0]["paper"][nn] == at[1]["paper"][nn],
                    "identical_share": float(np.mean(same)),
                    "identical_fault_free_share": float(np.mean(chance)),
                    "startup_mode_at_onset_share": at[0]["startup_mode_at_onset_share"],
                }  # fmt: skip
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
            ax.set_title(f"NN{tank}, {name} set (h0 = {spec.initial_level_m[0]:g} m)",
                         fontsize=9)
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
    fig.suptitle("Fault-free residuals; red: thresholds (0.5 % / 99.5 % quantiles of the "
                 "threshold run)", fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "nnarx_residual_histograms.png", dpi=110)
    plt.close(fig)


def figure_fig4(detector: NNARXDetector, name: str, seed: int, out: Path,
                zoom: tuple[int, int] | None = None) -> None:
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
        f"t_from, t_dt {fmt(tdt)} s", fontsize=9)
    fig.tight_layout()
    suffix = "_zoom" if zoom else ""
    fig.savefig(out / f"nnarx_fig4_{name}{suffix}.png", dpi=110)
    plt.close(fig)


#: The Fig. 4-style plots the report draws: (scenario, seed, zoom).
FIG4 = (("V3_stuck_at_0_t300", 0, None), ("P1_stuck_at_1_t300", 0, None),
        ("level1_bias_3sigma_t1000", 0, (950, 1100)))


# -- Markdown --------------------------------------------------------------------------------
def fmt(value: Any, digits: int = 0) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "ND"
    return f"{value:.{digits}f}" if isinstance(value, float) else str(value)


def pct(value: float | None) -> str:
    return "-" if value is None or math.isnan(value) else f"{100 * value:.1f} %"


def plus_offset(value: float | None, digits: int = 0) -> str:
    """A first crossing (0 = the onset step) on the paper's scale (+1 s)."""
    return "ND" if value is None or math.isnan(value) else f"{value + OFFSET_S:.{digits}f}"


def markdown(result: dict[str, Any], wall_s: float) -> str:
    log, run, sc = result["training"], result["training_run"], result["scenarios"]
    n_seeds = result["args"]["n_seeds"]
    a, d = log["args"], log["data"]
    own = log["readings"]["own"]
    labels = result["readings"]
    ff = result["fault_free"]
    lines: list[str] = []
    add = lines.append
    add(f"# messai2005 reproduction: NNARX residual detector on {result['env_id']}\n")
    add("Generated by `python -m baselines.nnarx.report` (or `python -m baselines.report`) from "
        "the committed paper-mode weights (`baselines/nnarx/weights/paper/`; "
        f"`{run['command']}` retrains them bit for bit in {run['train_wall_s']:.0f} s wall time "
        f"on a shared {run['machine']['cpu_count']}-core machine, `training_run.json`). Do not "
        "edit by hand.\n")
    add(wall_time_line(wall_s, "this report") + "\n")
    add("## Setup\n")
    add(f"* Plant: `{result['env_id']}` (messai2005's fixed plant: A = "
        f"{PLANT_PARAMETERS.pipe_section_m2:g} m^2, level noise sigma = {NOISE_STD_M:g} m, 1 s "
        "sampling, Table 1 controller with the documented swap of two cells; observations equal "
        "`TwoTanks-Fault-v0`'s bit for bit).")
    h0 = {role: "h1 = h2 = {:g} m".format(*d[role]["initial_level_m"])
          for role in ("identification", "validation", "threshold")}
    add(f"* Training data (fault-free, action 0): identification run seed "
        f"{d['identification']['seed']} from {h0['identification']}, validation run seed "
        f"{d['validation']['seed']} from {h0['validation']}, threshold run seed "
        f"{d['threshold']['seed']} from {h0['threshold']}; {a['n_samples']} samples each.")
    add(f"* Models, two readings of the paper's '21 input neurons that receive the last three "
        "outputs of the sensors as well as last three state of the valves': per tank a "
        f"{own['n_in']}-{own['n_hidden']}-1 net on that tank's own level (3 lags) and the six "
        "actuator commands (3 lags each), the paper's count, and a "
        f"{log['readings']['both']['n_in']}-{own['n_hidden']}-1 net on both levels (NN1 cannot "
        "see h2, which drives the V3 and V4 flows). Delay n_k = 1 (the commands observed at "
        "step k act on k..k+1), tanh hidden units, linear output; Levenberg-Marquardt from "
        f"{a['n_inits']} random starts, at most {a['max_iter']} iterations each (the paper: "
        f"5000; see below), best start by validation RMS. Training seed {a['seed']}.")
    add("* Two readings of how the nets are used ('used in order to simulate the system "
        "behaviour', §IV.C): one-step predictors fed the measured levels (the detector), and "
        "free-running simulators fed their own level predictions from the fault runs' start "
        f"h = {PLANT_PARAMETERS.initial_level_m} m (thresholds refitted the same way on the "
        "threshold run). Four readings in all: " + "; ".join(f"`{k}` = {v}"
                                                            for k, v in labels.items()) + ".")
    add("* Detector (reading `one_step_own`): r_i(k) = h_i(k) - NN_i(k); r_i fires outside its "
        "[0.5 %, 99.5 %] fault-free quantiles (threshold run), i.e. P = "
        f"{FALSE_ALARM:.0%} per step per residual. Class: NN1 only -> `level1_bias` (1), NN2 "
        "only -> `level2_bias` (2), both -> `V3_stuck_at_0` (7) if V3 was commanded open at "
        "k-1, else `V3_stuck_at_1` (8).")
    add(f"* Fault runs: the 40 cells of Tables 2-7 (`fdi_gym.faults.two_tanks.PAPER_SCENARIOS`)"
        f" and `nominal`, each with env seeds {result['seeds'][0]}..{result['seeds'][-1]} "
        f"({n_seeds} episodes per scenario; the same seeds for every scenario), "
        f"{EPISODE_STEPS} steps, benchmark zone t_on = {result['zone']['t_on']} .. "
        f"t_hor = {result['zone']['t_hor']}.\n")
    add("## Metric definitions\n")
    add("* **first crossing + 1 s** (our reading of the paper's \"detection time\", on the "
        "paper's scale): 1 + the steps from the onset t_from to the first step k >= t_from at "
        "which that NN's residual is outside its thresholds. The paper's smallest entry is "
        f"1 s, ours would be 0 (the onset step itself): the paper counts from 1, so we add "
        f"{OFFSET_S} s. ND: no crossing before t_hor.")
    add("* **share within the paper's time**: share of seeds whose first crossing + 1 s is at "
        "most the paper's entry.")
    add("* **first alarm** (`fdi_gym.metrics`, counted from 0): the detector's decision (either"
        " residual), any class. **t_dt**: from t_from to the start of the *permanent* alarm "
        "(the final alarm-on run lasting to t_hor); ND if the alarm is off at t_hor.")
    add("* **r_fd**: share of alarm-on steps in [t_on, t_from) (whole zone for nominal runs); "
        "**r_td**: share of alarm-on steps in [t_from, t_hor]; **r_ti**: share of the "
        "alarm-on steps after the onset with the right class.")
    add("* **pre-onset fired**: share of episodes in which that NN fired at least once in "
        "[t_on, t_from) -- what the paper may have called FD (false detection).\n")

    add("## Identification and validation error against the noise level\n")
    add(f"sigma = {NOISE_STD_M:g} m is the sensor noise. A one-step predictor from noisy past "
        "levels cannot beat sigma * sqrt(1 + sum (d yhat / d y_j(k-i))^2) over its level inputs "
        "(its own target's noise plus the noise it propagates; sensitivities averaged over the "
        "validation set). 'after 300 s' leaves out the validation run's start, a region the "
        "identification run never visits.\n")
    add("| inputs | model | train RMS (m) | validation RMS (m) | validation after 300 s (m) | "
        "threshold-run residual std (m) | noise-limited bound (m) |")
    add("|---|---|---|---|---|---|---|")
    for li, reading in log["readings"].items():
        for t in ("1", "2"):
            e = reading["tanks"][t]
            add(f"| {li} ({reading['n_in']}) | NN{t} | {e['train_rms_m']:.5f} | "
                f"{e['validation_rms_m']:.5f} | {e['validation_rms_after_300_m']:.5f} | "
                f"{e['threshold_run_residual_std_m']:.5f} | {e['ideal_residual_std_m']:.5f} |")
    add("")
    for t in ("1", "2"):
        starts = own["tanks"][t]["starts"]
        vals = sorted(s["validation_rms_m"] for s in starts)
        kept = next(s for s in starts if s["validation_rms_m"] == vals[0])
        hist = kept["train_rms_history_m"]
        checkpoints = [i for i in (10, 30, 50, 100) if i < len(hist)]
        add(f"NN{t} (own level): validation RMS over the {len(starts)} starts: best "
            f"{vals[0]:.5f}, median {vals[len(vals) // 2]:.5f}, worst {vals[-1]:.5f} m. Training "
            "RMS of the kept start after "
            + ", ".join(f"{i} iterations: {hist[i]:.6f}" for i in checkpoints)
            + f"; final {hist[-1]:.6f} m (stop: {kept['stop_reason']}).")
    lm = run["timings"]
    add(f"\nIteration budget: the paper allows 5000 LM iterations per start; here one iteration "
        f"of the {own['n_in']}-{own['n_hidden']}-1 net on {lm['n_train_samples']} samples took "
        f"{lm['lm_seconds_per_iteration']:.3f} s (measured in the training run: "
        f"{lm['lm_own']['iterations']} iterations in {lm['lm_own']['wall_s']:.0f} s, shared "
        "machine), and the training RMS no longer moves in the 4th significant digit after "
        f"~100 iterations (numbers above), so the cap is {a['max_iter']}. Figures: "
        "`nnarx_tank1_prediction.png`, `nnarx_tank2_prediction.png` (like the paper's "
        "Figs. 1-2 a/b), `nnarx_residual_histograms.png` (Figs. 1-2 c).\n")

    if log["obs"]:
        add("## Optimal Brain Surgeon structure check\n")
        add(f"Oversized start: {OBS_N_A} lags of the tank's level and {OBS_N_B} lags of all six "
            f"actuators ({OBS_N_A + 6 * OBS_N_B} inputs; the paper's 'n_e = n_a + 2 n_b' cannot "
            f"be read literally with six actuators), {OBS_N_HIDDEN} tanh units; LM from "
            f"{a['obs_inits']} starts (at most {a['obs_max_iter']} iterations); then OBS "
            "(saliency w_q^2 / (2 [H^-1]_qq), Gauss-Newton Hessian, exact inverse), one "
            f"connection at a time, {a['obs_retrain_iter']} LM iterations after each removal, "
            "biases never removed, stop when the validation RMS exceeds the best seen by more "
            f"than {100 * a['obs_tolerance']:g} %.\n")
        add("| model | weights start -> kept | validation RMS start -> kept (m) | live hidden "
            "units | inputs still connected |")
        add("|---|---|---|---|---|")
        for t, o in log["obs"].items():
            add(f"| NN{t} | {o['n_weights_start']} -> {o['n_weights_kept']} | "
                f"{o['validation_rms_start_m']:.5f} -> {o['validation_rms_kept_m']:.5f} | "
                f"{o['live_hidden_units']} | {', '.join(o['inputs_used'])} |")
        add("\nThe detector uses the paper's chosen nets (fully connected), not the pruned "
            "oversized nets; the OBS run is the structure check the paper describes.\n")

    add("## Thresholds and fault-free false alarms\n")
    nominal = sc["nominal"]
    add(f"Known controller modes (codes 8 P1 + 4 V1 + 2 V3 + V4 present in the identification "
        f"run): {log['modes_seen']}. The one-step detector abstains (no residual, no alarm) "
        f"while its regressor holds any other mode: on {pct(1 - log['threshold_run_known_share'])}"
        f" of the threshold run and on {pct(nominal['abstained_mean'])} of the zone of the "
        "nominal fault runs (mostly the start-up mode, all of P1, V1, V3, V4 closed, which the "
        "identification run never visits). The free-running readings never abstain.\n")
    add("| reading | thresholds NN1 (m) | thresholds NN2 (m) | residual std NN1, NN2 (m) | "
        "validation after 300 s RMS NN1, NN2 (m) | nominal firing rate NN1, NN2 | mean "
        "nominal residual (residual stds) |")
    add("|---|---|---|---|---|---|---|")
    for key, f in ff.items():
        th = f["thresholds_m"]
        add(f"| {key} | [{th['low'][0]:.4f}, {th['high'][0]:.4f}] | "
            f"[{th['low'][1]:.4f}, {th['high'][1]:.4f}] | "
            f"{f['threshold_run_residual_std_m'][0]:.4f}, "
            f"{f['threshold_run_residual_std_m'][1]:.4f} | "
            f"{f['validation_after_300_rms_m'][0]:.4f}, {f['validation_after_300_rms_m'][1]:.4f}"
            f" | {pct(f['nominal_firing_rate'][0])}, {pct(f['nominal_firing_rate'][1])} | "
            f"{f['nominal_mean_residual_in_std'][0]:+.3f}, "
            f"{f['nominal_mean_residual_in_std'][1]:+.3f} |")
    add(f"\nThe detector (either residual) alarms on r_fd = {pct(nominal['r_fd_mean'])} of the "
        f"nominal runs' zone steps. A per-step rule with P = {FALSE_ALARM:.0%} alarms every "
        f"~{1 / FALSE_ALARM:.0f} s on average in a fault-free run, so before an onset "
        "pre-onset alarms are the rule, and the alarm flaps after an onset too.\n")

    keys = [r.key for r in READINGS]
    for tank, table in ((1, 2), (2, 3)):
        add(f"## Table {table}: bias on level sensor {tank}, detected by NN{tank}\n")
        add("First crossing + 1 s (the paper's scale): seed 0 and the median over the seeds for "
            "the detector's reading, the median for the three other readings; 'within' = share "
            "of seeds within the paper's time.\n")
        add("| onset (s) | bias | paper (s) | one_step_own seed 0 | one_step_own median | "
            "within | " + " | ".join(f"{k} median | within" for k in keys[1:])
            + " | NN pre-onset fired | detector first alarm median |")
        add("|---|---|---|---|---|---|" + "---|---|" * (len(keys) - 1) + "---|---|")
        for onset in PAPER_BIAS_ONSETS:
            for m in PAPER_BIAS_SIGMAS:
                s = sc[f"level{tank}_bias_{m:g}sigma_t{onset}"]
                nn = f"nn{tank}"
                r0 = s["readings"][MAIN.key][nn]
                cells = [f"{plus_offset(s['readings'][k][nn]['first_crossing_median_s'], 1)} | "
                         f"{pct(s['readings'][k][nn].get('within_paper_time_share'))}"
                         for k in keys[1:]]
                add(f"| {onset} | {m:g} sigma | {s['paper']} | "
                    f"{plus_offset(r0['first_crossing_seed0_s'])} | "
                    f"{plus_offset(r0['first_crossing_median_s'], 1)} | "
                    f"{pct(r0.get('within_paper_time_share'))} | " + " | ".join(cells)
                    + f" | {pct(r0['pre_onset_fired_share'])} | "
                    f"{fmt(s['first_alarm_median_s'], 1)} |")
        add("")

    add("## Sensor biases: what any test can detect within the paper's times\n")
    add(f"For each bias cell we measure the information the fault puts into the residual: the "
        "paired shift (fault run minus its fault-free twin, same seed and so the same noise, in "
        f"residual stds) over the first {SHIFT_HORIZON} steps after the onset, and its "
        "Kullback-Leibler divergence per step, shift^2 / 2 nats (Gaussian residual, known "
        "std). The one-step predictor sees the bias as a transient: from t_from + "
        f"{TRANSIENT_STEPS} on the biased level is in the regressor and the prediction follows "
        "it. Any test whose false-alarm probability over the paper's time window (n steps at "
        f"P = {FALSE_ALARM:.0%}) is alpha_n = 1 - (1 - P)^n can detect with probability at most "
        "beta, the largest beta with d(beta || alpha_n) <= the information in the window "
        "(data-processing inequality; exact, `baselines.common.reporting`). Lorden's "
        f"ln(ARL0) = ln {1 / FALSE_ALARM:.0f} = {math.log(1 / FALSE_ALARM):.1f} nats is the "
        "information a sequential test at ARL0 = 100 steps needs on average. Verdict per size: "
        f"'holds' (no single paper cell can be a reliable detection: the best bound < "
        f"{RELIABLE_PROBABILITY:.0%}), 'holds only in aggregate' (single cells possible, all "
        f"the paper's cells together below {AGGREGATE_PROBABILITY:.0%}), 'does not hold'.\n")
    for key in keys:
        add(f"Reading `{key}` ({labels[key]}):\n")
        add("| bias | shift on the onset step (residual stds) | information in the transient "
            f"(first {TRANSIENT_STEPS} steps, nats) | steady shift (residual stds) | Lorden "
            "bound for the steady shift (steps) | best bound over the cells | product of the "
            "cells' bounds | measured share within the paper's time (mean) | verdict |")
        add("|---|---|---|---|---|---|---|---|---|")
        for m in PAPER_BIAS_SIGMAS:
            q = result["sequential_test"][key][f"{m:g}sigma"]
            shares = [c["measured_share"] for c in q["cells"] if "measured_share" in c]
            add(f"| {m:g} sigma | {q['shift_onset_step_mean']:.2f} | "
                f"{q['information_transient_nats_mean']:.2f} | "
                f"{q['steady_shift_in_std_mean']:+.3f} | {fmt(q['lorden_bound_steady_steps'])} |"
                f" {q['best_detection_bound']:.3f} | {q['joint_detection_bound']:.2e} | "
                f"{pct(float(np.mean(shares)))} | {q['verdict']} |")
        add("")
    main_seq = result["sequential_test"][MAIN.key]
    holds = [k for k, q in main_seq.items() if q["verdict"] == "holds"]
    aggregate = [k for k, q in main_seq.items() if q["verdict"] == "holds only in aggregate"]
    fails = [k for k, q in main_seq.items() if q["verdict"] == "does not hold"]
    holds, aggregate, fails = ([k.replace("sigma", " sigma") for k in group]
                               for group in (holds, aggregate, fails))
    add("For the detector's reading: the paper's times cannot be reliable detections for "
        + (", ".join(holds) or "no size") + " (the transient carries "
        + ", ".join(f"{main_seq[k.replace(' ', '')]['information_transient_nats_mean']:.2f}"
                    for k in holds)
        + f" nats against ln {1 / FALSE_ALARM:.0f} = {math.log(1 / FALSE_ALARM):.1f}); only in "
        "aggregate for " + (", ".join(aggregate) or "no size") + "; the claim does not hold for "
        + (", ".join(fails) or "no size") + ", where a detection within the paper's time is "
        "expected.\n")

    add("## Tables 4-7: blocked actuators, per NN\n")
    add("Columns of the paper's tables: blocked at 0 / at 1, from t1 = 300 s / t2 = 500 s. "
        "First crossings + 1 s (medians over the seeds). 'post-onset rate' is the share of "
        "steps in [t_from, t_hor] at which that NN fires (detector reading; about 1 % when the "
        "fault leaves the residual unchanged); 'steady shift' the mean residual after the "
        "onset in residual stds.\n")
    add("| fault | NN | blocked at | onset (s) | paper (s) | " + " | ".join(keys)
        + " | pre-onset fired | post-onset rate | steady shift |")
    add("|---|---|---|---|---|" + "---|" * len(keys) + "---|---|---|")
    for act in PAPER_STUCK_ACTUATORS:
        for nn in (1, 2):
            for value, onset in ACTUATOR_COLUMNS:
                s = sc[f"{act}_stuck_at_{value}_t{onset}"]
                key = f"nn{nn}"
                r0 = s["readings"][MAIN.key][key]
                add(f"| {act} | NN{nn} | {value} | {onset} | {s['paper'][str(nn)]} | "
                    + " | ".join(plus_offset(s["readings"][k][key]["first_crossing_median_s"], 1)
                                 for k in keys)
                    + f" | {pct(r0['pre_onset_fired_share'])} | "
                    f"{pct(r0['post_onset_rate_mean'])} | {r0['steady_shift_mean']:+.3f} |")
    add("")

    add("## The paper's oddities: identical times for blocked at 0 and blocked at 1\n")
    add("messai2005 gives the same time for both blocking values in several cells (below: "
        "'paper identical'). Two different faults giving the same first crossing to the second "
        "is unlikely unless the crossing is not caused by either fault. Measured (detector "
        "reading): the share of seeds whose first crossings are identical for both values, and "
        "the share identical *and* equal to the fault-free twin's first crossing after the same "
        "instant (a crossing neither fault caused).\n")
    add("| actuator | NN | onset (s) | paper at 0, at 1 | paper identical | ours identical | "
        "ours identical and fault-free | start-up mode at the onset |")
    add("|---|---|---|---|---|---|---|---|")
    for o in result["oddities"].values():
        add(f"| {o['actuator']} | NN{o['nn']} | {o['onset']} | {o['paper'][0]}, {o['paper'][1]} "
            f"| {'yes' if o['paper_identical'] else 'no'} | {pct(o['identical_share'])} | "
            f"{pct(o['identical_fault_free_share'])} | {pct(o['startup_mode_at_onset_share'])} |")
    add("")

    add("## The detector on the 40 paper scenarios (`fdi_gym.metrics`)\n")
    add("| scenario | class | first alarm median (s) | t_dt median (s) | detected share | "
        "r_fd | r_td | r_ti | abstained after onset |")
    add("|---|---|---|---|---|---|---|---|---|")
    names = result["class_names"]
    for name, s in sc.items():
        if name == "nominal":
            continue
        cls = s["fault_class"]
        add(f"| {name} | {cls} ({names[cls]}) | {fmt(s['first_alarm_median_s'], 1)} | "
            f"{fmt(s['t_dt_median_s'], 1)} | {pct(s['detected_share'])} | {pct(s['r_fd_mean'])}"
            f" | {pct(s['r_td_mean'])} | {pct(s['r_ti_mean'])} | "
            f"{pct(s['abstained_post_onset_mean'])} |")
    add("")

    add("## Differences from the paper, and why\n")
    faulty = [n for n in sc if n != "nominal"]
    pre_fired = float(np.mean([sc[n]["pre_onset_alarm_share"] for n in faulty]))
    add("* **Plant.** The pipe section A is not in the paper (ours above); two cells of the "
        "garbled controller table are swapped (documented in the env). The paper does not say "
        "how its fault runs start; ours start in the controller's start-up mode at "
        f"h = {PLANT_PARAMETERS.initial_level_m} m, absent from the identification run (the "
        "one-step detector abstains there; the free-running readings run through it).")
    add(f"* **Training budget.** At most {a['max_iter']} LM iterations per start instead of "
        f"5000 (converged to 4 digits, see above); {a['n_inits']} starts as in the paper.")
    add("* **Thresholds.** The paper gives P = 1 % but not how the thresholds were set; ours "
        "are the empirical 0.5 % / 99.5 % quantiles of a held-out fault-free run.")
    add("* **Detection time.** The paper does not define it. Our closest reading is the first "
        "threshold crossing at or after the onset, shifted by the paper's apparent +1 s; we "
        "report it for seed 0 (one run, like the paper) and as the median over the seeds. With "
        "a memoryless per-step test the alarm flaps, t_dt is rarely defined, and the detector "
        f"alarms before the onset in {pct(pre_fired)} of the fault runs -- by that criterion "
        "most cells would read FD.")
    add("* **Isolation.** The paper's NN1-only / NN2-only / both logic gives classes 1, 2 and "
        "7/8 only, so actuator faults other than V3 are never isolated correctly (r_ti = 0).")
    add(f"* **Statistics.** The paper shows one run per cell; we run {n_seeds} seeds per cell, "
        "the same seeds for every cell, and report seed 0 beside the median.\n")
    add("Fig. 4-style plots (residuals, thresholds, decision with t_on, t_from, t_hor): "
        + ", ".join(f"`nnarx_fig4_{n}{'_zoom' if z else ''}.png`" for n, _, z in FIG4) + ".\n")
    return "\n".join(lines) + "\n"


def trim_for_json(result: dict[str, Any]) -> dict[str, Any]:
    """The result without the per-iteration training histories, the OBS paths and the training
    run's timings (they stay in the weight directory; timings differ between trainings)."""
    training = json.loads(json.dumps(result["training"]))
    for reading in training["readings"].values():
        for entry in reading["tanks"].values():
            for start in entry["starts"]:
                start.pop("train_rms_history_m", None)
    for entry in training["obs"].values():
        entry.pop("steps", None)
    return {**{k: v for k, v in result.items() if k != "training_run"}, "training": training}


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
    (out / "nnarx.json").write_text(json.dumps(trim_for_json(result), indent=1) + "\n")
    (out / "nnarx.md").write_text(markdown(result, time.perf_counter() - began))
    return result


def parse_args(argv: list[str] | None = None) -> Args:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    for f in fields(Args):
        if isinstance(f.default, bool):
            parser.add_argument(f"--{f.name.replace('_', '-')}", default=f.default,
                                type=lambda s: s.lower() in ("1", "true", "yes"))
        else:
            parser.add_argument(f"--{f.name.replace('_', '-')}", type=type(f.default),
                                default=f.default)
    return Args(**vars(parser.parse_args(argv)))


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    report(args)
    print(f"wrote {Path(args.out_dir) / 'nnarx.md'}")


if __name__ == "__main__":
    main()
