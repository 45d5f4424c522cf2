"""Reproduction report of patan2007 (dynamic neural network FDI of the DC motor), paper mode.

    python -m baselines.dynamic_nn.report

writes ``baselines/results/dynamic_nn.md``, ``dynamic_nn.json`` and ``dynamic_nn_*.png`` from
the committed paper-mode weights (``baselines/dynamic_nn/weights/paper/``) on
``DCMotor-Fault-Paper-v1`` (the paper's plant: nominal parameters, current drive, zero load,
2000 rpm, the paper's fault sizes): the model fits (open and closed loop, both optimisers, both
data variants), the density-shaping threshold and the false alarms it gives, and patan2007
Table 2 cell by cell beside our numbers on the same scenarios (``fdi_gym.faults.dc_motor
.PAPER_SCENARIOS``, onset 2000), each run with ``n_seeds`` env seeds, with the comparable
quantities under the paper's own definitions (t_dt dated at the window start, R counting the
classifier's "normal" outputs) and the fault-sign reading decided from the measured residuals,
and a headline of the paper's cells with their verdicts and the rules behind them. The
Markdown is rendered from the JSON as written, so every number of its text is in the JSON
(``tests/test_report_provenance.py``). Deterministic: the same weights give the same files,
except the Markdown's wall-time line (:mod:`baselines.common.reporting`).
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from tqdm.auto import tqdm

from baselines.common.reporting import json_safe, wall_time_line
from baselines.common.training_run import read_training_run
from baselines.dynamic_nn import classifier, data
from baselines.dynamic_nn import model as net
from baselines.dynamic_nn.density import DensityShaper, train_density
from baselines.dynamic_nn.detector import (
    DEFAULT_MIN_EXCEED,
    MIN_EXCEED_ALL,
    PAPER_WEIGHTS,
    WINDOW_STEPS,
    DynamicNNDetector,
)
from baselines.dynamic_nn.train import (
    N_TRAIN,
    STEADY_FROM,
    TRAINING_FILE,
    model_output_v,
    residuals_v,
)
from baselines.dynamic_nn.train import Args as TrainArgs
from fdi_gym.envs import DCMotorFaultEnv
from fdi_gym.faults.dc_motor import PAPER_FAULTS
from fdi_gym.metrics import concat_indices, episode_indices
from fdi_gym.plants.dc_motor import DCMotorParameters

RESULTS_DIR = Path(__file__).resolve().parents[1] / "results"
ENV_ID = data.ENV_IDS["paper"]
ZONE = DCMotorFaultEnv.benchmark_zone
ONSET = data.ONSET_STEP
#: patan2007 Table 2: (r_td, t_dt as the sample of detection or None = undetected, R %, s).
PAPER_TABLE2 = {
    "f11": (0.9995, 2035, 99, 19.51),
    "f12": (0.9995, 2000, 82, 12.60),
    "f13": (0.9988, 2097, 56, 5.78),
    "f14": (0.9395, 2086, 84, 5.45),
    "f15": (0.9923, 2142, 62, 4.07),
    "f16": (0.5245, None, 54, 1.48),
    "f21": (0.9998, 2005, 100, 52.69),
    "f22": (1.0, 2000, 100, 29.24),
    "f23": (0.9997, 2005, 96, 27.30),
    "f24": (0.9993, 2008, 97, 14.56),
}
#: patan2007 §6.1-6.2 numbers of the model and the density unit.
PAPER_DENSITY = {"w": -711.43, "b": -1.26, "x_l": -0.007, "x_r": 0.003, "threshold": 17.341}
EXTRA_SCENARIOS = ("torque_constant_drift_0.3_t2000", "tachometer_dropout_t2000")
#: The fault pairs of Table 2 (same size, both signs), in paper order.
PAIRS = tuple((PAPER_FAULTS[i][0], PAPER_FAULTS[i + 1][0]) for i in range(0, len(PAPER_FAULTS), 2))
CHANGE = {name: change for name, _, change in PAPER_FAULTS}
SIGNAL = {name: signal for name, signal, _ in PAPER_FAULTS}
#: Steps after the onset left out of the steady-state means (the loop's transient).
SETTLE_STEPS = 200
#: What the provenance test (``tests/test_report_provenance.py``) skips in this report's text:
#: the Bell-Sejnowski form of eq. (20).
PROVENANCE_WHITELIST = (r"1 - 2y",)
#: Headline verdicts (stated in the report). r_td is *reproduced* within this many of the
#: paper's (30 of the 3000 post-onset samples, less than the 50-sample window whose dating the
#: paper leaves open) ...
R_TD_TOLERANCE = 0.01
#: ... R within this many percentage points (the paper prints whole percent) ...
R_TOLERANCE_PCT = 1.0
#: ... the density constants w and T_q within this relative difference.
DENSITY_TOLERANCE = 0.1


@dataclass
class Args:
    """Report settings."""

    n_seeds: int = 10
    first_seed: int = data.EVALUATION_SEEDS[0]
    out_dir: str = str(RESULTS_DIR)
    weights_dir: str = str(PAPER_WEIGHTS.parent)


def fault_size(residuals: np.ndarray, alarm: np.ndarray, cutoffs: tuple[float, float]) -> float:
    """Eq. (23), our reading: mean of ``|r| / x_c`` over the alarm-on steps after the onset,
    ``x_c`` the cut-off on the residual's side (the threshold in residual units)."""
    r = residuals[ONSET : ZONE.t_hor + 1][alarm[ONSET : ZONE.t_hor + 1]]
    if r.size == 0:
        return math.nan
    return float(np.mean(np.where(r > 0, r / cutoffs[1], r / cutoffs[0])))


def paper_recognition(
    detector: DynamicNNDetector, residuals: np.ndarray, fault_class: int
) -> float:
    """R the paper's way: the classifier applied to every residual sample in
    ``[t_from, t_hor]``, decoded by eq. (28) over all eleven codes (the fault-free code 0
    included: patan2007 says f16 was "in majority of cases classified as the normal operating
    conditions"), and the share decoded as ``fault_class``."""
    r = residuals[ONSET : ZONE.t_hor + 1]
    out = classifier.forward_numpy(detector.classifier_params, r / detector.classifier_scale)
    decoded = classifier.nearest_code(out, np.arange(len(data.PAPER_CLASSES) + 1))
    return float(np.mean(decoded == fault_class))


def evaluate(
    detector: DynamicNNDetector, scenario: str, args: Args, runs: np.ndarray
) -> dict[str, Any]:
    """Indices of ``scenario`` over the closed-loop episodes ``runs`` ``(n_seeds, T, 5)``."""
    actions = np.stack([detector.episode_actions(x) for x in runs])
    residuals = np.stack([detector.residuals(x) for x in runs])
    if scenario == "nominal":
        fault_class, onset = 0, -1
    else:
        fault_class = DCMotorFaultEnv(variation="paper").catalogue.scenarios[scenario].fault_class
        onset = ONSET
    idx = concat_indices(
        [
            episode_indices(
                actions, np.full(args.n_seeds, fault_class), np.full(args.n_seeds, onset), ZONE
            )
        ]
    )
    out: dict[str, Any] = {
        "scenario": scenario,
        "class": int(fault_class),
        "seeds": [args.first_seed, args.first_seed + args.n_seeds - 1],
    }
    for key in ("r_fd", "r_td", "r_ti", "isolation_accuracy"):
        out[key] = float(np.nanmean(idx[key])) if np.isfinite(idx[key]).any() else math.nan
    out["detected"] = int(idx["detected"].sum())
    for key in ("t_dt", "first_alarm"):
        v = idx[key][np.isfinite(idx[key])]
        out[key + "_median"] = float(np.median(v)) if v.size else math.nan
    # The alarm at the end of a window of WINDOW_STEPS steps, dated at the window's first step.
    out["t_dt_window_start_median"] = out["t_dt_median"] - (WINDOW_STEPS - 1)
    # r_td with that dating (the alarm of step k + WINDOW_STEPS - 1 moved to k; the last
    # window's alarm held to t_hor): the paper's dating, a look-ahead no causal detector has.
    alarm = actions > 0
    ahead = np.minimum(np.arange(alarm.shape[1]) + WINDOW_STEPS - 1, alarm.shape[1] - 1)
    if onset >= 0:
        out["r_td_window_start"] = float(np.mean(alarm[:, ahead][:, ONSET : ZONE.t_hor + 1]))
    else:
        # Where the fault-free alarms fall (zone steps; the same seeds' fault runs equal these
        # runs before their onset).
        steps = np.flatnonzero(alarm[:, ZONE.t_on : ZONE.t_hor + 1].any(axis=0)) + ZONE.t_on
        out["false_alarms"] = {
            "n_alarm_on_steps": int(alarm[:, ZONE.t_on : ZONE.t_hor + 1].sum()),
            "episodes_with_alarm": int(alarm[:, ZONE.t_on : ZONE.t_hor + 1].any(axis=1).sum()),
            "first_step": int(steps[0]) if steps.size else None,
            "last_step": int(steps[-1]) if steps.size else None,
        }
        if steps.size:
            split = int(steps[-1]) + 1
            out["false_alarms"].update(
                {
                    "residual_mean_before_v": float(np.mean(residuals[:, ZONE.t_on : split])),
                    "residual_mean_after_v": float(np.mean(residuals[:, split : ZONE.t_hor + 1])),
                    "exceed_share_before": float(
                        np.mean(exceed_of(detector, residuals)[:, ZONE.t_on : split])
                    ),
                    "exceed_share_after": float(
                        np.mean(exceed_of(detector, residuals)[:, split : ZONE.t_hor + 1])
                    ),
                }
            )
    exceed = detector.shaper.exceeds(residuals)
    lo = ZONE.t_on if onset < 0 else ONSET
    out["exceed_share_after_onset"] = float(np.mean(exceed[:, lo : ZONE.t_hor + 1]))
    out["control_mean_steady_v"] = float(np.mean(runs[:, lo + SETTLE_STEPS :, data.CONTROL]))
    out["residual_mean_steady_v"] = float(np.mean(residuals[:, lo + SETTLE_STEPS :]))
    if onset >= 0:
        out["exceed_share_before_onset"] = float(np.mean(exceed[:, ZONE.t_on : ONSET]))
        sizes = [
            fault_size(r, a > 0, detector.shaper.cutoffs)
            for r, a in zip(residuals, actions, strict=True)
        ]
        out["s"] = float(np.nanmean(sizes)) if np.isfinite(sizes).any() else math.nan
        out["R_paper"] = float(
            np.mean([paper_recognition(detector, r, fault_class) for r in residuals])
        )
        counts = np.bincount(actions[:, ONSET : ZONE.t_hor + 1].ravel(), minlength=13)
        out["decision_counts_after_onset"] = counts.tolist()
    return out


