"""Reproduction report of messai2005 (NNARX residuals on the two-tank system).

    python -m baselines.nnarx.report

writes ``baselines/results/nnarx.md``, ``nnarx.json`` and ``nnarx_*.png`` from the committed
weights: the models' prediction and validation errors against the noise level, the OBS
structure check, and messai2005 Tables 2-7 cell by cell beside our numbers on the same
scenarios (``fdi_gym.faults.two_tanks.PAPER_SCENARIOS``), each run with ``n_seeds`` env seeds.
Everything is deterministic: the same weights give the same files.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from gymnasium.utils.seeding import np_random
from numpy.typing import NDArray
from tqdm.auto import tqdm

from baselines.nnarx.data import IDENTIFICATION, THRESHOLD, VALIDATION, simulate
from baselines.nnarx.detector import DEFAULT_WEIGHTS, NNARXDetector
from baselines.nnarx.train import LOG_FILE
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
EPISODE_STEPS = TwoTanksFaultEnv.episode_steps
ZONE = TwoTanksFaultEnv.benchmark_zone
NOISE_STD_M = 0.01
#: Per-step false-alarm probability of one residual, hence ARL0 = 1 / 0.01 steps.
FALSE_ALARM = 0.01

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


@dataclass
class Args:
    """Report options."""

    n_seeds: int = 20
    out_dir: str = str(RESULTS_DIR)
    weights: str = str(DEFAULT_WEIGHTS)
    progress: bool = True


# -- simulation ------------------------------------------------------------------------------
def simulate_scenarios(names: list[str], seeds: list[int], progress: bool = True):
    """Observations ``(B, EPISODE_STEPS, 8)`` of the named scenarios, row ``i`` = what
    ``env.reset(seed=seeds[i], options={"scenario": names[i]})`` then action 0 gives (the
    batched simulation reproduces the single env bit for bit; the float32 cast is the env's), on
    the paper-faithful plant (``TwoTanks-Fault-Paper-v1``: the reproduction runs in the paper's
    setting)."""
    plant = TwoTanksPlant(TwoTanksParameters(variation="paper"))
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


def pre_onset_rate(fires: NDArray[np.bool_], onset: int) -> float:
    seg = fires[ZONE.t_on : onset]
    return float(seg.mean()) if seg.size else math.nan


def lorden_bound_steps(delta: float) -> float:
    """Lorden's lower bound on the worst mean delay of any detector whose mean time between
    false alarms is ARL0 = 1 / FALSE_ALARM steps, for a mean shift of ``delta`` residual stds
    (KL = delta^2 / 2 nats per step)."""
    return math.log(1.0 / FALSE_ALARM) / (delta**2 / 2.0) if delta > 0 else math.inf


def median_or_nan(values: list[float]) -> float:
    finite = [v for v in values if not math.isnan(v)]
    return float(np.median(finite)) if finite else math.nan


# -- formatting ----------------------------------------------------------------------------
def fmt(value: Any, digits: int = 0) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "ND"
    if isinstance(value, str):
        return value
    return f"{value:.{digits}f}"


def clean(obj: Any) -> Any:
    """JSON-safe copy: NaN/inf -> None, numpy scalars -> Python."""
    if isinstance(obj, dict):
        return {str(k): clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [clean(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        return None if not math.isfinite(float(obj)) else float(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


# -- the analysis --------------------------------------------------------------------------
def analyse(args: Args) -> dict[str, Any]:
    detector = NNARXDetector(args.weights)
    log = json.loads((Path(args.weights).parent / LOG_FILE).read_text())
    seeds = list(range(args.n_seeds))
    sensor_names = [f"level{s}_bias_{m:g}sigma_t{t}" for s in (1, 2) for t in PAPER_BIAS_ONSETS
                    for m in PAPER_BIAS_SIGMAS]
    actuator_names = [f"{a}_stuck_at_{v}_t{t}" for a in PAPER_STUCK_ACTUATORS
                      for v, t in ACTUATOR_COLUMNS]
    names = ["nominal", *sensor_names, *actuator_names]
    rows = [(n, s) for n in names for s in seeds]
    obs, catalogue = simulate_scenarios([n for n, _ in rows], [s for _, s in rows],
                                        args.progress)
    residual_std = np.array([log["tanks"][t]["threshold_run_residual_std_m"] for t in "12"])

    per_row: dict[tuple[str, int], dict[str, Any]] = {}
    for i, (name, seed) in enumerate(tqdm(rows, desc="detect", disable=not args.progress)):
        scenario = catalogue.scenario(name)
        r = detector.residuals(obs[i])
        fires = detector.thresholds.fires(r)
        actions = detector.episode_actions(obs[i])
        onset = scenario.truth_onset_step
        idx = {k: v.item() for k, v in
               episode_indices(actions, scenario.fault_class, onset, ZONE).items()}
        entry: dict[str, Any] = {"indices": idx}
        if scenario.fault_class:
            entry["nn_first_crossing_s"] = [first_crossing(fires[:, j], onset) for j in (0, 1)]
            entry["nn_pre_onset_rate"] = [pre_onset_rate(fires[:, j], onset) for j in (0, 1)]
            entry["nn_post_onset_rate"] = [float(fires[onset : ZONE.t_hor + 1, j].mean())
                                           for j in (0, 1)]
            # Residual shift in residual stds: on the onset step itself (the bias is not yet
            # in the regressor) and after the regressor has filled with biased samples.
            entry["shift_onset_step"] = (r[onset] / residual_std).tolist()
            entry["shift_steady"] = (np.nanmean(r[onset + 3 : ZONE.t_hor + 1], axis=0)
                                     / residual_std).tolist()
            entry["abstained_post_onset"] = float(np.isnan(r[onset : ZONE.t_hor + 1, 0]).mean())
        else:
            entry["nn_rate"] = fires[ZONE.t_on : ZONE.t_hor + 1].mean(axis=0).tolist()
            entry["residual_mean"] = (np.nanmean(r[ZONE.t_on:], axis=0) / residual_std).tolist()
            entry["abstained"] = float(np.isnan(r[ZONE.t_on : ZONE.t_hor + 1, 0]).mean())
        per_row[(name, seed)] = entry

    scenarios: dict[str, Any] = {}
    for name in names:
        entries = [per_row[(name, s)] for s in seeds]
        idx = [e["indices"] for e in entries]
        summary: dict[str, Any] = {
            "fault_class": catalogue.scenario(name).fault_class,
            "r_fd_mean": float(np.nanmean([i["r_fd"] for i in idx])),
        }
        if name != "nominal":
            summary.update({
                "first_alarm_seed0_s": idx[0]["first_alarm"],
                "first_alarm_median_s": median_or_nan([i["first_alarm"] for i in idx]),
                "t_dt_seed0_s": idx[0]["t_dt"],
                "t_dt_median_s": median_or_nan([i["t_dt"] for i in idx]),
                "detected_share": float(np.mean([i["detected"] for i in idx])),
                "pre_onset_alarm_share": float(np.mean([i["r_fd"] > 0 for i in idx])),
                "r_td_mean": float(np.mean([i["r_td"] for i in idx])),
                "r_ti_mean": float(np.nanmean([i["r_ti"] for i in idx]))
                if any(not math.isnan(i["r_ti"]) for i in idx) else math.nan,
                "isolation_accuracy_mean": float(np.mean([i["isolation_accuracy"]
                                                          for i in idx])),
                "abstained_post_onset_mean": float(np.mean([e["abstained_post_onset"]
                                                            for e in entries])),
            })  # fmt: skip
            for j in (0, 1):
                nn = f"nn{j + 1}"
                crossings = [e["nn_first_crossing_s"][j] for e in entries]
                summary[f"{nn}_first_crossing_seed0_s"] = crossings[0]
                summary[f"{nn}_first_crossing_median_s"] = median_or_nan(crossings)
                summary[f"{nn}_first_crossing_within_3s_share"] = float(
                    np.mean([c <= 3 for c in crossings]))
                summary[f"{nn}_pre_onset_rate_mean"] = float(
                    np.nanmean([e["nn_pre_onset_rate"][j] for e in entries]))
                summary[f"{nn}_pre_onset_fired_share"] = float(
                    np.mean([e["nn_pre_onset_rate"][j] > 0 for e in entries]))
                summary[f"{nn}_post_onset_rate_mean"] = float(
                    np.mean([e["nn_post_onset_rate"][j] for e in entries]))
                summary[f"{nn}_shift_onset_step_mean"] = float(
                    np.mean([e["shift_onset_step"][j] for e in entries]))
                summary[f"{nn}_shift_steady_mean"] = float(
                    np.mean([e["shift_steady"][j] for e in entries]))
        else:
            summary["nn_rate_mean"] = np.mean([e["nn_rate"] for e in entries], axis=0).tolist()
            summary["residual_mean_in_std"] = np.mean([e["residual_mean"] for e in entries],
                                                      axis=0).tolist()
            summary["abstained_mean"] = float(np.mean([e["abstained"] for e in entries]))
        scenarios[name] = summary

    lorden = {f"{m:g}sigma": {
        "delta_on_onset_step": m * NOISE_STD_M / residual_std.tolist()[0],
        "bound_steps_full_shift": [lorden_bound_steps(m * NOISE_STD_M / s) for s in residual_std],
    } for m in PAPER_BIAS_SIGMAS}  # fmt: skip
    for m in PAPER_BIAS_SIGMAS:
        steady = [scenarios[f"level{t}_bias_{m:g}sigma_t{o}"][f"nn{t}_shift_steady_mean"]
                  for t in (1, 2) for o in PAPER_BIAS_ONSETS]
        lorden[f"{m:g}sigma"]["steady_shift_in_std_mean"] = float(np.mean(steady))
        lorden[f"{m:g}sigma"]["bound_steps_steady_shift"] = lorden_bound_steps(
            abs(float(np.mean(steady))))
    return {"args": {k: v for k, v in asdict(args).items() if k in ("n_seeds",)},
            "seeds": seeds, "zone": {"t_on": ZONE.t_on, "t_hor": ZONE.t_hor},
            "training": log, "residual_std_m": residual_std.tolist(), "scenarios": scenarios,
            "lorden": lorden, "class_names": list(catalogue.class_names)}


# -- figures -------------------------------------------------------------------------------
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
            ax.set_title(f"NN{tank}, {name} set (h0 = {1.0 if name == 'validation' else 0.0})",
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
            ax.hist(r, bins=80, range=(-0.06, 0.06), color="C0")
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
    idx = episode_indices(actions, scenario.fault_class, scenario.onset_step, ZONE)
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
    for a in axes:
        for v, style in ((ZONE.t_on, ":"), (scenario.onset_step, "--"), (ZONE.t_hor, ":")):
            a.axvline(v, color="C2", ls=style, lw=1.0)
        if zoom:
            a.set_xlim(*zoom)
    ymax = ax.get_ylim()[1]
    for v, label in ((ZONE.t_on, "t_on"), (scenario.onset_step, "t_from"), (ZONE.t_hor, "t_hor")):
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


# -- Markdown --------------------------------------------------------------------------------
def pct(value: float) -> str:
    return "-" if value is None or math.isnan(value) else f"{100 * value:.1f} %"


def markdown(result: dict[str, Any]) -> str:
    log = result["training"]
    sc = result["scenarios"]
    n_seeds = result["args"]["n_seeds"]
    lines: list[str] = []
    add = lines.append
    add("# messai2005 reproduction: NNARX residual detector on TwoTanks-Fault-v1\n")
    add("Generated by `python -m baselines.nnarx.report` from the committed weights "
        "(`baselines/nnarx/weights/`, retrained bit for bit by "
        f"`python -m baselines.nnarx.train --seed {log['args']['seed']}`). Do not edit by "
        "hand.\n")
    add("## Setup\n")
    add("* Plant: `TwoTanks-Fault-v1` defaults (A = 2.3e-5 m^2, level noise sigma = 0.01 m, "
        "1 s sampling, Table 1 controller with the documented swap of two cells).")
    d = log["data"]
    add(f"* Training data (fault-free, action 0): identification run seed "
        f"{d['identification']['seed']} from h1 = h2 = 0, validation run seed "
        f"{d['validation']['seed']} from h1 = h2 = 1, "
        f"threshold run seed {d['threshold']['seed']} from h1 = h2 = 0.5 m; 5000 samples each.")
    a = log["args"]
    add(f"* Models: per tank a 21-8-1 NNARX net (inputs: that tank's level at k-1, k-2, k-3 and "
        f"the six actuator commands at k-1, k-2, k-3; delay n_k = 1 because the commands "
        f"observed at step k act on k..k+1), tanh hidden units, linear output; "
        f"Levenberg-Marquardt from {a['n_inits']} random starts, at most {a['max_iter']} "
        f"iterations each (the paper: 5000; see below), best start by validation RMS. "
        f"Training seed {a['seed']}.")
    add("* Detector: r_i(k) = h_i(k) - NN_i(k); r_i fires outside its [0.5 %, 99.5 %] "
        "fault-free quantiles (threshold run), i.e. P = 1 % per step per residual. Class: "
        "NN1 only -> `level1_bias` (1), NN2 only -> `level2_bias` (2), both -> "
        "`V3_stuck_at_0` (7) if V3 was commanded open at k-1, else `V3_stuck_at_1` (8).")
    add(f"* Fault runs: the 40 cells of Tables 2-7 (`fdi_gym.faults.two_tanks.PAPER_SCENARIOS`)"
        f" and `nominal`, each with env seeds {result['seeds'][0]}..{result['seeds'][-1]} "
        f"({n_seeds} episodes per scenario; the same seeds for every scenario), start "
        f"h1 = h2 = 0.5 m, 5000 steps, benchmark zone t_on = {result['zone']['t_on']} .. "
        f"t_hor = {result['zone']['t_hor']}.\n")
    add("## Metric definitions\n")
    add("* **NN first crossing** (our reading of the paper's \"detection time\"): steps (= s) "
        "from the onset t_from to the first step k >= t_from at which that NN's residual is "
        "outside its thresholds. 0 means the onset step itself. ND: no crossing before t_hor.")
    add("* **first alarm** (`fdi_gym.metrics`): the same for the detector's decision (either "
        "residual), any class.")
    add("* **t_dt** (patan2007 Fig. 4, `fdi_gym.metrics`): from t_from to the start of the "
        "*permanent* alarm (the final alarm-on run that lasts to t_hor). ND if the alarm is off "
        "at t_hor.")
    add("* **r_fd**: share of alarm-on steps in [t_on, t_from) (whole zone for nominal runs); "
        "**r_td**: share of alarm-on steps in [t_from, t_hor]; **r_ti**: share of the "
        "alarm-on steps after the onset with the right class.")
    add("* **pre-onset fired**: share of episodes in which that NN fired at least once in "
        "[t_on, t_from) -- what the paper may have called FD (false detection).\n")

    add("## Identification and validation error against the noise level\n")
    add("sigma = 0.01 m is the sensor noise. A one-step predictor from noisy past levels "
        "cannot beat sigma * sqrt(1 + sum_i (d yhat / d y(k-i))^2) (its own target's noise "
        "plus the noise it propagates from the level inputs; sensitivities averaged over the "
        "validation set). 'after 300 s' leaves out the validation run's start from "
        "h = 1 m, a region the identification run (from 0 m, then inside the control bands) "
        "never visits.\n")
    add("| model | train RMS (m) | validation RMS (m) | validation after 300 s (m) | "
        "threshold-run residual std (m) | noise-limited bound (m) | sigma (m) |")
    add("|---|---|---|---|---|---|---|")
    for t in ("1", "2"):
        e = log["tanks"][t]
        add(f"| NN{t} | {e['train_rms_m']:.5f} | {e['validation_rms_m']:.5f} | "
            f"{e['validation_rms_after_300_m']:.5f} | {e['threshold_run_residual_std_m']:.5f} |"
            f" {e['ideal_residual_std_m']:.5f} | 0.01 |")
    add("")
    for t in ("1", "2"):
        starts = log["tanks"][t]["starts"]
        vals = sorted(s["validation_rms_m"] for s in starts)
        hist = next(s for s in starts if s["validation_rms_m"] == vals[0])["train_rms_history_m"]
        checkpoints = [i for i in (10, 30, 50, 100) if i < len(hist)]
        add(f"NN{t}: validation RMS over the {len(starts)} starts: best {vals[0]:.5f}, median "
            f"{vals[len(vals) // 2]:.5f}, worst {vals[-1]:.5f} m. Training RMS of the kept "
            "start after " + ", ".join(f"{i} iterations: {hist[i]:.6f}" for i in checkpoints)
            + f"; final {hist[-1]:.6f} m (stop: "
            + next(s for s in starts if s["validation_rms_m"] == vals[0])["stop_reason"] + ").")
    add("\nIteration budget: the paper allows 5000 LM iterations per start; here one iteration "
        "of a 21-8-1 net on 4997 samples takes about 0.03 s on one core, and the training RMS "
        "no longer moves in the 4th significant digit after ~100 iterations (numbers above), "
        "so the cap is 100. Figures: `nnarx_tank1_prediction.png`, "
        "`nnarx_tank2_prediction.png` (like the paper's Figs. 1-2 a/b), "
        "`nnarx_residual_histograms.png` (Figs. 1-2 c).\n")

    add("## Optimal Brain Surgeon structure check\n")
    add(f"Oversized start: 5 lags of the tank's level and 5 lags of all six actuators (35 inputs;"
        f" the paper's 'n_e = n_a + 2 n_b' with n_a = n_b = 5 cannot be read literally with six "
        f"actuators), 7 tanh units; LM from {a['obs_inits']} starts (at most "
        f"{a['obs_max_iter']} iterations); then OBS (saliency w_q^2 / (2 [H^-1]_qq), Gauss-Newton"
        f" Hessian, exact inverse), one connection at a time, {a['obs_retrain_iter']} LM "
        f"iterations after each removal, biases never removed, stop when the validation RMS "
        f"exceeds the best seen by more than {100 * a['obs_tolerance']:g} %.\n")
    add("| model | weights start -> kept | validation RMS start -> kept (m) | live hidden units |"
        " inputs still connected |")
    add("|---|---|---|---|---|")
    for t in ("1", "2"):
        o = log["tanks"][t]["obs"]
        add(f"| NN{t} | {o['n_weights_start']} -> {o['n_weights_kept']} | "
            f"{o['validation_rms_start_m']:.5f} -> {o['validation_rms_kept_m']:.5f} | "
            f"{o['live_hidden_units']} | {', '.join(o['inputs_used'])} |")
    add("\nThe detector uses the paper's chosen 21-8-1 nets (fully connected), not the pruned "
        "oversized nets; the OBS run is the structure check the paper describes, and its "
        "surviving inputs say which lags the data support.\n")

    add("## Thresholds and fault-free false alarms\n")
    thr = log["thresholds_m"]
    nominal = sc["nominal"]
    add(f"Known controller modes (codes 8 P1 + 4 V1 + 2 V3 + V4 present in the identification "
        f"run): {log['modes_seen']}. The detector abstains (no residual, no alarm) while its "
        f"regressor holds any other mode: on {pct(1 - log['threshold_run_known_share'])} of the "
        f"threshold run and on {pct(nominal['abstained_mean'])} of the zone of the nominal fault "
        "runs -- mostly the start-up mode (all of P1, V1, V3, V4 closed at h = 0.5 m, held by "
        "the controller until a level leaves its band), which the paper's identification run "
        "from h = 0 never visits and in which the nets extrapolate with residuals of several "
        "noise sigmas. Thresholds come from the threshold run's known-mode steps.\n")
    add(f"Thresholds (m): NN1 [{thr['low'][0]:.5f}, {thr['high'][0]:.5f}], NN2 "
        f"[{thr['low'][1]:.5f}, {thr['high'][1]:.5f}]. On the {n_seeds} nominal fault runs "
        f"(seeds as above, not used for the thresholds): NN1 fires on "
        f"{pct(nominal['nn_rate_mean'][0])}, NN2 on {pct(nominal['nn_rate_mean'][1])} of the "
        f"zone's steps; the detector (either residual) alarms on r_fd = "
        f"{pct(nominal['r_fd_mean'])} of the steps. Mean residuals on these runs: "
        f"{nominal['residual_mean_in_std'][0]:+.3f} and {nominal['residual_mean_in_std'][1]:+.3f}"
        " residual stds. A per-step rule with P = 1 % alarms every ~100 s on average in a "
        "fault-free run, so over the 200-2900 s before an onset pre-onset alarms are the rule, "
        "and the alarm flaps after an onset too.\n")

    for tank, table in ((1, 2), (2, 3)):
        add(f"## Table {table}: bias on level sensor {tank}, detected by NN{tank}\n")
        add("| onset (s) | bias | paper (s) | NN first crossing, seed 0 | median | "
            "share <= 3 s | NN pre-onset fired | detector first alarm median | "
            "t_dt median (detected share) |")
        add("|---|---|---|---|---|---|---|---|---|")
        for onset in PAPER_BIAS_ONSETS:
            for col, m in enumerate(PAPER_BIAS_SIGMAS):
                s = sc[f"level{tank}_bias_{m:g}sigma_t{onset}"]
                nn = f"nn{tank}"
                add(f"| {onset} | {m:g} sigma | {PAPER_SENSOR[tank][onset][col]} | "
                    f"{fmt(s[nn + '_first_crossing_seed0_s'])} | "
                    f"{fmt(s[nn + '_first_crossing_median_s'], 1)} | "
                    f"{pct(s[nn + '_first_crossing_within_3s_share'])} | "
                    f"{pct(s[nn + '_pre_onset_fired_share'])} | "
                    f"{fmt(s['first_alarm_median_s'], 1)} | {fmt(s['t_dt_median_s'], 1)} "
                    f"({pct(s['detected_share'])}) |")
        add("")

    add("## Sensor biases against the sequential-test bound\n")
    add("Lorden's bound: any detector whose mean time between false alarms is ARL0 steps needs"
        " at least ln(ARL0) / KL steps on average (worst case) to detect a persistent mean "
        "shift of delta residual stds, KL = delta^2 / 2. A per-step test at P = 1 % has "
        "ARL0 = 100 steps, ln(ARL0) = 4.6. For the NNARX residual a step bias b is *not* a "
        "persistent shift: on the onset step the residual jumps by b (delta = b / residual std),"
        " but from k = t_from + 3 on the biased level is also in the regressor and the "
        "prediction follows it, leaving only the steady shift measured below.\n")
    add("| bias | delta on the onset step | bound for a persistent shift of that size (steps) |"
        " measured steady shift (residual stds, mean) | bound for the steady shift (steps) |")
    add("|---|---|---|---|---|")
    for m in PAPER_BIAS_SIGMAS:
        lo = result["lorden"][f"{m:g}sigma"]
        add(f"| {m:g} sigma | {lo['delta_on_onset_step']:.2f} | "
            f"{lo['bound_steps_full_shift'][0]:.1f} | {lo['steady_shift_in_std_mean']:+.3f} | "
            f"{fmt(lo['bound_steps_steady_shift'], 0)} |")
    add("\nThe paper's 1-3 s for 0.5-0.8 sigma biases lies far below the bound for a persistent"
        " shift of that size (tens of steps), so those numbers cannot be reliable "
        "detections at P = 1 %; they are consistent with a first threshold crossing, which at a "
        "1 % per-step rate (2 % for either residual) also happens by chance within a few steps "
        "of any instant. For 3 sigma the bound is ~1 step and a fast first crossing is "
        "expected.\n")

    add("## Tables 4-7: blocked actuators, per NN\n")
    add("Columns of the paper's tables: blocked at 0 / at 1, from t1 = 300 s / t2 = 500 s. "
        "'post-onset rate' is the share of steps in [t_from, t_hor] at which that NN fires "
        "(about 1 % when the fault leaves the residual unchanged).\n")
    add("| fault | NN | blocked at | onset (s) | paper (s) | first crossing, seed 0 | median |"
        " pre-onset fired | post-onset rate | mean residual after onset (residual stds) |")
    add("|---|---|---|---|---|---|---|---|---|---|")
    for act in PAPER_STUCK_ACTUATORS:
        for nn in (1, 2):
            for col, (value, onset) in enumerate(ACTUATOR_COLUMNS):
                s = sc[f"{act}_stuck_at_{value}_t{onset}"]
                key = f"nn{nn}"
                add(f"| {act} | NN{nn} | {value} | {onset} | {PAPER_ACTUATOR[act][nn][col]} | "
                    f"{fmt(s[key + '_first_crossing_seed0_s'])} | "
                    f"{fmt(s[key + '_first_crossing_median_s'], 1)} | "
                    f"{pct(s[key + '_pre_onset_fired_share'])} | "
                    f"{pct(s[key + '_post_onset_rate_mean'])} | "
                    f"{s[key + '_shift_steady_mean']:+.3f} |")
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
    nominal_rates = nominal["nn_rate_mean"]
    above, chance = [], []
    for act in PAPER_STUCK_ACTUATORS:
        for value in (0, 1):
            for nn in (1, 2):
                rates = [sc[f"{act}_stuck_at_{value}_t{t}"][f"nn{nn}_post_onset_rate_mean"]
                         for t in PAPER_STUCK_ONSETS]
                label = f"{act} blocked at {value} by NN{nn} ({pct(float(np.mean(rates)))})"
                (above if np.mean(rates) > 3 * nominal_rates[nn - 1] else chance).append(label)
    faulty_names = [n for n in sc if n != "nominal"]
    pre_fired = float(np.mean([sc[n]["pre_onset_alarm_share"] for n in faulty_names]))
    pre_fired_late = float(np.mean([sc[n]["pre_onset_alarm_share"] for n in faulty_names
                                    if int(n.rsplit("_t", 1)[1]) >= 1000]))
    add("* **Plant.** The pipe section A is not in the paper (we use 2.3e-5 m^2); two cells of "
        "the garbled controller table are swapped (documented in the env). Our episodes start "
        "with P1, V1, V3, V4 closed at h = 0.5 m; the paper does not say how its fault runs "
        "start. That start-up mode is absent from the identification run, so the detector "
        "abstains in it (see above) -- the paper's nets, trained on the same kind of run, "
        "would have extrapolated there as ours do.")
    add("* **Training budget.** At most 100 LM iterations per start instead of 5000 "
        "(converged to 4 digits, see above); 20 starts as in the paper. The OBS check starts "
        "from 35 inputs and 7 units (our reading of n_e) with 3 starts; the detector uses the "
        "paper's final 21-8-1 structure unpruned.")
    add("* **Model quality.** The paper reports that its residuals match the added noise; ours "
        "do too: validation RMS within "
        f"{max(log['tanks'][t]['validation_rms_m'] for t in '12') / 0.01:.2f} sigma, close to the"
        " noise-limited bound of a one-step predictor fed with noisy levels.")
    add("* **Thresholds.** The paper gives P = 1 % but not how the thresholds were set; ours "
        "are the empirical 0.5 % / 99.5 % quantiles of a held-out fault-free run (seeded, "
        "known-mode steps). With two residuals the detector's per-step false-alarm rate is "
        "about 2 %.")
    add("* **Detection time.** The paper does not define it. Our closest reading is the first "
        "threshold crossing at or after the onset (0 = the onset step); we report it for seed 0 "
        "(one run, like the paper) and as the median over the seeds, beside the detector's "
        "permanent-decision time t_dt. With a memoryless 1 % per-step test the alarm flaps, so "
        "t_dt is almost never defined (the alarm is off at t_hor), and at least one NN fires "
        f"before the onset in {pct(pre_fired)} of the fault runs (onset >= 1000 s: "
        f"{pct(pre_fired_late)}) -- by that criterion most cells would read FD.")
    share3 = {m: float(np.mean([
        sc[f"level{t}_bias_{m:g}sigma_t{o}"][f"nn{t}_first_crossing_within_3s_share"]
        for t in (1, 2) for o in PAPER_BIAS_ONSETS])) for m in PAPER_BIAS_SIGMAS}
    bound_half_sigma = lorden_bound_steps(0.5 * NOISE_STD_M / result["residual_std_m"][0])
    chance3 = 1.0 - (1.0 - float(np.mean(nominal_rates))) ** 4
    add("* **Sensor biases.** On the onset step the residual jumps by the bias; from the next "
        "steps on the biased readings enter the regressor and the one-step prediction follows "
        "them, leaving a steady shift of a few hundredths of a residual std (table above), so "
        "no test on these residuals can hold a permanent decision (t_dt is ND in every run). "
        "Share of runs whose NN crosses within 0-3 s of the onset: "
        + ", ".join(f"{m:g} sigma {pct(share3[m])}" for m in PAPER_BIAS_SIGMAS)
        + f"; chance alone (4 steps at the fault-free firing rate) gives {pct(chance3)}. The "
        "paper's 1-3 s in almost every cell, small biases included, lies below the "
        f"sequential-test bound ({bound_half_sigma:.0f} steps for a persistent 0.5 sigma "
        "shift) and above what we see.")
    paper_seen = {(act, nn) for act, cells in PAPER_ACTUATOR.items() for nn, row in cells.items()
                  if any(isinstance(v, int) for v in row)}
    ours_seen = {(act, nn) for act in PAPER_STUCK_ACTUATORS for nn in (1, 2)
                 if any(f"{act} blocked at {v} by NN{nn} " in lab for lab in above
                        for v in (0, 1))}
    chance_shift = max(
        (abs(sc[f"{act}_stuck_at_{v}_t{t}"][f"nn{nn}_shift_steady_mean"])
         for act in PAPER_STUCK_ACTUATORS for v in (0, 1) for nn in (1, 2)
         for t in PAPER_STUCK_ONSETS
         if any(lab.startswith(f"{act} blocked at {v} by NN{nn} ") for lab in chance)),
        default=0.0)
    add("* **Blocked actuators.** Residuals fire above chance (post-onset firing rate more than "
        "3x the fault-free rate) for: " + ("; ".join(above) or "none") + ". At chance level: "
        + ("; ".join(chance) or "none") + ". The paper reports a detection time (some cell not "
        "ND/FD) for " + ", ".join(f"{a}/NN{n}" for a, n in sorted(paper_seen)) + "; we see "
        "above-chance firing for " + (", ".join(f"{a}/NN{n}" for a, n in sorted(ours_seen))
                                      or "none") + ". A blocked valve changes a level's rate "
        "by at most a few mm per second, a fraction of the noise per step, and a one-step "
        "predictor fed with the measured levels re-anchors on them every step. For the faults "
        "at chance level the mean residual after the onset stays within "
        f"+-{chance_shift:.2f} residual stds (last column of Tables 4-7): the closed loop keeps "
        "the levels in their bands, so the one-step errors also average out over time. "
        "Only faults that drive a tank away from its band (pump blocked, outlet blocked "
        "closed in these runs) leave residuals a per-step threshold sees. "
        "Where t_dt is "
        "defined for these faults it is close to t_hor - t_from: the flapping alarm happened to"
        " be on at t_hor, not a held decision.")
    add("* **Isolation.** The paper's NN1-only / NN2-only / both logic gives classes 1, 2 and "
        "7/8 only, so actuator faults other than V3 are never isolated correctly (r_ti = 0), "
        "and chance crossings split between classes 1 and 2.")
    add("* **Statistics.** The paper shows one run per cell; we run 20 seeds per cell, the same"
        " seeds for every cell, and report seed 0 beside the median.\n")
    add("Fig. 4-style plots (residuals, thresholds, decision with t_on, t_from, t_hor): "
        "`nnarx_fig4_V3_stuck_at_0_t300.png`, `nnarx_fig4_level1_bias_3sigma_t1000_zoom.png`,"
        " `nnarx_fig4_P1_stuck_at_1_t300.png`.\n")
    return "\n".join(lines) + "\n"


def trim_for_json(result: dict[str, Any]) -> dict[str, Any]:
    """The result without the per-iteration training histories and OBS paths (they stay in
    ``baselines/nnarx/weights/training_log.json``)."""
    training = json.loads(json.dumps(result["training"]))
    for entry in training["tanks"].values():
        for start in entry["starts"]:
            start.pop("train_rms_history_m", None)
        entry["obs"].pop("steps", None)
    return {**result, "training": training}


def report(args: Args) -> dict[str, Any]:
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    result = analyse(args)
    detector = NNARXDetector(args.weights)
    runs = {spec.name: simulate(spec) for spec in (IDENTIFICATION, VALIDATION, THRESHOLD)}
    figure_prediction(detector, runs, out)
    figure_histograms(detector, runs, out)
    figure_fig4(detector, "V3_stuck_at_0_t300", 0, out)
    figure_fig4(detector, "P1_stuck_at_1_t300", 0, out)
    figure_fig4(detector, "level1_bias_3sigma_t1000", 0, out, zoom=(950, 1100))
    (out / "nnarx.json").write_text(json.dumps(clean(trim_for_json(result)), indent=1) + "\n")
    (out / "nnarx.md").write_text(markdown(clean(result)))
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
