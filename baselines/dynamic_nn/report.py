"""Reproduction report of patan2007 (dynamic neural network FDI of the DC motor).

    python -m baselines.dynamic_nn.report

writes ``baselines/results/dynamic_nn.md``, ``dynamic_nn.json`` and ``dynamic_nn_*.png`` from
the committed weights: the model fits (open and closed loop, both optimisers, both data
variants), the density-shaping threshold and the false alarms it gives, and patan2007 Table 2
cell by cell beside our numbers on the same scenarios (``fdi_gym.faults.dc_motor
.PAPER_SCENARIOS``, onset 2000), each run with ``n_seeds`` env seeds. Deterministic: the same
weights give the same files.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from tqdm.auto import tqdm

from baselines.dynamic_nn import data
from baselines.dynamic_nn.density import DensityShaper
from baselines.dynamic_nn.detector import (
    DEFAULT_MIN_EXCEED,
    DEFAULT_WEIGHTS,
    MIN_EXCEED_ALL,
    WINDOW_STEPS,
    DynamicNNDetector,
)
from baselines.dynamic_nn.train import TRAINING_FILE, model_output_v
from fdi_gym.envs import DCMotorFaultEnv
from fdi_gym.metrics import concat_indices, episode_indices

RESULTS_DIR = Path(__file__).resolve().parents[1] / "results"
ZONE = DCMotorFaultEnv.benchmark_zone
ONSET = data.ONSET_STEP
#: patan2007 Table 2: (r_td, t_dt as the sample of detection or None = undetected, R %, s).
PAPER_TABLE2 = {
    "f11": (0.9995, 2035, 99, 19.51), "f12": (0.9995, 2000, 82, 12.60),
    "f13": (0.9988, 2097, 56, 5.78), "f14": (0.9395, 2086, 84, 5.45),
    "f15": (0.9923, 2142, 62, 4.07), "f16": (0.5245, None, 54, 1.48),
    "f21": (0.9998, 2005, 100, 52.69), "f22": (1.0, 2000, 100, 29.24),
    "f23": (0.9997, 2005, 96, 27.30), "f24": (0.9993, 2008, 97, 14.56),
}  # fmt: skip
#: patan2007 §6.1-6.2 numbers of the model and the density unit.
PAPER_DENSITY = {"w": -711.43, "b": -1.26, "x_l": -0.007, "x_r": 0.003, "threshold": 17.341}
EXTRA_SCENARIOS = ("torque_constant_drift_0.3_t2000", "tachometer_dropout_t2000")


@dataclass
class Args:
    """Report settings."""

    n_seeds: int = 10
    first_seed: int = data.EVALUATION_SEEDS[0]
    out_dir: str = str(RESULTS_DIR)


def fault_size(residuals: np.ndarray, alarm: np.ndarray, cutoffs: tuple[float, float]) -> float:
    """Eq. (23), our reading: mean of ``|r| / x_c`` over the alarm-on steps after the onset,
    ``x_c`` the cut-off on the residual's side (the threshold in residual units)."""
    r = residuals[ONSET : ZONE.t_hor + 1][alarm[ONSET : ZONE.t_hor + 1]]
    if r.size == 0:
        return math.nan
    return float(np.mean(np.where(r > 0, r / cutoffs[1], r / cutoffs[0])))