#: The renewed attempt at the density constants: the steps whose fault-free residual gives the
#: steady level (all before any onset) ...
STEADY_REFERENCE_STEPS = (1000, ONSET)
#: ... and the seed of the attempt's own sample draw (the training's is 0).
ATTEMPT_SEED = 0
#: The four models the paper-mode training fits (``training.json``), in its order.
MODEL_NAMES = ("ars_open_loop", "bptt_open_loop", "ars_open_closed", "bptt_open_closed")


def density_runs() -> np.ndarray:
    """The density-shaping runs ``(21, T, 5)``: the training's fault-free closed-loop runs
    (seeds ``data.DENSITY_SEEDS``), simulated once and shared by every model's residuals."""
    seeds = data.fault_free_seeds("paper", "density", TrainArgs().n_density_runs)
    return data.simulate(["nominal"] * len(seeds), seeds, variation="paper")


def settled_density(residuals: np.ndarray) -> dict[str, Any]:
    """Density shaping (eqs. 19-22) trained on the settled part of fault-free ``residuals``
    ``(n_runs, T)`` only, leaving out the model's start-up transient.

    The committed unit is trained on steps ``STEADY_FROM`` .. 4999 of the density runs, and
    the model's transient after the soft start lasts beyond ``STEADY_FROM`` (section 'Density
    shaping'). The transient's end is measured, not chosen: the first step after which the
    ensemble-mean residual stays within one steady-state residual std of its steady level
    (steps :data:`STEADY_REFERENCE_STEPS`, before any onset) up to the onset. The unit is then
    trained exactly as the committed one (same number of samples, learning rate and alpha,
    its own generator seeded :data:`ATTEMPT_SEED`) on the steps from there on."""
    settings = TrainArgs()
    lo, hi = STEADY_REFERENCE_STEPS
    steady_mean = float(np.mean(residuals[:, lo:hi]))
    steady_std = float(np.std(residuals[:, lo:hi]))
    ensemble = residuals.mean(axis=0)[STEADY_FROM:ONSET]
    outside = np.flatnonzero(np.abs(ensemble - steady_mean) > steady_std)
    settled_from = STEADY_FROM + (int(outside[-1]) + 1 if outside.size else 0)
    kept = residuals[:, settled_from:]
    shaper = train_density(
        kept,
        np.random.default_rng(ATTEMPT_SEED),
        n_steps=settings.density_steps,
        learning_rate=settings.density_learning_rate,
        alpha=settings.alpha,
    )
    return {
        "shaper": shaper,
        "record": {
            "settled_from_step": settled_from,
            "committed_from_step": STEADY_FROM,
            "steady_reference_steps": list(STEADY_REFERENCE_STEPS),
            "steady_mean_v": steady_mean,
            "steady_std_v": steady_std,
            "n_runs": int(residuals.shape[0]),
            "w_per_v": shaper.w,
            "b": shaper.b,
            "alpha": shaper.alpha,
            "threshold": shaper.threshold,
            "cutoffs_v": list(shaper.cutoffs),
            "residual_std_v": float(np.std(kept)),
            "residual_mean_v": float(np.mean(kept)),
        },
    }


def narrowest_model(
    tensors: dict[str, np.ndarray], runs: np.ndarray
) -> tuple[str, list[dict[str, Any]]]:
    """The second attempt's model: of the four trained models (``training.json``'s), the one
    whose settled fault-free residual (on the density ``runs``, :func:`density_runs`, steps
    :data:`STEADY_REFERENCE_STEPS`) is
    narrowest. The density test thresholds a residual against its own fault-free density, so
    a constant offset costs it nothing, while the closed-loop RMSE that picks the committed
    model charges it; the spread is what sets the cut-offs. Returns the name and every
    model's settled mean and std."""
    lo, hi = STEADY_REFERENCE_STEPS
    rows: list[dict[str, Any]] = []
    for name in MODEL_NAMES:
        r = residuals_v(tensors[f"model.{name}"], runs)[:, lo:hi]
        rows.append({"model": name, "mean_v": float(r.mean()), "std_v": float(r.std())})
    return min(rows, key=lambda row: row["std_v"])["model"], rows


def exceed_of(detector: DynamicNNDetector, residuals: np.ndarray) -> np.ndarray:
    """Which residual samples are outside the cut-offs (the density-shaping test, eq. 22)."""
    return detector.shaper.exceeds(residuals)


def verdict_r_td(ours: float | None, paper: float) -> str:
    """r_td: within :data:`R_TD_TOLERANCE` of the paper's."""
    return (
        "reproduced"
        if ours is not None and abs(ours - paper) <= R_TD_TOLERANCE
        else ("not reproduced")
    )


def headline(
    rows: list[dict[str, Any]],
    nominal: dict[str, Any],
    density: dict[str, Any],
    cutoffs: list[float],
) -> dict[str, Any]:
    """Table 2 and the density constants against ours, with the verdicts:

    * r_td (dated at the window start, the paper's dating): *reproduced* within
      :data:`R_TD_TOLERANCE`;
    * t_dt: *reproduced* if the paper's sample lies in our median alarm window
      [window start, window end] (the paper's dating within the window is unknown), or if both
      are undetected;
    * R (the paper's way): *reproduced* within :data:`R_TOLERANCE_PCT` points;
    * a fault we never detect is *explained* for r_td and t_dt when its steady residual mean
      lies inside our cut-offs (no window rule alarms on a residual that stays inside them);
    * w and T_q: *reproduced* within :data:`DENSITY_TOLERANCE` relative.
    """
    out = []
    for row in rows:
        p = PAPER_TABLE2[row["scenario"]]
        steady = row["residual_mean_steady_v"]
        inside = cutoffs[0] < steady < cutoffs[1]
        start, end = row["t_dt_window_start_median"], row["t_dt_median"]
        detected = row["detected"] > 0
        r_td = verdict_r_td(row["r_td_window_start"], p[0])
        if p[1] is None:
            t_dt = "reproduced" if not detected else "not reproduced"
        elif detected and math.isfinite(end):
            t_dt = "reproduced" if ONSET + start <= p[1] <= ONSET + end else "not reproduced"
        else:
            t_dt = "not reproduced"
        if not detected and inside:
            r_td = "explained" if r_td != "reproduced" else r_td
            t_dt = "explained" if t_dt != "reproduced" else t_dt
        r = (
            "reproduced"
            if abs(100 * row["R_paper"] - p[2]) <= R_TOLERANCE_PCT
            else ("not reproduced")
        )
        out.append(
            {
                "scenario": row["scenario"],
                "paper": {"r_td": p[0], "t_dt": p[1], "R_pct": p[2]},
                "r_td_window_start": row["r_td_window_start"],
                "r_td_window_end": row["r_td"],
                "t_dt_window": [ONSET + start, ONSET + end] if detected else None,
                "R_pct": 100 * row["R_paper"],
                "steady_residual_mean_v": steady,
                "steady_inside_cutoffs": bool(inside),
                "verdicts": {"r_td": r_td, "t_dt": t_dt, "R": r},
            }
        )
    constants = []
    for key, ours in (("w", density["w_per_v"]), ("threshold", density["threshold"])):
        paper = PAPER_DENSITY[key]
        rel = abs(abs(ours) - abs(paper)) / abs(paper)  # the sign of w is immaterial
        constants.append(
            {
                "quantity": key,
                "paper": paper,
                "ours": ours,
                "relative_difference": rel,
                "verdict": "reproduced" if rel <= DENSITY_TOLERANCE else "not reproduced",
            }
        )
    verdicts = [v for r in out for v in r["verdicts"].values()] + [c["verdict"] for c in constants]
    detection = [r["verdicts"][k] for r in out for k in ("r_td", "t_dt")]
    detection += [c["verdict"] for c in constants]
    return {
        "rows": out,
        "density": constants,
        # Over the r_td, t_dt and density cells only (not R): the renewed attempts' measure.
        "detection_counts": {
            v: detection.count(v) for v in ("reproduced", "explained", "not reproduced")
        },
        "n_cells": len(verdicts),
        "counts": {v: verdicts.count(v) for v in ("reproduced", "explained", "not reproduced")},
        "nominal_r_fd": nominal["r_fd"],
    }


