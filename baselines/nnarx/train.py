"""Train the two NNARX models of messai2005 and their thresholds; write the weight files.

    python -m baselines.nnarx.train --seed 0                                 # weights/paper/
    python -m baselines.nnarx.train --seed 0 --variation realistic --obs false  # weights/realistic/

reproduce ``baselines/nnarx/weights/paper/`` and ``weights/realistic/`` bit for bit
(single-threaded deterministic torch, float64, fixed data seeds; only the initial weights
depend on ``--seed``), except ``training_run.json``, which records the command, the wall times
and the measured cost of one LM iteration (timings differ from run to run). ``paper`` trains on
``TwoTanks-Fault-Paper-v1`` runs (messai2005's data, the reproduction report's weights);
``realistic`` on fault-free episodes of the ranked ``TwoTanks-Fault-v1``'s training set
(recipe ``two_tanks_ranked``, see :mod:`baselines.nnarx.data`; not the calibration episodes,
which the ranked row's decision threshold is calibrated on). The board row's weights
(``weights/ranked/``: the own-level reading of step 2 on that data, a classifier of the
residuals and the calibrated decision layer) are trained by
:mod:`baselines.nnarx.train_ranked`, which calls steps 2-3 below. Steps, per tank:

1. **Structure check by OBS** (messai2005: "starting from a structure using n_e inputs and 7
   hidden neurons, the Optimal Brain Surgeon algorithm was used to remove the parts that are
   not needed"). The oversized net has n_a = 5 level lags and n_b = 5 lags of all six
   actuators (5 + 30 = 35 inputs; the paper's "n_e = n_a + 2 n_b" cannot be read literally
   with six actuators) and 7 tanh units, trained by Levenberg-Marquardt from ``obs_inits``
   initialisations and pruned by OBS until the validation RMS error exceeds the best one seen
   by more than ``obs_tolerance``. Which lags survive is reported.
   Skipped with ``--obs false`` (the realistic weights: the detector never uses the pruned
   nets).
2. **The detector's model**: the paper's chosen net, 21 inputs (the last three samples of the
   tank's level and of the six actuator commands, n_a = n_b = 3, delay n_k = 1), 8 tanh units,
   1 linear output, trained by Levenberg-Marquardt from ``n_inits`` = 20 random
   initialisations with at most ``max_iter`` iterations each; the initialisation with the
   lowest validation RMS error is kept. Then the second reading of the inputs, both levels
   (24 inputs, ``nnarx_both_levels.safetensors``), the same way, after both tanks of the
   first (so the first reading's weights do not depend on whether the second is trained).
3. **Thresholds**: residuals of both models on held-out fault-free runs (paper: from
   h1 = h2 = 0.5 m, the fault runs' start); the 0.5 % and 99.5 % quantiles per residual (1 %
   per-step false-alarm probability per residual, messai2005's P = 1 %).

Timing convention (why n_k = 1): the env's observation at step k holds the reading of h(k) and
the actuator commands of step k, which act on the interval k .. k+1; so h(k) depends on the
commands of steps k-1, k-2, ..., and the one-step prediction of h_i(k) uses samples k-1, k-2,
k-3 only.

Iteration budget: the paper allows 5000 LM iterations per initialisation; the training cost
is flat to 4 significant digits after about 100 iterations (``training_log.json``: each start's
``train_rms_history_m``), so ``max_iter = 100``. What one iteration costs is measured by every
training (``training_run.json``: ``lm_seconds_per_iteration``) and the report quotes it.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors.torch import save_file
from torch.func import grad, vmap
from tqdm.auto import tqdm

from baselines.common import (
    deterministic_torch,
    fit_thresholds,
    levenberg_marquardt,
    obs_prune,
    per_sample_residuals,
)
from baselines.common.training_run import write_training_run
from baselines.common.windowing import regressor_names
from baselines.nnarx.data import (
    ACTUATOR_NAMES,
    LEVEL_INPUTS,
    LEVEL_NAMES,
    N_SAMPLES,
    controller_mode,
    level_columns,
    seen_modes,
    tank_regressors,
    training_runs,
)
from baselines.nnarx.model import NetShape, Scaler, forward_torch, init_params

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
#: The weight files of each reading of the inputs (``baselines.nnarx.data.LEVEL_INPUTS``).
MODEL_FILES = {"own": "nnarx.safetensors", "both": "nnarx_both_levels.safetensors"}
OBS_FILE = "nnarx_obs.safetensors"
LOG_FILE = "training_log.json"

#: The detector's structure (messai2005 §IV.B).
N_A, N_B, N_K, N_HIDDEN = 3, 3, 1, 8
#: The oversized structure OBS starts from.
OBS_N_A, OBS_N_B, OBS_N_HIDDEN = 5, 5, 7


@dataclass
class Args:
    """Training options (defaults = the committed weights)."""

    seed: int = 0
    variation: str = "paper"
    obs: bool = True
    n_inits: int = 20
    max_iter: int = 100
    obs_inits: int = 3
    obs_max_iter: int = 100
    obs_retrain_iter: int = 5
    obs_tolerance: float = 0.02
    obs_max_removals: int = 1000
    false_alarm: float = 0.01
    n_samples: int = N_SAMPLES
    #: Default: ``weights/<variation>``.
    out_dir: str = ""
    progress: bool = True

    def output_dir(self) -> Path:
        return Path(self.out_dir) if self.out_dir else WEIGHTS_DIR / self.variation


@dataclass
class TankData:
    """Standardised torch tensors of one tank's identification and validation sets."""

    x_scaler: Scaler
    y_scaler: Scaler
    x_train: torch.Tensor
    y_train: torch.Tensor
    x_val: torch.Tensor
    y_val: torch.Tensor