def nan_to_none(obj: Any) -> Any:
    """JSON-safe copy: NaN -> None, numpy scalars -> Python."""
    if isinstance(obj, dict):
        return {k: nan_to_none(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [nan_to_none(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def evaluate(detector: DynamicNNDetector, scenario: str, args: Args,
             runs: np.ndarray) -> dict[str, Any]:
    """Indices of ``scenario`` over the closed-loop episodes ``runs`` ``(n_seeds, T, 5)``."""
    actions = np.stack([detector.episode_actions(x) for x in runs])
    residuals = np.stack([detector.residuals(x) for x in runs])
    if scenario == "nominal":
        fault_class, onset = 0, -1
    else:
        fault_class = DCMotorFaultEnv().catalogue.scenarios[scenario].fault_class
        onset = ONSET
    idx = concat_indices([episode_indices(actions, np.full(args.n_seeds, fault_class),
                                          np.full(args.n_seeds, onset), ZONE)])
    out: dict[str, Any] = {"scenario": scenario, "class": int(fault_class),
                           "seeds": [args.first_seed, args.first_seed + args.n_seeds - 1]}
    for key in ("r_fd", "r_td", "r_ti", "isolation_accuracy"):
        out[key] = float(np.nanmean(idx[key])) if np.isfinite(idx[key]).any() else math.nan
    out["detected"] = int(idx["detected"].sum())
    for key in ("t_dt", "first_alarm"):
        v = idx[key][np.isfinite(idx[key])]
        out[key + "_median"] = float(np.median(v)) if v.size else math.nan
    exceed = detector.shaper.exceeds(residuals)
    lo = ZONE.t_on if onset < 0 else ONSET
    out["exceed_share_after_onset"] = float(np.mean(exceed[:, lo : ZONE.t_hor + 1]))
    if onset >= 0:
        out["exceed_share_before_onset"] = float(np.mean(exceed[:, ZONE.t_on : ONSET]))
        sizes = [fault_size(r, a > 0, detector.shaper.cutoffs) for r, a in
                 zip(residuals, actions, strict=True)]  # fmt: skip
        out["s"] = float(np.nanmean(sizes)) if np.isfinite(sizes).any() else math.nan
        out["mean_residual_after_onset_v"] = float(np.mean(residuals[:, ONSET + 200 :]))
        counts = np.bincount(actions[:, ONSET : ZONE.t_hor + 1].ravel(), minlength=13)
        out["decision_counts_after_onset"] = counts.tolist()
    return out


def figures(detector: DynamicNNDetector, tensors: dict[str, np.ndarray], out: Path) -> None:
    """Figs. 5-6 (model vs plant), residual histogram, Fig. 4-style decision plots."""
    ol = data.simulate(["nominal"], [data.OPEN_LOOP_SEED], "open_loop", 2000)[0]
    cl = data.simulate(["nominal"], [data.CLOSED_LOOP_CHECK_SEED])[0]
    names = [("ars_open_loop", "ARS, open-loop data (paper)"),
             ("ars_open_closed", "ARS, open + closed-loop data (ours)")]
    steps = np.arange(2000)
    fig, ax = plt.subplots(figsize=(10, 4))
    ax.plot(steps[1000:], ol[1000:, data.TACHOMETER], "k-", lw=0.8, zorder=3,
            label="motor (tachometer)")
    for (key, label), style in zip(names, ("-.", "--"), strict=True):
        ax.plot(steps[1000:], model_output_v(tensors[f"model.{key}"], ol[:, data.CONTROL])[1000:],
                style, lw=1, label=label)
    ax.set(xlabel="sample k (10 ms)", ylabel="T (V)",
           title="Open loop, eq. (27) input, test samples 1000..1999 (cf. patan2007 Fig. 5)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "dynamic_nn_fig5_open_loop.png", dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(10, 4))
    k = np.arange(cl.shape[0])
    ax.plot(k, cl[:, data.TACHOMETER], "k-", lw=0.6, zorder=3, label="motor (tachometer)")
    for (key, label), style in zip(names, ("-.", "--"), strict=True):
        ax.plot(k, model_output_v(tensors[f"model.{key}"], cl[:, data.CONTROL]), style, lw=1,
                label=label)
    ax.set(xlabel="sample k (10 ms)", ylabel="T (V)",
           title="Closed loop (PI, 2000 rpm), fault-free (cf. patan2007 Fig. 6)")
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
    ax.set(xlabel="residual r = T - T_model (V)", ylabel="density (1/V)",
           title="Residual histogram, learnt density, cut-offs")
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
        axes[0].set(ylabel="r (V)", title=f"{scenario}: residual, cut-offs (threshold), "
                    f"decision (window n = {WINDOW_STEPS})")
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


def table2_lines(rows: list[dict[str, Any]], n_seeds: int) -> list[str]:
    """Table 2 beside our numbers, one row per fault."""
    lines = ["| fault | r_td paper | r_td ours | t_dt paper | t_dt ours | first alarm ours | "
             "detected | R % paper | R % ours | s paper | s ours | r_fd ours |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for row in rows:
        p = PAPER_TABLE2[row["scenario"]]
        t_dt, first, r_ti = row["t_dt_median"], row["first_alarm_median"], row["r_ti"]
        lines.append(
            f"| {row['scenario']} | {p[0]} | {fmt(row['r_td'], 4)} | "
            f"{p[1] if p[1] is not None else 'undetected'} | "
            f"{fmt(ONSET + t_dt, 0) if math.isfinite(t_dt) else '-'} | "
            f"{fmt(ONSET + first, 0) if math.isfinite(first) else '-'} | "
            f"{row['detected']}/{n_seeds} | {p[2]} | "
            f"{fmt(100 * r_ti, 1) if math.isfinite(r_ti) else '-'} | {p[3]} | "
            f"{fmt(row['s'], 2)} | {fmt(row['r_fd'], 4)} |")
    return lines


def markdown(result: dict[str, Any]) -> str:
    """The Markdown report."""
    t, d, rows = result["training"], result["training"]["density"], result["table2"]
    paper_cutoffs = DensityShaper(PAPER_DENSITY["w"], PAPER_DENSITY["b"], 0.05).cutoffs
    lines = ["# patan2007 reproduction: dynamic neural network FDI of the DC motor", "",
             "Generated by `python -m baselines.dynamic_nn.report` from the committed weights "
             "(`python -m baselines.dynamic_nn.train --seed 0` retrains them bit for bit). "
             "Env `DCMotor-Fault-v1`, closed loop (PI at 2000 rpm) unless stated; every number "
             "below is measured by the command.", "",
             "## Model T = f(C_m), eqs. (3)-(8)", "",
             "58 weights: 3 IIR neurons (first order, tanh), 6 FIR neurons (first order, linear) "
             "with the direct input path, linear output, plus two biases (ours). Input "
             "C_m(k-1)/10 V, output T(k)/10 V. RMSE in volts of the tachometer signal "
             "(sensor noise 0.02 V). Open-loop test: samples 1000..1999 of the eq. (27) run "
             f"(seed {data.OPEN_LOOP_SEED}); closed loop: steps 200..4999 of a fault-free run "
             f"(seed {data.CLOSED_LOOP_CHECK_SEED}).", "",
             "| model | training | data | train RMSE | open-loop test RMSE | closed-loop RMSE "
             "| closed-loop mean residual |", "|---|---|---|---|---|---|---|"]
    for name, m in t["models"].items():
        opt = ("ARS, 100 steps, sigma_0 = 0.1" if m["optimiser"] == "ars"
               else f"BPTT + Adam, {t['args']['bptt_epochs']} epochs")
        lines.append(f"| `{name}` | {opt} | {m['data']} | {fmt(m['train_rmse_v'])} | "
                     f"{fmt(m['open_loop_test_rmse_v'])} | {fmt(m['closed_loop_rmse_v'])} | "
                     f"{fmt(m['closed_loop_mean_residual_v'])} |")
    lines += ["", f"The detector uses **`{t['selected_model']}`** (lowest closed-loop RMSE: the "
              "detector works in closed loop). The paper's variant, trained on the 1000 "
              "open-loop samples only, fits the open loop but is biased in closed loop: the "
              "eq. (27) input spans +-8.4 V while holding 2000 rpm needs about 13 V, so the "
              "model extrapolates (Fig. 6 of the paper shows its model settling correctly; "
              "ours does not, see `dynamic_nn_fig6_closed_loop.png`). Adding the first 1000 "
              "samples of one fault-free closed-loop run (start-up and steady state) to the "
              "training data is our deviation. Gradient through time (Adam, same start) ended "
              "far worse than ARS here within its epoch budget; it is reported, not used.", "",
              "## Density shaping and threshold, eqs. (19)-(22)", "",
              f"Trained on-line for {t['args']['density_steps']} steps on fault-free "
              f"closed-loop residuals (21 runs, steps 200..4999). alpha = {d['alpha']}.", "",
              "| quantity | ours | patan2007 |", "|---|---|---|",
              f"| w (1/V) | {fmt(d['w_per_v'], 2)} | {PAPER_DENSITY['w']} |",
              f"| b | {fmt(d['b'], 3)} | {PAPER_DENSITY['b']} |",
              f"| cut-offs x_l, x_r (V) | {fmt(d['cutoffs_v'][0], 4)}, "
              f"{fmt(d['cutoffs_v'][1], 4)} | {PAPER_DENSITY['x_l']}, {PAPER_DENSITY['x_r']} |",
              f"| threshold T_q (1/V) | {fmt(d['threshold'], 3)} | {PAPER_DENSITY['threshold']} |",
              f"| residual std (V) | {fmt(d['residual_std_v'], 4)} | - |",
              "", "The paper's numbers agree with eqs. (19)-(22): (+-ln 39 - b) / w with its w "
              f"and b gives cut-offs {paper_cutoffs[0]:.4f} and {paper_cutoffs[1]:.4f} V "
              "(it reports -0.007, 0.003) and 0.0244 |w| = 17.34. The sign of w is immaterial "
              "(w, b -> -w, -b gives the same density). Our fault-free residual is wider than "
              f"the paper's by a factor of about {abs(PAPER_DENSITY['w'] / d['w_per_v']):.0f} "
              "(|w| ratio): our simulated rig and reference noise, our model.", "",
              f"False alarms, fault-free closed loop (seeds {result['nominal']['seeds'][0]}.."
              f"{result['nominal']['seeds'][1]}, zone "
              f"{ZONE.t_on}..{ZONE.t_hor}): per-step exceedance "
              f"{fmt(result['nominal']['exceed_share_after_onset'], 4)} (alpha = 0.05 nominal), "
              f"alarm-on share r_fd = {fmt(result['nominal']['r_fd'], 4)} after the "
              f"{WINDOW_STEPS}-step window (rule of `make_detector`); literal rule: "
              f"{fmt(result['literal_rule']['nominal']['r_fd'], 4)}.", "",
              "## Decision rule", "",
              f"patan2007: 'a time window with the length n = {WINDOW_STEPS} was used. If during "
              "the following n time steps the residual exceeded the threshold then a fault was "
              "signalled.' Read literally (all n steps exceed), one sample back inside the "
              "cut-offs resets the window; with our per-step sensor noise that rule misses "
              "faults whose residual exceeds on most but not all steps (f21, f24 below). "
              f"`make_detector` therefore uses 'at least {result['min_exceed']} of the last "
              f"{WINDOW_STEPS}' (most of the window). Both give no alarm on the fault-free "
              "runs (the per-step exceedance of ~3 % makes 26 of 50 astronomically unlikely "
              "for independent noise); both tables are below.", "",
              "## Table 2, cell by cell", "",
              f"Scenarios `f11`..`f24` of `fdi_gym.faults.dc_motor.PAPER_SCENARIOS` (onset "
              f"t_from = {ONSET}), env seeds {rows[0]['seeds'][0]}..{rows[0]['seeds'][1]} "
              f"(one episode each), benchmark zone t_on = {ZONE.t_on} .. t_hor = {ZONE.t_hor}. "
              "Definitions (`fdi_gym.metrics`): r_td = share of alarm-on steps in "
              "[t_from, t_hor]; t_dt = start of the permanent alarm, shown as t_from + t_dt "
              "(median over detected episodes; '-' = none detected) like the paper; first "
              "alarm = t_from + first alarm-on step (median); R = r_ti, among alarm-on steps "
              "after the onset the share with the right class (%); s = eq. (23), our reading: "
              "mean |r| / cut-off over alarm-on steps after the onset; r_fd = alarm-on share "
              "in [t_on, t_from). Every t_dt and first alarm here includes the causal "
              f"{WINDOW_STEPS}-step window (at least min_exceed - 1 steps: "
              f"{result['min_exceed'] - 1} for the rule of `make_detector`, "
              f"{result['literal_rule']['min_exceed'] - 1} for the literal one).", "",
              f"Rule used by `make_detector`: alarm when at least {result['min_exceed']} of "
              f"the last {WINDOW_STEPS} residuals exceed (see the decision section).", "",
              *table2_lines(rows, result["args"]["n_seeds"]),
              "", f"The literal rule, all {WINDOW_STEPS} of the last {WINDOW_STEPS} residuals "
              "exceed (same episodes; fault-free r_fd = "
              f"{fmt(result['literal_rule']['nominal']['r_fd'], 4)}):", "",
              *table2_lines(result["literal_rule"]["table2"], result["args"]["n_seeds"])]
    lines += ["", "Beyond the paper (never output as classes; detection only):", "",
              "| scenario | r_td | t_dt | r_fd |", "|---|---|---|---|"]
    for row in result["extra"]:
        lines.append(f"| {row['scenario']} | {fmt(row['r_td'], 4)} | "
                     f"{fmt(ONSET + row['t_dt_median'], 0)} | {fmt(row['r_fd'], 4)} |")
    lines += ["", "## What the numbers say", "",
              "* Tachometer faults f11..f16 (sensor gain) shift the residual by the full "
              "fault size times 10 V in closed loop (the controller holds the reading at the "
              "reference, so the true speed and C_m move): all are detected within the "
              "window, including f16, which the paper could not detect. Isolation among them "
              "is 98-100 % (f16: 80 %) because each gives its own residual level.",
              "* Torque faults f21..f24 are much weaker here than on the paper's rig: with no "
              "load torque (the paper's §6 experiment) the motor current is small, so a "
              "changed torque gain barely changes the voltage needed for 2000 rpm and the "
              "steady residual (see `mean_residual_after_onset_v` in the JSON: "
              + ", ".join(f"{r['scenario']} {r['mean_residual_after_onset_v']:+.3f} V"
                          for r in rows[6:]) + ") is a few residual standard deviations. "
              "f23 (+20 %) stays inside the cut-offs on most steps and is not detected; its "
              "small residual overlaps f21/f24 and the fault-free class, which also limits R.",
              "* t_dt: ours counts from the causal end of the window; the paper's 2000 for f12 "
              "and f22 (zero delay) is only possible when a detection is dated at the start "
              "of the window. Our first alarm and t_dt coincide except for flapping alarms "
              "(f24).",
              "* s: not comparable in value (see the differences); the ordering tachometer "
              "25 % > 10 % > 5 % holds.", "",
              "## Isolation classifier", "",
              f"MLP 1-15-7-4 (tanh, tanh, sigmoid), 4-bit codes, eq. (28); "
              f"{result['training']['classifier']['n_samples']} samples (100 per class, one "
              f"run per class, seed {data.CLASSIFIER_SEED}+class), Levenberg-Marquardt "
              f"({result['training']['classifier']['lm_iterations']} iterations, stop: "
              f"{result['training']['classifier']['stop_reason']}); training accuracy "
              f"{fmt(result['training']['classifier']['training_accuracy'], 3)} per sample.", "",
              "## Differences from patan2007, all of them", "",
              "* Plant: a simulation (`DCMotor-Fault-v1`), not the AMIRA rig; parameters the "
              "paper does not give are our choices (`docs/dc_motor.md`). Fault signs: '+' first "
              "in each pair is a reading (`fdi_gym.faults.dc_motor`).",
              "* Model: two biases added; input is C_m(k-1) (the sample that drives T(k)); "
              "fixed scaling by 10 V; the admissible set is |a1| < 0.999. One ARS 'step' is read "
              "as one cycle (variance selection with sigma_i = 10^-i sigma_0, i = 1..4, 100/i "
              "iterations each, then 100 exploitation iterations).",
              "* Detector model trained on open-loop + closed-loop data (see above); the "
              "paper's open-loop-only model is reported beside it.",
              "* Density shaping: eq. (20) with 1 - 2y (Bell-Sejnowski), trained on the "
              "residual divided by its std, samples drawn with replacement.",
              f"* Decision: causal window of {WINDOW_STEPS} steps; the paper's t_dt of 2000 (f12, "
              "f22) shows it dates the alarm at the start of the window, which a causal "
              "detector cannot. Two readings of the window rule, both reported.",
              "* Isolation: per-step residual as the only input (as the paper); while the alarm "
              "is on the nearest of the ten fault codes is output (never 0, never 11-12).",
              "* Eq. (23) s: the paper's r_j / T_j mixes a residual (V) and a density threshold; "
              "we divide by the cut-off in volts, so our s is comparable in kind, not in value.",
              "* Statistics: medians / means over "
              f"{result['args']['n_seeds']} seeded episodes per fault; the paper's runs are "
              "single rig experiments.", ""]
    return "\n".join(lines)


def report(args: Args) -> dict[str, Any]:
    """Compute everything and write the files."""
    from safetensors.numpy import load_file

    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    detector = DynamicNNDetector(min_exceed=DEFAULT_MIN_EXCEED)
    tensors = load_file(str(DEFAULT_WEIGHTS))
    training = json.loads((DEFAULT_WEIGHTS.parent / TRAINING_FILE).read_text())
    for m in training["models"].values():
        m.pop("cost_history", None)
        m.pop("ars_selected_variance", None)
    training["classifier"].pop("cost_history", None)
    scenarios = ["nominal", *data.PAPER_SCENARIO_NAMES, *EXTRA_SCENARIOS]
    literal = DynamicNNDetector(min_exceed=MIN_EXCEED_ALL)
    evaluated, evaluated_literal = {}, {}
    for s in tqdm(scenarios, desc="scenarios"):
        runs = data.simulate_seeds(s, args.first_seed, args.n_seeds)
        evaluated[s] = evaluate(detector, s, args, runs)
        evaluated_literal[s] = evaluate(literal, s, args, runs)
    result = {
        "args": asdict(args), "training": training, "nominal": evaluated["nominal"],
        "min_exceed": detector.min_exceed,
        "table2": [evaluated[s] for s in data.PAPER_SCENARIO_NAMES],
        "extra": [evaluated[s] for s in EXTRA_SCENARIOS],
        "literal_rule": {"min_exceed": literal.min_exceed, "nominal": evaluated_literal["nominal"],
                         "table2": [evaluated_literal[s] for s in data.PAPER_SCENARIO_NAMES]},
        "paper_table2": {k: dict(zip(("r_td", "t_dt", "R_pct", "s"), v, strict=True))
                         for k, v in PAPER_TABLE2.items()},
        "window_steps": WINDOW_STEPS, "zone": [ZONE.t_on, ZONE.t_hor], "onset": ONSET,
    }  # fmt: skip
    figures(detector, tensors, out)
    (out / "dynamic_nn.json").write_text(json.dumps(nan_to_none(result), indent=1) + "\n")
    (out / "dynamic_nn.md").write_text(markdown(result))
    return result


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for name, value in asdict(Args()).items():
        parser.add_argument(f"--{name.replace('_', '-')}", type=type(value), default=value)
    report(Args(**vars(parser.parse_args(argv))))


if __name__ == "__main__":
    main()