def fault_signs(evaluated: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """Per Table 2 pair: which member's closed-loop residual (and control signal) moves more
    from the fault-free run, against the paper's ordering of the pair by its fault size s (the
    first of each pair has the larger s). Under the '+ first' reading the first member is the
    '+' change; if the '-' member moves the residual more, a '- first' reading fits the paper's
    ordering better."""
    nominal = evaluated["nominal"]
    out = []
    for first, second in PAIRS:
        shift = {
            n: abs(evaluated[n]["residual_mean_steady_v"] - nominal["residual_mean_steady_v"])
            for n in (first, second)
        }
        control = {
            n: evaluated[n]["control_mean_steady_v"] / nominal["control_mean_steady_v"] - 1.0
            for n in (first, second)
        }
        larger = first if shift[first] >= shift[second] else second
        out.append(
            {
                "pair": [first, second],
                "signal": SIGNAL[first],
                "size_pct": round(100 * abs(CHANGE[first])),
                "paper_s": [PAPER_TABLE2[first][3], PAPER_TABLE2[second][3]],
                "residual_shift_v": [shift[first], shift[second]],
                "control_change": [control[first], control[second]],
                "larger_shift": larger,
                "larger_shift_sign": "+" if CHANGE[larger] > 0 else "-",
                "fits_plus_first": larger == first,
            }
        )
    return out


def figures(detector: DynamicNNDetector, tensors: dict[str, np.ndarray], out: Path) -> None:
    """Figs. 5-6 (model vs plant), residual histogram, Fig. 4-style decision plots."""
    ol = data.simulate(["nominal"], [data.OPEN_LOOP_SEED], "open_loop", 2000)[0]
    cl = data.simulate(["nominal"], [data.CLOSED_LOOP_CHECK_SEED])[0]
    names = [
        ("ars_open_loop", "ARS, open-loop data (paper)"),
        ("ars_open_closed", "ARS, open + closed-loop data (ours)"),
    ]
    steps = np.arange(2000)
    fig, ax = plt.subplots(figsize=(10, 4))
    ax.plot(
        steps[1000:], ol[1000:, data.TACHOMETER], "k-", lw=0.8, zorder=3, label="motor (tachometer)"
    )
    for (key, label), style in zip(names, ("-.", "--"), strict=True):
        ax.plot(
            steps[1000:],
            model_output_v(tensors[f"model.{key}"], ol[:, data.CONTROL])[1000:],
            style,
            lw=1,
            label=label,
        )
    ax.set(
        xlabel="sample k (10 ms)",
        ylabel="T (V)",
        title="Open loop, eq. (27) input, test samples 1000..1999 (cf. patan2007 Fig. 5)",
    )
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "dynamic_nn_fig5_open_loop.png", dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(10, 4))
    k = np.arange(cl.shape[0])
    ax.plot(k, cl[:, data.TACHOMETER], "k-", lw=0.6, zorder=3, label="motor (tachometer)")
    for (key, label), style in zip(names, ("-.", "--"), strict=True):
        ax.plot(
            k,
            model_output_v(tensors[f"model.{key}"], cl[:, data.CONTROL]),
            style,
            lw=1,
            label=label,
        )
    ax.set(
        xlabel="sample k (10 ms)",
        ylabel="T (V)",
        title="Closed loop (PI, 2000 rpm), fault-free (cf. patan2007 Fig. 6)",
    )
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "dynamic_nn_fig6_closed_loop.png", dpi=110)
    plt.close(fig)

    runs = data.simulate_seeds("nominal", data.EVALUATION_SEEDS[0], 4)
    r = np.concatenate([detector.residuals(x)[ZONE.t_on :] for x in runs])
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.hist(r, bins=120, density=True, alpha=0.6, label="fault-free residuals (evaluation)")
    grid = np.linspace(r.min(), r.max(), 400)
    ax.plot(grid, detector.shaper.density(grid), "r-", label="density shaping q(r)")
    for c in detector.shaper.cutoffs:
        ax.axvline(c, color="k", ls="--", lw=1)
    ax.axhline(detector.shaper.threshold, color="g", ls=":", label="T_q (alpha = 0.05)")
    ax.set(
        xlabel="residual r = T - T_model (V)",
        ylabel="density (1/V)",
        title="Residual histogram, learnt density, cut-offs",
    )
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "dynamic_nn_residual_histogram.png", dpi=110)
    plt.close(fig)

    for scenario in ("f13", "f16"):
        x = data.simulate_seeds(scenario, data.EVALUATION_SEEDS[0], 1)[0]
        res = detector.residuals(x)
        act = detector.episode_actions(x)
        fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
        axes[0].plot(res, lw=0.6, label="residual")
        for c in detector.shaper.cutoffs:
            axes[0].axhline(c, color="r", ls="--", lw=1)
        axes[0].set(
            ylabel="r (V)",
            title=f"{scenario}: residual, cut-offs (threshold), "
            f"decision (window n = {WINDOW_STEPS})",
        )
        axes[1].step(np.arange(act.size), act > 0, where="post", label="alarm")
        axes[1].plot(np.where(act > 0, act, np.nan) / 10, ".", ms=1, label="class / 10")
        axes[1].set(xlabel="sample k", ylabel="decision")
        for a in axes:
            for step, name in ((ZONE.t_on, "t_on"), (ONSET, "t_from"), (ZONE.t_hor, "t_hor")):
                a.axvline(step, color="k", lw=0.8)
                a.text(step, a.get_ylim()[1], name, fontsize=8, va="bottom")
        axes[1].legend(fontsize=8, loc="center left")
        fig.tight_layout()
        fig.savefig(out / f"dynamic_nn_fig4_{scenario}.png", dpi=110)
        plt.close(fig)


def fmt(v: Any, digits: int = 3) -> str:
    """A table cell."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{v:.{digits}f}" if isinstance(v, float) else str(v)


def pct(v: float | None, digits: int = 1) -> str:
    return "-" if v is None or not math.isfinite(v) else f"{100 * v:.{digits}f}"


def sample(offset: float | None, onset: int = ONSET) -> str:
    """A detection time as the sample number, like the paper's t_dt column."""
    return fmt(onset + offset, 0) if offset is not None and math.isfinite(offset) else "-"