def stacked_regressors(
    runs: list[np.ndarray], tank: int, n_a: int, n_b: int, level_inputs: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(X, y, steps)`` of several runs, each run's regressors inside that run only."""
    parts = [tank_regressors(run, tank, n_a, n_b, N_K, level_inputs) for run in runs]
    return tuple(np.concatenate([p[i] for p in parts]) for i in range(3))  # type: ignore[return-value]


def prepare(
    ident: list[np.ndarray],
    val: list[np.ndarray],
    tank: int,
    n_a: int,
    n_b: int,
    level_inputs: str = "own",
) -> TankData:
    x, y, _ = stacked_regressors(ident, tank, n_a, n_b, level_inputs)
    xv, yv, _ = stacked_regressors(val, tank, n_a, n_b, level_inputs)
    sx, sy = Scaler.fit(x), Scaler.fit(y[:, None])

    def t(a: np.ndarray) -> torch.Tensor:
        return torch.tensor(a, dtype=torch.float64)

    return TankData(
        sx,
        sy,
        t(sx.transform(x)),
        t(sy.transform(y[:, None])[:, 0]),
        t(sx.transform(xv)),
        t(sy.transform(yv[:, None])[:, 0]),
    )


def rms_m(
    shape: NetShape, params: torch.Tensor, x: torch.Tensor, y: torch.Tensor, y_std: float
) -> float:
    """RMS one-step prediction error in metres."""
    r = forward_torch(shape, params, x) - y
    return float(r.pow(2).mean().sqrt()) * y_std


def fit_multistart(
    shape: NetShape,
    data: TankData,
    n_inits: int,
    max_iter: int,
    generator: torch.Generator,
    desc: str,
    progress: bool,
):
    """LM from ``n_inits`` random starts; returns (best params, per-start records, LM
    iterations done)."""
    residual_fn, jacobian_fn = per_sample_residuals(
        lambda p, x: forward_torch(shape, p, x[None])[0], data.x_train, data.y_train
    )
    y_std = float(data.y_scaler.std[0])
    best, best_val, records = None, math.inf, []
    n_iterations = 0
    for start in tqdm(range(n_inits), desc=desc, disable=not progress):
        result = levenberg_marquardt(
            residual_fn, init_params(shape, generator), max_iter=max_iter, jacobian_fn=jacobian_fn
        )
        n_iterations += result.n_iter
        val = rms_m(shape, result.params, data.x_val, data.y_val, y_std)
        n = data.y_train.numel()
        records.append(
            {
                "start": start,
                "n_iter": result.n_iter,
                "stop_reason": result.stop_reason,
                "train_rms_m": math.sqrt(2 * result.cost / n) * y_std,
                "validation_rms_m": val,
                "train_rms_history_m": [math.sqrt(2 * c / n) * y_std for c in result.cost_history],
            }
        )
        if val < best_val:
            best, best_val = result.params, val
    return best, records, n_iterations


def level_sensitivity(shape: NetShape, params: torch.Tensor, data: TankData, n_levels: int):
    """Mean over the validation set of the sum over the level inputs (every lag of every level
    in the regressor, the first ``n_levels`` columns) of (d yhat(k) / d y_j(k-i))^2 (metres per
    metre): the sensor noise the prediction propagates, each level sensor having the same
    sigma."""

    def predict(x: torch.Tensor) -> torch.Tensor:
        return forward_torch(shape, params, x[None])[0]

    g = vmap(grad(predict))(data.x_val)[:, :n_levels]  # d z_hat / d x_std, level columns
    scale = torch.tensor(data.y_scaler.std[0] / data.x_scaler.std[:n_levels])
    return float(((g * scale) ** 2).sum(dim=1).mean())


def run_obs(data: TankData, args: Args, generator: torch.Generator, tank: int):
    shape = NetShape(data.x_train.shape[1], OBS_N_HIDDEN)
    params, starts, _ = fit_multistart(
        shape,
        data,
        args.obs_inits,
        args.obs_max_iter,
        generator,
        f"LM oversized NN{tank}",
        args.progress,
    )
    residual_fn, jacobian_fn = per_sample_residuals(
        lambda p, x: forward_torch(shape, p, x[None])[0], data.x_train, data.y_train
    )
    y_std = float(data.y_scaler.std[0])

    def validation_fn(p: torch.Tensor) -> float:
        return rms_m(shape, p, data.x_val, data.y_val, y_std)

    # Biases are not pruned (the net needs its offsets; OBS papers prune connections).
    prunable = torch.zeros(shape.n_params, dtype=torch.bool)
    prunable[: shape.n_hidden * shape.n_in] = True
    prunable[shape.n_hidden * (shape.n_in + 1) : shape.n_hidden * (shape.n_in + 2)] = True
    pruned, mask, steps = prune_connections(
        residual_fn, jacobian_fn, params, validation_fn, prunable, args, tank
    )
    names = regressor_names([LEVEL_NAMES[tank - 1]], ACTUATOR_NAMES, OBS_N_A, OBS_N_B, N_K)
    w1_mask = mask[: shape.n_hidden * shape.n_in].reshape(shape.n_hidden, shape.n_in)
    w2_mask = mask[shape.n_hidden * (shape.n_in + 1) : shape.n_hidden * (shape.n_in + 2)]
    live_units = w2_mask & w1_mask.any(dim=1)
    used_inputs = [names[i] for i in range(shape.n_in) if bool(w1_mask[live_units, i].any())]
    log = {
        "n_in": shape.n_in,
        "n_hidden": shape.n_hidden,
        "n_weights_start": shape.n_params,
        "n_weights_kept": int(mask.sum()),
        "starts": strip_history(starts),
        "validation_rms_start_m": validation_fn(params),
        "validation_rms_kept_m": validation_fn(pruned),
        "live_hidden_units": int(live_units.sum()),
        "inputs_used": used_inputs,
        "steps": [asdict(s) for s in steps],
    }
    return pruned, mask, log


def prune_connections(residual_fn, jacobian_fn, params, validation_fn, prunable, args, tank):
    """OBS over the connection weights; the biases are retrained but never removed."""
    return obs_prune(
        residual_fn,
        params,
        validation_fn,
        mask=torch.ones_like(prunable),
        candidates=prunable,
        jacobian_fn=jacobian_fn,
        retrain_iter=args.obs_retrain_iter,
        tolerance=args.obs_tolerance,
        max_removals=args.obs_max_removals,
        progress=args.progress,
        description=f"OBS NN{tank}",
    )


def known_mode_steps(samples: np.ndarray, modes: np.ndarray) -> np.ndarray:
    """For every complete target step k >= 3: are the modes of samples k-1..k-3 all in
    ``modes``? (The same rule as ``NNARXDetector.residuals``.)"""
    known = modes[controller_mode(samples)]
    return known[2:-1] & known[1:-2] & known[:-3]


def save_tensors(tensors: dict[str, torch.Tensor], path: Path, config: dict[str, str]) -> None:
    """safetensors file with ONE metadata entry, ``config`` (sorted JSON): safetensors writes
    a metadata map in hash order, which would make two identical trainings differ in bytes."""
    save_file(
        {k: v.contiguous() for k, v in tensors.items()},
        str(path),
        {"config": json.dumps(config, sort_keys=True)},
    )


def strip_history(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{k: v for k, v in r.items() if k != "train_rms_history_m"} for r in records]


def fit_reading(
    level_inputs: str, runs, known: list[np.ndarray], args: Args, generator: torch.Generator
) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    """The two nets of one reading of the inputs, their thresholds; (tensors, log)."""
    n_levels = N_A * len(level_columns(1, level_inputs))
    shape = NetShape(n_levels + 6 * N_B, N_HIDDEN)
    tensors: dict[str, torch.Tensor] = {}
    log: dict[str, Any] = {"n_in": shape.n_in, "n_hidden": shape.n_hidden, "tanks": {}}
    residual_columns, lm_iterations, lm_seconds = [], 0, 0.0
    for tank in (1, 2):
        data = prepare(runs.identification, runs.validation, tank, N_A, N_B, level_inputs)
        began = time.perf_counter()
        params, starts, n_iter = fit_multistart(
            shape,
            data,
            args.n_inits,
            args.max_iter,
            generator,
            f"LM NN{tank} ({shape.n_in}-{N_HIDDEN}-1, {level_inputs} level inputs)",
            args.progress,
        )
        lm_seconds += time.perf_counter() - began
        lm_iterations += n_iter
        y_std = float(data.y_scaler.std[0])
        sens = level_sensitivity(shape, params, data, n_levels)
        x_thr, y_thr, _ = stacked_regressors(runs.threshold, tank, N_A, N_B, level_inputs)
        x_thr_t = torch.tensor(data.x_scaler.transform(x_thr))
        pred = data.y_scaler.inverse(forward_torch(shape, params, x_thr_t).numpy()[:, None])[:, 0]
        known_all = np.concatenate(known)
        residual_columns.append(np.where(known_all, y_thr - pred, np.nan))
        # The validation runs' first 300 s (paper: the start from h = 1 m, which the
        # identification run from 0 m never visits) left out, run by run.
        after = np.concatenate([np.arange(len(v) - N_A) >= 300 - N_A for v in runs.validation])
        log["tanks"][str(tank)] = {
            "train_rms_m": rms_m(shape, params, data.x_train, data.y_train, y_std),
            "validation_rms_m": rms_m(shape, params, data.x_val, data.y_val, y_std),
            "validation_rms_after_300_m": rms_m(
                shape, params, data.x_val[after], data.y_val[after], y_std
            ),
            "threshold_run_residual_std_m": float(np.std((y_thr - pred)[known_all])),
            "mean_sum_sq_level_sensitivity": sens,
            "ideal_residual_std_m": 0.01 * math.sqrt(1.0 + sens),
            "starts": starts,
        }
        prefix = f"nn{tank}."
        tensors[prefix + "params"] = params
        tensors[prefix + "input_mean"] = torch.tensor(data.x_scaler.mean)
        tensors[prefix + "input_std"] = torch.tensor(data.x_scaler.std)
        tensors[prefix + "output_mean"] = torch.tensor(data.y_scaler.mean)
        tensors[prefix + "output_std"] = torch.tensor(data.y_scaler.std)
    thresholds = fit_thresholds(np.stack(residual_columns, axis=1), args.false_alarm)
    tensors["thresholds.low"] = torch.tensor(thresholds.low)
    tensors["thresholds.high"] = torch.tensor(thresholds.high)
    log["thresholds_m"] = {
        "low": thresholds.low.tolist(),
        "high": thresholds.high.tolist(),
        "false_alarm_per_residual": args.false_alarm,
    }
    log["lm"] = {"iterations": lm_iterations, "seconds": lm_seconds}
    return tensors, log


def reading_metadata(args: Args, level_inputs: str, n_in: int) -> dict[str, str]:
    """The ``config`` metadata of one reading's weight file."""
    return {
        "n_a": str(N_A),
        "n_b": str(N_B),
        "n_k": str(N_K),
        "n_hidden": str(N_HIDDEN),
        "seed": str(args.seed),
        "false_alarm": repr(args.false_alarm),
        "variation": args.variation,
        "level_inputs": level_inputs,
        "layout": f"W1(n_hidden x {n_in}) | b1 | w2 | b2; inputs [levels(k-1), "
        "levels(k-2), levels(k-3), u(k-1) x6, u(k-2) x6, u(k-3) x6], "
        "levels = the tank's own level ('own') or level1, level2 "
        "('both'), u = P1 P2 V1 V2 V3 V4",
    }


def train(args: Args) -> dict[str, Any]:
    """Run the whole training; write the weight files, the log and ``training_run.json`` into
    ``args.output_dir()``. Returns the log."""
    began = time.perf_counter()
    generator = deterministic_torch(args.seed)
    out = args.output_dir()
    out.mkdir(parents=True, exist_ok=True)
    runs = training_runs(args.variation, args.n_samples)
    log: dict[str, Any] = {
        "args": {k: v for k, v in asdict(args).items() if k not in ("out_dir", "progress")},
        "data": runs.description,
        "noise_std_m": 0.01,
        "obs": {},
        "readings": {},
    }
    # The detector abstains while its regressor holds a controller mode the identification
    # runs never visited (see baselines.nnarx.detector); thresholds use the same steps.
    modes = seen_modes(np.concatenate(runs.identification))
    known = [known_mode_steps(run, modes) for run in runs.threshold]
    obs_tensors: dict[str, torch.Tensor] = {}
    timings: dict[str, Any] = {}
    if args.obs:
        obs_began = time.perf_counter()
        for tank in (1, 2):
            obs_data = prepare(runs.identification, runs.validation, tank, OBS_N_A, OBS_N_B)
            pruned, mask, log["obs"][str(tank)] = run_obs(obs_data, args, generator, tank)
            obs_tensors[f"nn{tank}.params"] = pruned
            obs_tensors[f"nn{tank}.mask"] = mask.to(torch.uint8)
        timings["obs_wall_s"] = time.perf_counter() - obs_began
    for level_inputs in LEVEL_INPUTS:
        tensors, log["readings"][level_inputs] = fit_reading(
            level_inputs, runs, known, args, generator
        )
        lm = log["readings"][level_inputs].pop("lm")
        timings[f"lm_{level_inputs}"] = {
            "iterations": lm["iterations"],
            "wall_s": lm["seconds"],
            "seconds_per_iteration": lm["seconds"] / max(lm["iterations"], 1),
        }
        tensors["modes.seen"] = torch.tensor(modes.astype(np.uint8))
        n_in = log["readings"][level_inputs]["n_in"]
        save_tensors(
            tensors, out / MODEL_FILES[level_inputs], reading_metadata(args, level_inputs, n_in)
        )
    log["modes_seen"] = np.flatnonzero(modes).tolist()
    log["threshold_run_known_share"] = float(np.concatenate(known).mean())
    if args.obs:
        save_tensors(
            obs_tensors,
            out / OBS_FILE,
            {
                "n_a": str(OBS_N_A),
                "n_b": str(OBS_N_B),
                "n_hidden": str(OBS_N_HIDDEN),
                "seed": str(args.seed),
            },
        )
    (out / LOG_FILE).write_text(json.dumps(log, indent=1) + "\n")
    # One LM iteration of the paper's 21-8-1 net, as the report quotes it.
    timings["lm_seconds_per_iteration"] = timings["lm_own"]["seconds_per_iteration"]
    timings["n_train_samples"] = int(sum(len(r) - N_A for r in runs.identification))
    write_training_run(out, _command(args), log["args"], time.perf_counter() - began, timings)
    return log


def _command(args: Args) -> str:
    """The command line that reproduces ``args`` (what ``training_run.json`` records)."""
    defaults = Args()
    parts = [
        f"--{f.name.replace('_', '-')} {getattr(args, f.name)}"
        for f in fields(Args)
        if f.name not in ("out_dir", "progress")
        and getattr(args, f.name) != getattr(defaults, f.name)
    ]
    return " ".join(["python -m baselines.nnarx.train", *parts])


def parse_args(argv: list[str] | None = None) -> Args:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    for f in fields(Args):
        default = f.default
        if isinstance(default, bool):
            parser.add_argument(
                f"--{f.name.replace('_', '-')}",
                type=lambda s: s.lower() in ("1", "true", "yes"),
                default=default,
            )
        else:
            parser.add_argument(
                f"--{f.name.replace('_', '-')}", type=type(default), default=default
            )
    return Args(**vars(parser.parse_args(argv)))


def main(argv: list[str] | None = None) -> None:
    log = train(parse_args(argv))
    for level_inputs, reading in log["readings"].items():
        for tank, entry in reading["tanks"].items():
            print(
                f"NN{tank} ({level_inputs} level inputs): train RMS "
                f"{entry['train_rms_m']:.5f} m, validation RMS {entry['validation_rms_m']:.5f} "
                f"m (after 300 s: {entry['validation_rms_after_300_m']:.5f} m), ideal "
                f"{entry['ideal_residual_std_m']:.5f} m"
            )
    for tank, entry in log["obs"].items():
        print(f"OBS NN{tank}: kept {entry['n_weights_kept']}/{entry['n_weights_start']} weights")


if __name__ == "__main__":
    main()