def table2_lines(
    rows: list[dict[str, Any]], n_seeds: int, paper: dict[str, Any], onset: int
) -> list[str]:
    """Table 2 beside our numbers, one row per fault, the comparable quantities side by side
    (``paper``: the JSON's ``paper_table2``)."""
    lines = [
        "| fault | r_td paper | r_td ours | r_td ours, window-start dating | t_dt paper | "
        "t_dt ours, window start | t_dt ours, window end | first alarm ours | detected | "
        "R % paper | R % ours (paper's way) | r_ti % ours | s paper | s ours | r_fd ours |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        p = paper[row["scenario"]]
        lines.append(
            f"| {row['scenario']} | {p['r_td']} | {fmt(row['r_td'], 4)} | "
            f"{fmt(row['r_td_window_start'], 4)} | "
            f"{p['t_dt'] if p['t_dt'] is not None else 'undetected'} | "
            f"{sample(row['t_dt_window_start_median'], onset)} | "
            f"{sample(row['t_dt_median'], onset)} | "
            f"{sample(row['first_alarm_median'], onset)} | {row['detected']}/{n_seeds} | "
            f"{p['R_pct']} | {pct(row['R_paper'])} | {pct(row['r_ti'])} | {p['s']} | "
            f"{fmt(row['s'], 2)} | {fmt(row['r_fd'], 4)} |"
        )
    return lines


def headline_lines(result: dict[str, Any]) -> list[str]:
    """The headline: Table 2's r_td, t_dt and R and the density constants against ours, the
    verdicts and their rules."""
    h, hc = result["headline"], result["constants"]["headline"]
    lines = [
        "## Headline: the paper's cells against ours",
        "",
        "Rules: r_td (ours dated at the window start, the paper's dating) is "
        f"**reproduced** within {hc['r_td_tolerance']} of the paper's; t_dt when the "
        "paper's sample lies in our median alarm window [window start, window end] (the "
        "paper's dating inside its window is unknown), or both are undetected; R (the "
        f"paper's way) within {hc['r_tolerance_pct']:g} percentage point; w and T_q "
        f"within {pct(hc['density_tolerance'], 0)} %. A fault we never detect is "
        "**explained** for r_td and t_dt when its steady residual mean (after the loop "
        "settles) lies inside our cut-offs: no window rule alarms on a residual that stays "
        "inside them. Everything else is **not reproduced**. The window-start dating is a "
        "look-back the causal detector does not have, and under our majority rule it can "
        "date an alarm before the onset (Table 2 section); the causal r_td, dated at the "
        "window end, is beside it.",
        "",
        "| fault | r_td paper | r_td ours, window start (window end) | t_dt paper | "
        "t_dt ours (window) | R % paper | R % ours | verdict r_td / t_dt / R | "
        "why explained |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in h["rows"]:
        p, v = r["paper"], r["verdicts"]
        window = (
            f"{fmt(r['t_dt_window'][0], 0)}..{fmt(r['t_dt_window'][1], 0)}"
            if r["t_dt_window"]
            else "undetected"
        )
        why = (
            f"steady residual mean {r['steady_residual_mean_v']:+.3f} V, inside the cut-offs"
            if "explained" in v.values()
            else "-"
        )
        lines.append(
            f"| {r['scenario']} | {p['r_td']} | {fmt(r['r_td_window_start'], 4)} "
            f"({fmt(r['r_td_window_end'], 4)}) | "
            f"{p['t_dt'] if p['t_dt'] is not None else 'undetected'} | {window} | "
            f"{p['R_pct']} | {fmt(r['R_pct'], 1)} | {v['r_td']} / {v['t_dt']} / "
            f"{v['R']} | {why} |"
        )
    lines += ["", "| density constant | paper | ours | verdict |", "|---|---|---|---|"]
    for c in h["density"]:
        label = {"w": "w (1/V)", "threshold": "T_q (1/V)"}[c["quantity"]]
        lines.append(f"| {label} | {c['paper']} | {fmt(c['ours'], 3)} | {c['verdict']} |")
    n = h["counts"]
    lines += [
        "",
        f"Of the {h['n_cells']} cells: {n['reproduced']} reproduced, "
        f"{n['explained']} explained, {n['not reproduced']} not reproduced. Why the "
        "density constants differ: see 'Density shaping' below.",
        "",
    ]
    att = result["attempts"]
    base = detection_counts(h)
    lines += [
        "The renewed attempts (section 'Renewed attempts', not the committed detector) move "
        f"the counts over the {sum(base.values())} r_td, t_dt and density cells from "
        f"{base['reproduced']} / {base['explained']} / {base['not reproduced']} (reproduced "
        "/ explained / not reproduced) to "
        + " and ".join(
            f"{c['reproduced']} / {c['explained']} / {c['not reproduced']} ({label})"
            for label, c in (
                ("the settled residual", detection_counts(att["settled"]["headline"])),
                ("the narrowest model", detection_counts(att["narrowest"]["headline"])),
            )
        )
        + "; the narrowest model detects "
        + (
            ", ".join(
                f"{r['scenario']} in {r['detected']} of {result['args']['n_seeds']} episodes"
                for r in att["narrowest"]["table2"]
                if r["scenario"] in ("f13", "f14", "f15")
            )
        )
        + ".",
        "",
    ]
    return lines


def finite(v: Any) -> bool:
    """A measured number (the JSON-safe result holds None where there is none)."""
    return v is not None and math.isfinite(v)


def pair_mean(rows: list[dict[str, Any]], key: str, first: int) -> float:
    """Mean of ``key`` over rows ``first`` and ``first + 1`` (a Table 2 pair), NaN if none."""
    values = [rows[i][key] for i in (first, first + 1) if finite(rows[i][key])]
    return float(np.mean(values)) if values else math.nan


def listing(rows: list[dict[str, Any]], key: str, keep) -> str:
    names = [r["scenario"] for r in rows if keep(r[key])]
    return ", ".join(names) if names else "none"


def title_markdown(result: dict[str, Any], wall_s: float) -> list[str]:
    """The title, where the report comes from, the env and its wall time."""
    run = result["training_run"]
    c = result["constants"]
    lines = [
        "# patan2007 reproduction: dynamic neural network FDI of the DC motor",
        "",
        "Generated by `python -m baselines.dynamic_nn.report` (or `python -m "
        "baselines.report`) from the committed paper-mode weights "
        "(`baselines/dynamic_nn/weights/paper/`; "
        f"`{run['command']}` retrains them bit for bit in {run['train_wall_s']:.0f} s "
        f"wall time on a shared {run['machine']['cpu_count']}-core machine, "
        "`training_run.json`). "
        f"Env `{result['env_id']}` (the paper's setting: nominal plant, current drive, zero "
        f"load, {c['speed_reference_rpm']:g} rpm, the paper's fault sizes), closed loop (PI) "
        "unless stated; every number below is measured by the command. Do not edit by "
        "hand.",
        "",
        wall_time_line(wall_s, "this report"),
        "",
    ]
    return lines


def model_markdown(result: dict[str, Any]) -> list[str]:
    """## Model T = f(C_m): the four models and the one the detector uses."""
    t = result["training"]
    a = t["args"]
    c = result["constants"]
    t_on = result["zone"][0]
    signal = result["signals"]
    lines = [
        "## Model T = f(C_m), eqs. (3)-(8)",
        "",
        f"{c['n_params']} weights: {c['v1']} IIR neurons (first order, tanh), {c['v2']} FIR "
        "neurons (first order, linear) with the direct input path, linear output, plus two "
        f"biases (ours). Input C_m(k-1) / {c['input_scale_v']:g} V, output T(k) / "
        f"{c['output_scale_v']:g} V. RMSE in volts of the tachometer signal. Open-loop "
        f"test: samples {c['n_train']}..{2 * c['n_train'] - 1} of the eq. (27) run (seed "
        f"{c['open_loop_seed']}); "
        f"closed loop: steps {t_on}..{c['n_steps'] - 1} of a fault-free run (seed "
        f"{t['check_seed']}).",
        "",
        "| model | training | data | train RMSE | open-loop test RMSE | closed-loop RMSE "
        "| closed-loop mean residual |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, m in t["models"].items():
        opt = (
            f"ARS, {a['ars_steps']} steps, sigma_0 = {a['sigma0']:g}"
            if m["optimiser"] == "ars"
            else f"BPTT + Adam, {a['bptt_epochs']} epochs"
        )
        lines.append(
            f"| `{name}` | {opt} | {m['data']} | {fmt(m['train_rmse_v'])} | "
            f"{fmt(m['open_loop_test_rmse_v'])} | {fmt(m['closed_loop_rmse_v'])} | "
            f"{fmt(m['closed_loop_mean_residual_v'])} |"
        )
    ars = {v: t["models"][f"ars_{v}"] for v in ("open_loop", "open_closed")}
    choice = result["model_choice"]
    lines += [
        "",
        f"The detector uses **`{t['selected_model']}`** (lowest closed-loop RMSE: the "
        "detector works in closed loop). The input C_m of the eq. (27) open-loop run "
        f"spans {signal['open_loop_control_v'][0]:+.2f} .. "
        f"{signal['open_loop_control_v'][1]:+.2f} V; the fault-free closed loop holds "
        f"C_m at {signal['closed_loop_control_mean_v']:+.2f} V on average (std "
        f"{signal['closed_loop_control_std_v']:.2f} V). The paper's variant, trained on "
        f"the {c['n_train']} open-loop samples only, has closed-loop RMSE "
        f"{fmt(ars['open_loop']['closed_loop_rmse_v'])} V against "
        f"{fmt(ars['open_closed']['closed_loop_rmse_v'])} V when the first "
        f"{c['n_train']} samples of one fault-free closed-loop run are added to its "
        "training data (our deviation; `dynamic_nn_fig5_open_loop.png`, "
        "`dynamic_nn_fig6_closed_loop.png`). Gradient through time (Adam, same start) "
        "ended with a larger closed-loop RMSE than ARS on "
        f"{choice['n_bptt_worse']} of {choice['n_data_variants']} data variants within its "
        "epoch budget; it is "
        "reported, not used.",
        "",
    ]
    return lines


def density_markdown(result: dict[str, Any]) -> list[str]:
    """## Density shaping and threshold, against the paper's; the fault-free false alarms."""
    t = result["training"]
    d = result["training"]["density"]
    a = t["args"]
    n_seeds = result["args"]["n_seeds"]
    nominal = result["nominal"]
    literal = result["literal_rule"]
    c = result["constants"]
    pd = result["paper_density"]
    check = result["paper_density_check"]
    noise = result["noise"]
    t_on, t_hor = result["zone"]
    window = result["window_steps"]
    fa = nominal["false_alarms"]
    odds = (1 - d["alpha"] / 2) / (d["alpha"] / 2)
    lines = [
        "## Density shaping and threshold, eqs. (19)-(22)",
        "",
        f"Trained on-line for {a['density_steps']} steps on fault-free closed-loop "
        f"residuals ({d['n_runs']} runs, seeds {d['seeds'][0]}..{d['seeds'][1]}, steps "
        f"{t_on}..{c['n_steps'] - 1}). alpha = {d['alpha']}.",
        "",
        "| quantity | ours | patan2007 |",
        "|---|---|---|",
        f"| w (1/V) | {fmt(d['w_per_v'], 2)} | {pd['w']} |",
        f"| b | {fmt(d['b'], 3)} | {pd['b']} |",
        f"| cut-offs x_l, x_r (V) | {fmt(d['cutoffs_v'][0], 4)}, "
        f"{fmt(d['cutoffs_v'][1], 4)} | {pd['x_l']}, {pd['x_r']} |",
        f"| threshold T_q (1/V) | {fmt(d['threshold'], 3)} | {pd['threshold']} |",
        f"| residual std (V) | {fmt(d['residual_std_v'], 4)} | - |",
        "",
        f"The paper's numbers agree with eqs. (19)-(22): (+-ln {odds:.0f} - b) / w with "
        f"its w and b gives cut-offs {check['cutoffs_v'][0]:.4f} and "
        f"{check['cutoffs_v'][1]:.4f} V (it reports {pd['x_l']}, {pd['x_r']}) and "
        f"{check['threshold_factor']:.4f} |w| = {check['threshold']:.2f}. The sign of w is "
        "immaterial (w, b -> -w, -b gives the same density). Our fault-free residual is "
        f"wider than the paper's by a factor of {noise['w_ratio']:.1f} (|w| ratio). Model "
        "error, not sensor noise, sets its width: its std is "
        f"{noise['residual_std_v']:.4f} V against the tachometer noise's "
        f"{noise['tachometer_noise_std_v']:g} V ({noise['residual_to_noise']:.1f} times). "
        "The paper's cut-offs are narrower than our noise alone allows: a Gaussian "
        "residual of the noise's std would have cut-offs "
        f"{noise['noise_only_cutoff_width_v']:.4f} V apart at alpha = {d['alpha']}, "
        f"{noise['noise_only_to_paper_width']:.1f} times the paper's "
        f"{check['cutoff_width_v']:.4f} V, so even a perfect model on our plant would not "
        "reach the paper's constants: the paper's residual, its noise included, is "
        "narrower than our tachometer noise alone (our noise level is a choice, "
        "`docs/dc_motor.md`).",
        "",
        f"False alarms, fault-free closed loop (seeds {nominal['seeds'][0]}.."
        f"{nominal['seeds'][1]}, zone {t_on}..{t_hor}): per-step exceedance "
        f"{fmt(nominal['exceed_share_after_onset'], 4)} (alpha = {d['alpha']} nominal), "
        f"alarm-on share r_fd = {fmt(nominal['r_fd'], 4)} after the {window}-step "
        f"window (rule of `make_detector`); literal rule: "
        f"{fmt(literal['nominal']['r_fd'], 4)}. "
        + (
            f"Where they fall: all {fa['n_alarm_on_steps']} alarm-on steps lie in steps "
            f"{fa['first_step']}..{fa['last_step']} ({fa['episodes_with_alarm']} of the "
            f"{n_seeds} runs alarm there), none later. Over those steps the residual's mean "
            f"is {fa['residual_mean_before_v']:+.3f} V and {pct(fa['exceed_share_before'])} "
            "% of its samples exceed; after them "
            f"{fa['residual_mean_after_v']:+.3f} V and {pct(fa['exceed_share_after'])} %. "
            "The fault-free alarms are the start-up transient after the soft start from "
            "rest, where the model's output departs from the motor's, not the steady "
            "state. The fault runs share these seeds, so they have the same alarms before "
            "their onset (column r_fd ours)."
            if fa["first_step"] is not None
            else "No alarm-on step at all."
        ),
        "",
    ]
    return lines


def detection_counts(h: dict[str, Any]) -> dict[str, int]:
    """The verdict counts of a headline over its r_td, t_dt and density cells (not R), as the
    JSON holds them."""
    return h["detection_counts"]


def settled_density_markdown(result: dict[str, Any]) -> list[str]:
    """## The renewed attempts at the density constants and f13-f15, both ways."""
    att = result["attempts"]
    a1, a2 = att["settled"], att["narrowest"]
    d = result["training"]["density"]
    pd = result["paper_density"]
    n_seeds = result["args"]["n_seeds"]
    lo, hi = a1["steady_reference_steps"]
    noise = result["noise"]["tachometer_noise_std_v"]
    columns = (("committed", None), ("settled residual", a1), ("narrowest model", a2))
    lines = [
        "## Renewed attempts: the density constants and f13-f15",
        "",
        "Our cut-offs are wide because our residual is (section above), so f13-f15, whose "
        "steady residual stays inside them, are never detected. Two attempts, each "
        "leaving everything else as committed (the window rule, the evaluation runs):",
        "",
        "* **settled residual**: the committed model, and the density unit trained "
        "only after the model's start-up transient, which the committed unit learns from "
        f"step {a1['committed_from_step']} on. The transient's end is measured on the "
        f"{a1['n_runs']} density runs: the first step after which their mean residual stays "
        "within one steady-state std of its steady level (steps "
        f"{lo}..{hi - 1}) up to the onset (`baselines.dynamic_nn.report.settled_density`);",
        "* **narrowest model**: of the four models the training fits, the one whose "
        "settled fault-free residual is narrowest, with the density unit on its own "
        "settled residual the same way (`narrowest_model`). The density test thresholds "
        "a residual against its own fault-free density, so an offset costs it nothing, "
        "while the closed-loop RMSE that picks the committed model charges it. The "
        "classifier is the committed one, fitted to the committed model's residuals, so "
        "this attempt's R is not a result and is left out; detection only.",
        "",
        "Neither rule uses a fault run or a paper number.",
        "",
        "| model | settled residual mean (V) | settled residual std (V) |",
        "|---|---|---|",
    ]
    for row in att["model_spreads"]:
        mark = " (narrowest model)" if row["model"] == a2["model"] else ""
        lines.append(f"| `{row['model']}`{mark} | {row['mean_v']:+.3f} | {row['std_v']:.3f} |")
    lines += [
        "",
        "| quantity | committed | settled residual | narrowest model | patan2007 |",
        "|---|---|---|---|---|",
        f"| model | `{result['training']['selected_model']}` | `{a1['model']}` | "
        f"`{a2['model']}` | - |",
        f"| density trained from step | {a1['committed_from_step']} | "
        f"{a1['settled_from_step']} | {a2['settled_from_step']} | - |",
        f"| w (1/V) | {fmt(d['w_per_v'], 2)} | {fmt(a1['w_per_v'], 2)} | "
        f"{fmt(a2['w_per_v'], 2)} | {pd['w']} |",
        f"| threshold T_q (1/V) | {fmt(d['threshold'], 3)} | {fmt(a1['threshold'], 3)} | "
        f"{fmt(a2['threshold'], 3)} | {pd['threshold']} |",
        "| cut-offs x_l, x_r (V) | "
        + " | ".join(
            f"{fmt(q['cutoffs_v'][0], 4)}, {fmt(q['cutoffs_v'][1], 4)}" for q in (d, a1, a2)
        )
        + f" | {pd['x_l']}, {pd['x_r']} |",
        "| residual std (V) | "
        + " | ".join(fmt(q["residual_std_v"], 4) for q in (d, a1, a2))
        + " | - |",
        f"| fault-free r_fd | {fmt(result['nominal']['r_fd'], 4)} | "
        f"{fmt(a1['nominal']['r_fd'], 4)} | {fmt(a2['nominal']['r_fd'], 4)} | - |",
        "",
        "| fault | detected: committed / settled / narrowest | r_td window start: committed "
        "/ settled / narrowest | verdicts r_td, t_dt: committed | settled residual | narrowest "
        "model |",
        "|---|---|---|---|---|---|",
    ]
    changes: dict[str, dict[str, list[str]]] = {
        "settled residual": {"gained": [], "lost": []},
        "narrowest model": {"gained": [], "lost": []},
    }
    rows = zip(
        result["table2"],
        a1["table2"],
        a2["table2"],
        result["headline"]["rows"],
        a1["headline"]["rows"],
        a2["headline"]["rows"],
        strict=True,
    )
    for r0, r1, r2, h0, h1, h2 in rows:
        name = r0["scenario"]
        lines.append(
            f"| {name} | {r0['detected']} / {r1['detected']} / {r2['detected']} of {n_seeds} | "
            f"{fmt(r0['r_td_window_start'], 4)} / {fmt(r1['r_td_window_start'], 4)} / "
            f"{fmt(r2['r_td_window_start'], 4)} | "
            + " | ".join(f"{h['verdicts']['r_td']}, {h['verdicts']['t_dt']}" for h in (h0, h1, h2))
            + " |"
        )
        for label, r in (("settled residual", r1), ("narrowest model", r2)):
            if r["detected"] > r0["detected"]:
                changes[label]["gained"].append(name)
            elif r["detected"] < r0["detected"]:
                changes[label]["lost"].append(name)
    counts = {label: detection_counts(q["headline"]) for label, q in columns[1:]}
    counts["committed"] = detection_counts(result["headline"])
    n_cells = sum(counts["committed"].values())
    lines += ["", "What each attempt changed, against the committed detector:", ""]
    for label, q in columns[1:]:
        ch = changes[label]
        fa = q["nominal"]["false_alarms"]
        lines.append(
            f"* {label}: |w| {fmt(abs(d['w_per_v']), 2)} -> {fmt(abs(q['w_per_v']), 2)} 1/V "
            f"and T_q {fmt(d['threshold'], 3)} -> {fmt(q['threshold'], 3)} (the paper: "
            f"{abs(pd['w'])} and {pd['threshold']}); "
            + (
                "; ".join(
                    f"{word} episodes detected for {', '.join(names)}"
                    for word, names in (("more", ch["gained"]), ("fewer", ch["lost"]))
                    if names
                )
                or "no fault gained or lost a detected episode"
            )
            + f"; fault-free r_fd {fmt(result['nominal']['r_fd'], 4)} -> "
            f"{fmt(q['nominal']['r_fd'], 4)}"
            + (
                f" (its alarm-on steps all in steps {fa['first_step']}..{fa['last_step']}, "
                "the start-up transient the unit no longer learns)"
                if fa["first_step"] is not None
                else ""
            )
            + f". Verdicts over the {n_cells} r_td, t_dt and density cells (reproduced / "
            f"explained / not reproduced): {counts['committed']['reproduced']} / "
            f"{counts['committed']['explained']} / {counts['committed']['not reproduced']} "
            f"committed, {counts[label]['reproduced']} / {counts[label]['explained']} / "
            f"{counts[label]['not reproduced']} with it."
        )
    widest = min(a1["residual_std_v"], a2["residual_std_v"]) / noise
    lines += [
        "",
        "Neither attempt brings the density constants near the paper's: the narrowest "
        f"settled residual is still {widest:.1f} times the tachometer noise wide, and the "
        "paper's cut-offs are narrower than our noise alone allows (section above). The "
        "committed detector and its report above are unchanged; the board's "
        "`dynamic-nn-patan2007` row uses its own realistic-mode weights either way.",
        "",
    ]
    return lines


def decision_rule_markdown(result: dict[str, Any]) -> list[str]:
    """## Decision rule: the paper's window, read literally and as a majority."""
    rows = result["table2"]
    n_seeds = result["args"]["n_seeds"]
    literal = result["literal_rule"]
    window = result["window_steps"]
    lines = [
        "## Decision rule",
        "",
        f"patan2007: 'a time window with the length n = {window} was used. If during "
        "the following n time steps the residual exceeded the threshold then a fault was "
        "signalled.' Read literally (all n steps exceed), one sample back inside the "
        "cut-offs resets the window. `make_detector` uses 'at least "
        f"{result['min_exceed']} of the last {window}' (most of the window). Faults "
        "the literal rule detects in fewer episodes than the majority rule: "
        + (
            ", ".join(
                f"{lr['scenario']} ({lr['detected']} against {r['detected']} of {n_seeds})"
                for lr, r in zip(literal["table2"], rows, strict=True)
                if lr["detected"] < r["detected"]
            )
            or "none"
        )
        + ". Both tables are below.",
        "",
    ]
    return lines


def table2_markdown(result: dict[str, Any]) -> list[str]:
    """## Table 2, cell by cell: both rules, and the faults beyond the paper."""
    rows = result["table2"]
    n_seeds = result["args"]["n_seeds"]
    literal = result["literal_rule"]
    c = result["constants"]
    paper = result["paper_table2"]
    t_on, t_hor = result["zone"]
    onset = result["onset"]
    window = result["window_steps"]
    lines = [
        "## Table 2, cell by cell",
        "",
    ]
    early = [
        r["scenario"]
        for r in rows
        if finite(r["t_dt_window_start_median"]) and r["t_dt_window_start_median"] < 0
    ]
    lines += [
        f"Scenarios `f11`..`f24` of `fdi_gym.faults.dc_motor.PAPER_SCENARIOS` (onset "
        f"t_from = {onset}), env seeds {rows[0]['seeds'][0]}..{rows[0]['seeds'][1]} "
        f"(one episode each), benchmark zone t_on = {t_on} .. t_hor = {t_hor}. "
        "Definitions (`fdi_gym.metrics`): r_td = share of alarm-on steps in "
        "[t_from, t_hor]; t_dt = start of the permanent alarm (median over detected "
        "episodes; '-' = none detected), shown as a sample number like the paper. A "
        f"causal detector can only raise the alarm at the end of its {window}-step "
        "window ('window end'); the paper's t_dt equal to the onset for "
        + (" and ".join(k for k, v in paper.items() if v["t_dt"] == onset) or "no fault")
        + " (no delay at all) shows that it dates a detection inside the window, before its "
        f"end: 'window start' = window end - {window - 1}, and 'r_td, window-start "
        "dating' moves every alarm back to its window's start. Under the literal rule "
        "(all samples of the window exceed) the window start is the first exceeding "
        "sample, the paper's dating. Under the majority rule it is only the earliest "
        "sample the window looks at, and it can precede the onset ("
        + (
            ", ".join(
                f"{r['scenario']} at {sample(r['t_dt_window_start_median'], onset)}"
                for r in rows
                if r["scenario"] in early
            )
            or "no fault here"
        )
        + "): there the comparable date lies between window start and window end, "
        "which the headline's rule uses. First alarm = t_from + first alarm-on step "
        "(median). **R the paper's way**: the classifier applied to every residual sample "
        f"in [t_from, t_hor], decoded over all {c['n_paper_classes'] + 1} codes including "
        "the fault-free one (the paper counts f16's 'normal' outputs as misrecognitions), "
        "share decoded as the true class. r_ti (`fdi_gym.metrics`): among the detector's "
        "alarm-on steps after the onset, the share with the right class (the detector "
        f"decodes among the {c['n_paper_classes']} fault codes only while the alarm is "
        "on). s = eq. (23), our reading: mean |r| / cut-off over alarm-on steps after the "
        "onset. r_fd = alarm-on share in [t_on, t_from).",
        "",
        f"Rule used by `make_detector`: alarm when at least {result['min_exceed']} of "
        f"the last {window} residuals exceed.",
        "",
        *table2_lines(rows, n_seeds, paper, onset),
        "",
        f"The literal rule, all {window} of the last {window} residuals "
        f"exceed (same episodes; fault-free r_fd = {fmt(literal['nominal']['r_fd'], 4)}):",
        "",
        *table2_lines(literal["table2"], n_seeds, paper, onset),
    ]
    lines += [
        "",
        "Beyond the paper (never output as classes; detection only):",
        "",
        "| scenario | r_td | t_dt (window end) | r_fd |",
        "|---|---|---|---|",
    ]
    for row in result["extra"]:
        lines.append(
            f"| {row['scenario']} | {fmt(row['r_td'], 4)} | "
            f"{sample(row['t_dt_median'], onset)} | {fmt(row['r_fd'], 4)} |"
        )
    lines.append("")
    return lines


def fault_signs_markdown(result: dict[str, Any]) -> list[str]:
    """## Fault signs: which member of each pair is the paper's first, measured."""
    c = result["constants"]
    signs = result["fault_signs"]
    n_minus, n_plus, n_pairs = (
        result["fault_signs_summary"][k] for k in ("n_minus_larger", "n_plus_larger", "n_pairs")
    )
    first = signs[0]
    lines = [
        "## Fault signs: which member of each pair is the paper's first",
        "",
        "Table 2 orders each pair by its fault size s, the first member larger. The env "
        f"keeps the '+ first' reading ({first['pair'][0]} = +{first['size_pct']} %, "
        f"{first['pair'][1]} = -{first['size_pct']} %, ...). Measured: the shift "
        f"of the closed-loop residual's steady mean (steps t_from + {c['settle_steps']} .. "
        "end, against the fault-free runs of the same seeds) and the change of the steady "
        "control signal C_m.",
        "",
        "| pair | signal, size | paper s (first, second) | residual shift (V) +, - | "
        "C_m change +, - | larger shift | fits '+ first' |",
        "|---|---|---|---|---|---|---|",
    ]
    for s in signs:
        lines.append(
            f"| {s['pair'][0]}/{s['pair'][1]} | {s['signal']}, {s['size_pct']} % | "
            f"{s['paper_s'][0]} / {s['paper_s'][1]} | "
            f"{s['residual_shift_v'][0]:.4f} / {s['residual_shift_v'][1]:.4f} | "
            f"{100 * s['control_change'][0]:+.1f} % / {100 * s['control_change'][1]:+.1f}"
            f" % | {s['larger_shift']} ({s['larger_shift_sign']}) | "
            f"{'yes' if s['fits_plus_first'] else 'no'} |"
        )
    lines += [
        "",
        f"In {n_minus} of {n_pairs} pairs the '-' change moves the residual more, so "
        f"a '- first' reading fits the paper's size ordering in {n_minus} pairs and the "
        f"'+ first' reading in {n_plus}. "
        + (
            "The measured residuals favour the '- first' reading; the env's class order is "
            "unchanged (class ids are stable), and the comparison above is by class id, so "
            "a reader taking the '- first' reading compares each of our rows with the other "
            "row of its pair."
            if n_minus > n_plus
            else "The measured residuals do not favour the '- first' reading; the env keeps "
            "'+ first'."
        ),
        "",
    ]
    return lines


def numbers_markdown(result: dict[str, Any]) -> list[str]:
    """## What the numbers say: detection, R and the ordering of s against the paper."""
    rows = result["table2"]
    n_seeds = result["args"]["n_seeds"]
    paper = result["paper_table2"]
    signs = result["fault_signs"]
    tacho = [s for s in signs if s["signal"] == signs[0]["signal"]]
    tacho_order = " > ".join(f"{s['size_pct']} %" for s in tacho)
    tacho_means = [pair_mean(rows, "s", 2 * signs.index(s)) for s in tacho]
    lines = [
        "## What the numbers say",
        "",
        "* Detected in every episode: "
        + listing(rows, "detected", lambda v: v == n_seeds)
        + "; in some: "
        + listing(rows, "detected", lambda v: 0 < v < n_seeds)
        + "; in none: "
        + listing(rows, "detected", lambda v: v == 0)
        + " (the paper: all but f16).",
        "* R the paper's way at or above the paper's value: "
        + (
            ", ".join(
                r["scenario"] for r in rows if 100 * r["R_paper"] >= paper[r["scenario"]]["R_pct"]
            )
            or "none"
        )
        + "; below: "
        + (
            ", ".join(
                r["scenario"] for r in rows if 100 * r["R_paper"] < paper[r["scenario"]]["R_pct"]
            )
            or "none"
        )
        + ".",
        "* s: not comparable in value (see the differences below); the paper's ordering "
        f"of the tachometer sizes {tacho_order} (pair means) "
        + ("holds" if all(x > y for x, y in itertools.pairwise(tacho_means)) else "does not hold")
        + " in ours.",
        "",
    ]
    return lines


def classifier_markdown(result: dict[str, Any]) -> list[str]:
    """## Isolation classifier: its structure, data and training."""
    t = result["training"]
    a = t["args"]
    run = result["training_run"]
    c = result["constants"]
    clf = t["classifier"]
    lines = [
        "## Isolation classifier",
        "",
        f"MLP {'-'.join(str(n) for n in c['classifier_layers'])} (tanh, tanh, sigmoid), "
        f"{c['n_bits']}-bit codes, eq. (28); {clf['n_samples']} samples "
        f"({a['samples_per_class']} per class, one run per class, seed "
        f"{c['classifier_seed']}+class), Levenberg-Marquardt ({clf['lm_iterations']} "
        f"iterations, stop: {clf['stop_reason']}; "
        f"{run['timings']['classifier_lm_seconds_per_iteration']:.3f} s per iteration "
        "measured in the training run); training accuracy "
        f"{fmt(clf['training_accuracy'], 3)} per sample.",
        "",
    ]
    return lines


def differences_markdown(result: dict[str, Any]) -> list[str]:
    """## Differences from patan2007, all of them."""
    t = result["training"]
    n_seeds = result["args"]["n_seeds"]
    c = result["constants"]
    window = result["window_steps"]
    lines = [
        "## Differences from patan2007, all of them",
        "",
        f"* Plant: a simulation (`{result['env_id']}`), not the AMIRA rig; parameters the "
        "paper does not give are our choices (`docs/dc_motor.md`), among them the "
        "tachometer noise (see 'Density shaping'). Fault signs: see the section above.",
        "* Model: two biases added; input is C_m(k-1) (the sample that drives T(k)); "
        f"fixed scaling by {c['input_scale_v']:g} V; the admissible set is "
        f"|a1| < {c['pole_limit']}. One ARS 'step' is read as one cycle of variance "
        "selection and exploitation (`baselines.dynamic_nn.ars`).",
        (
            "* Detector model: the paper's, trained on the open-loop data only (selected by "
            "its closed-loop RMSE); the variant with closed-loop data added is reported "
            "beside it."
            if t["selected_model"].endswith("open_loop")
            else "* Detector model trained on open-loop + closed-loop data (selected by its "
            "closed-loop RMSE); the paper's open-loop-only model is reported beside it."
        ),
        "* Density shaping: eq. (20) with 1 - 2y (Bell-Sejnowski), trained on the "
        "residual divided by its std, samples drawn with replacement.",
        f"* Decision: causal window of {window} steps, dated at its end; the "
        "window-start date is reported beside it. Two readings of the window rule, both "
        "reported.",
        "* Isolation: per-step residual as the only input (as the paper); while the alarm "
        f"is on the detector outputs the nearest of the {c['n_paper_classes']} fault "
        "codes (never the fault-free code, never the two classes beyond the paper); R is "
        f"also computed the paper's way over all {c['n_paper_classes'] + 1} codes.",
        "* Eq. (23) s: the paper's r_j / T_j mixes a residual (V) and a density threshold; "
        "we divide by the cut-off in volts, so our s is comparable in kind, not in value.",
        f"* Statistics: medians / means over {n_seeds} seeded episodes per fault; the "
        "paper's runs are single rig experiments.",
        "",
    ]
    return lines


def markdown(result: dict[str, Any], wall_s: float) -> str:
    """The Markdown report, from the result as the JSON holds it (``report`` passes the parsed
    JSON: every number of the text comes from the JSON): its sections in order."""
    lines = title_markdown(result, wall_s)
    for section in (
        headline_lines,
        model_markdown,
        density_markdown,
        settled_density_markdown,
        decision_rule_markdown,
        table2_markdown,
        fault_signs_markdown,
        numbers_markdown,
        classifier_markdown,
        differences_markdown,
    ):
        lines += section(result)
    return "\n".join(lines)


def load_training(weights_dir: Path) -> dict[str, Any]:
    training = json.loads((weights_dir / TRAINING_FILE).read_text())
    for m in training["models"].values():
        m.pop("cost_history", None)
        m.pop("ars_selected_variance", None)
    training["classifier"].pop("cost_history", None)
    return training


def report(args: Args) -> dict[str, Any]:
    """Compute everything and write the files."""
    from safetensors.numpy import load_file

    began = time.perf_counter()
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    weights_dir = Path(args.weights_dir)
    weights = weights_dir / PAPER_WEIGHTS.name
    detector = DynamicNNDetector(weights, min_exceed=DEFAULT_MIN_EXCEED)
    literal = DynamicNNDetector(weights, min_exceed=MIN_EXCEED_ALL)
    tensors = load_file(str(weights))
    # The renewed attempts (issue 23): the committed model with the density on its settled
    # residual, and the narrowest model with the density on its own settled residual.
    fault_free_runs = density_runs()
    chosen, model_spreads = narrowest_model(tensors, fault_free_runs)
    attempts: dict[str, dict[str, Any]] = {}
    for key, model_name in (("settled", detector.model_name), ("narrowest", chosen)):
        params = tensors[f"model.{model_name}"]
        fit = settled_density(residuals_v(params, fault_free_runs))
        attempt_detector = DynamicNNDetector(weights, min_exceed=DEFAULT_MIN_EXCEED)
        attempt_detector.params = params
        attempt_detector.net = net.StepNet(params)
        attempt_detector.shaper = fit["shaper"]
        attempts[key] = {"model": model_name, "detector": attempt_detector, **fit}
    scenarios = ["nominal", *data.PAPER_SCENARIO_NAMES, *EXTRA_SCENARIOS]
    evaluated, evaluated_literal = {}, {}
    evaluated_attempts: dict[str, dict[str, Any]] = {key: {} for key in attempts}
    for s in tqdm(scenarios, desc="scenarios"):
        runs = data.simulate_seeds(s, args.first_seed, args.n_seeds)
        evaluated[s] = evaluate(detector, s, args, runs)
        evaluated_literal[s] = evaluate(literal, s, args, runs)
        if s == "nominal" or s in data.PAPER_SCENARIO_NAMES:
            for key, attempt in attempts.items():
                evaluated_attempts[key][s] = evaluate(attempt["detector"], s, args, runs)
    open_loop = data.simulate(["nominal"], [data.OPEN_LOOP_SEED], "open_loop", 2000)[0]
    nominal_runs = data.simulate_seeds("nominal", args.first_seed, args.n_seeds)
    steady = nominal_runs[:, ZONE.t_on :, data.CONTROL]
    result = {
        "args": {k: v for k, v in asdict(args).items() if k not in ("out_dir", "weights_dir")},
        "env_id": ENV_ID,
        "training": load_training(weights_dir),
        "training_run": read_training_run(weights_dir),
        "nominal": evaluated["nominal"],
        "min_exceed": detector.min_exceed,
        "table2": [evaluated[s] for s in data.PAPER_SCENARIO_NAMES],
        "extra": [evaluated[s] for s in EXTRA_SCENARIOS],
        "literal_rule": {
            "min_exceed": literal.min_exceed,
            "nominal": evaluated_literal["nominal"],
            "table2": [evaluated_literal[s] for s in data.PAPER_SCENARIO_NAMES],
        },
        "fault_signs": fault_signs(evaluated),
        "signals": {
            "open_loop_control_v": [
                float(open_loop[:, data.CONTROL].min()),
                float(open_loop[:, data.CONTROL].max()),
            ],
            "closed_loop_control_mean_v": float(steady.mean()),
            "closed_loop_control_std_v": float(steady.std()),
        },
        "paper_table2": {
            k: dict(zip(("r_td", "t_dt", "R_pct", "s"), v, strict=True))
            for k, v in PAPER_TABLE2.items()
        },
        "window_steps": WINDOW_STEPS,
        "zone": [ZONE.t_on, ZONE.t_hor],
        "onset": ONSET,
        "paper_density": PAPER_DENSITY,
        "paper_density_check": paper_density_check(),
        "constants": constants(),
    }
    density = result["training"]["density"]
    models = result["training"]["models"]
    variants = ("open_loop", "open_closed")
    # Counts the text states, as JSON integers (the provenance test perturbs them).
    result["model_choice"] = {
        "n_data_variants": len(variants),
        "n_bptt_worse": sum(
            models[f"bptt_{v}"]["closed_loop_rmse_v"] > models[f"ars_{v}"]["closed_loop_rmse_v"]
            for v in variants
        ),
    }
    result["fault_signs_summary"] = {
        "n_pairs": len(result["fault_signs"]),
        "n_minus_larger": sum(not s["fits_plus_first"] for s in result["fault_signs"]),
        "n_plus_larger": sum(s["fits_plus_first"] for s in result["fault_signs"]),
    }
    result["noise"] = noise_comparison(density)
    result["headline"] = headline(
        result["table2"], result["nominal"], density, list(density["cutoffs_v"])
    )
    attempt_results: dict[str, Any] = {"model_spreads": model_spreads}
    result["attempts"] = attempt_results
    for key, attempt in attempts.items():
        rows = [evaluated_attempts[key][s] for s in data.PAPER_SCENARIO_NAMES]
        attempt_results[key] = {
            "model": attempt["model"],
            **attempt["record"],
            "nominal": evaluated_attempts[key]["nominal"],
            "table2": rows,
            "headline": headline(
                rows,
                evaluated_attempts[key]["nominal"],
                attempt["record"],
                list(attempt["record"]["cutoffs_v"]),
            ),
        }
    result = json_safe(result)
    figures(detector, tensors, out)
    text = json.dumps(result, indent=1) + "\n"
    (out / "dynamic_nn.json").write_text(text)
    # The Markdown is rendered from the JSON as written, so that its every number is there.
    (out / "dynamic_nn.md").write_text(markdown(json.loads(text), time.perf_counter() - began))
    return result


def paper_density_check() -> dict[str, float]:
    """patan2007's own density constants through eqs. (19)-(22): the cut-offs its w and b give
    and its threshold against 0.5 alpha (1 - 0.5 alpha) |w| (what our :class:`DensityShaper`
    computes), to show whether the paper's numbers agree with each other."""
    alpha = 0.05
    cut = DensityShaper(PAPER_DENSITY["w"], PAPER_DENSITY["b"], alpha).cutoffs
    factor = 0.5 * alpha * (1 - 0.5 * alpha)
    return {
        "alpha": alpha,
        "cutoffs_v": [float(cut[0]), float(cut[1])],
        "threshold_factor": factor,
        "threshold": factor * abs(PAPER_DENSITY["w"]),
        "cutoff_width_v": float(cut[1] - cut[0]),
    }


def noise_comparison(density: dict[str, Any]) -> dict[str, float]:
    """Our residual's width against the tachometer noise of the paper-mode plant, and the
    cut-offs the noise alone would give (a Gaussian residual of the noise's std at our alpha):
    whether model error or sensor noise sets our residual's width, and whether even a perfect
    model on our plant could reach the paper's cut-offs."""
    from statistics import NormalDist

    noise = DCMotorParameters(variation="paper").tachometer_noise_std_v
    z = NormalDist().inv_cdf(1 - density["alpha"] / 2)
    width = 2 * z * noise
    return {
        "tachometer_noise_std_v": noise,
        "residual_std_v": density["residual_std_v"],
        "residual_to_noise": density["residual_std_v"] / noise,
        "gaussian_z": z,
        "noise_only_cutoff_width_v": width,
        "noise_only_to_paper_width": width / paper_density_check()["cutoff_width_v"],
        "w_ratio": abs(PAPER_DENSITY["w"] / density["w_per_v"]),
    }


def constants() -> dict[str, Any]:
    """The method's constants the text states, carried by the JSON so that every number of the
    text comes from it (``tests/test_report_provenance.py``)."""
    return {
        "n_params": net.N_PARAMS,
        "v1": net.V1,
        "v2": net.V2,
        "input_scale_v": net.INPUT_SCALE_V,
        "output_scale_v": net.OUTPUT_SCALE_V,
        "pole_limit": net.POLE_LIMIT,
        "n_train": N_TRAIN,
        "n_steps": data.N_STEPS,
        "open_loop_seed": data.OPEN_LOOP_SEED,
        "classifier_seed": data.CLASSIFIER_SEED,
        "classifier_layers": list(classifier.LAYERS),
        "n_bits": classifier.N_BITS,
        "settle_steps": SETTLE_STEPS,
        "speed_reference_rpm": DCMotorParameters(variation="paper").speed_reference_rpm,
        "n_paper_classes": len(data.PAPER_CLASSES),
        "headline": {
            "r_td_tolerance": R_TD_TOLERANCE,
            "r_tolerance_pct": R_TOLERANCE_PCT,
            "density_tolerance": DENSITY_TOLERANCE,
        },
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for name, value in asdict(Args()).items():
        parser.add_argument(f"--{name.replace('_', '-')}", type=type(value), default=value)
    report(Args(**vars(parser.parse_args(argv))))


if __name__ == "__main__":
    main()
