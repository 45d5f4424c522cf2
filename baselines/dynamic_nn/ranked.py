"""The ranked row ``dynamic-nn-patan2007``: patan2007's method trained on ``DCMotor-Fault-v1``'s
own data, with the shared decision layer. One command retrains the committed files:

    python -m baselines.dynamic_nn.train --variation realistic --seed 0

(the same as ``python -m baselines.dynamic_nn.ranked --seed 0``), into
``baselines/dynamic_nn/weights/realistic/``. Steps:

1. **Data.** The ranked dataset (``fdi_gym.datasets`` recipe ``dc_motor_ranked``, base seed
   ``--seed``: every class drawn like the official splits -- parameter spread, load steps,
   set points, the warm start, fault sizes in their bands -- on the dataset's own seeds,
   disjoint from dev, test and the calibration episodes), ``--episodes-per-class`` episodes
   of each of the 13 classes, float32 as a detector receives them.
2. **Model** (patan2007 eqs. 3-8, :mod:`baselines.dynamic_nn.ranked_net`): the cascade network
   with the ranked env's observed drive signals as inputs (C_m, the load current I_g, the
   speed reference), warm-started, trained by ARS (eqs. 10-12, ``--ars-steps`` cycles,
   sigma_0 = 0.1) on the MSE of the tachometer signal over the first ``--model-episodes``
   fault-free episodes.
3. **Residual and density shaping** (eqs. 19-22): ``r = T - T_model`` of every fault-free
   episode of the dataset (steps ``t_on`` = 200 on) trains the logistic unit for
   ``--density-steps`` on-line steps; the per-step fault log-odds is
   ``log T_q - log q(r)`` (``> 0`` exactly when ``r`` is outside the alpha = 0.05 cut-offs).
4. **Isolation MLP** 1-15-7-4 (§6.3), Levenberg-Marquardt, ``--lm-steps``: on residual samples
   of every class (:func:`classifier_samples`: fault-free any scored step; a fault the steps
   within two detection windows of its onset whose log-odds exceed the dataset's own
   fault-free 95 % episode peak, the residuals an alarm is raised on), at most
   ``--samples-per-class`` each. The 4-bit outputs, read as independent bit probabilities,
   give the log-posterior of each fault class 1..12 (the paper's eq. 28 decodes the nearest
   code; the decision layer needs scores).
5. **Decision** (:mod:`baselines.common.decision`, not the paper's window rule): per-step class
   log-scores ``[0, s + log P(c | fault)]``, thresholds calibrated on
   ``--calibration-episodes`` fault-free calibration episodes
   (:mod:`fdi_gym.benchmark.calibration`) to at most ``--budget`` of them alarmed, then the
   persistence, margin and class rule chosen for the isolation score on the dev split (never
   the test split).

Writes ``dynamic_nn.safetensors``, ``decision.json`` and ``training.json`` (a pure function of
the code and ``--seed``) and ``training_run.json`` (command, wall times: differ run to run).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.dynamic_nn import classifier
from baselines.dynamic_nn import ranked_net as rnet
from baselines.dynamic_nn.density import DensityShaper

ENV_ID = "DCMotor-Fault-v1"
WEIGHTS_DIR = Path(__file__).resolve().parent / "weights" / "realistic"
WEIGHTS_FILE = "dynamic_nn.safetensors"
DECISION_FILE = "decision.json"
TRAINING_FILE = "training.json"
#: The env's t_on: residuals before it are not used for the density.
STEADY_FROM = 200
#: Fault classes of the env (1..12) and the classes the classifier codes (0..12).
N_CLASSES = 13
FAULT_CLASSES = tuple(range(1, N_CLASSES))
#: The decision layer's tuning grid on dev. :func:`~baselines.common.decision.tune` keeps the
#: first of equally scoring candidates, so the margins go from the largest down: of rules that
#: tie on dev the one alarming least on the calibration episodes is kept (a tie is common here:
#: the residual's onset steps are far above every threshold tried).
PERSISTENCES = (1, 2, 3, 5, 10, 30)
MARGINS = (4.0, 2.0, 1.0, 0.0)
#: Bit probabilities are clipped to [EPS, 1 - EPS] before their logarithm.
EPS = 1e-6


@dataclass(frozen=True)
class Args:
    """Training settings (defaults = the committed weights)."""

    seed: int = 0
    episodes_per_class: int = 48
    model_episodes: int = 8
    ars_steps: int = 60
    sigma0: float = 0.1
    density_steps: int = 100_000
    density_learning_rate: float = 0.01
    alpha: float = 0.05
    samples_per_class: int = 150
    lm_steps: int = 150
    calibration_episodes: int = 200
    budget: float = 0.05
    #: Tune on dev (False: a fixed rule, for the reduced retraining test).
    dev: bool = True
    #: Steps per episode (None: the env's 5000; smaller for tests).
    n_steps: int | None = None
    #: Default: ``weights/realistic``.
    out_dir: str = ""

    def output_dir(self) -> Path:
        return Path(self.out_dir) if self.out_dir else WEIGHTS_DIR


# -- the scores, shared by training and the detector -------------------------------------
def _softplus(x: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.logaddexp(0.0, x)


def fault_log_odds_of(shaper: DensityShaper, r: NDArray[np.float64]) -> NDArray[np.float64]:
    """``log T_q - log q(r)`` (eqs. 19-22): positive exactly outside the cut-offs."""
    u = shaper.w * r + shaper.b
    a = shaper.alpha
    return np.log(0.5 * a * (1.0 - 0.5 * a)) + _softplus(u) + _softplus(-u)


def class_log_posteriors(
    params: NDArray[np.float64], scale: float, r: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``log P(c | fault)`` ``(..., 12)`` for c = 1..12: the MLP's 4 outputs read as
    independent bit probabilities of the class codes, renormalised over the fault classes."""
    out = np.clip(classifier.forward_numpy(params, r / scale), EPS, 1.0 - EPS)
    codes = classifier.class_codes(np.array(FAULT_CLASSES))  # (12, 4)
    ll = np.log(out) @ codes.T + np.log1p(-out) @ (1.0 - codes).T
    top = ll.max(axis=-1, keepdims=True)
    return ll - top - np.log(np.exp(ll - top).sum(axis=-1, keepdims=True))


def log_scores(
    shaper: DensityShaper,
    classifier_params: NDArray[np.float64],
    classifier_scale: float,
    r: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Per-step class log-scores ``(..., 13)`` of residuals ``r`` for the decision layer:
    column 0 is 0, column c the fault log-odds plus ``log P(c | fault)``, so that
    :func:`baselines.common.decision.fault_log_odds` gives back the density's log-odds."""
    r = np.asarray(r, dtype=np.float64)
    odds = fault_log_odds_of(shaper, r)
    post = class_log_posteriors(classifier_params, classifier_scale, r)
    return np.concatenate([np.zeros((*r.shape, 1)), odds[..., None] + post], axis=-1)


# -- training -----------------------------------------------------------------------------
def _env() -> Any:
    import gymnasium as gym

    import fdi_gym  # noqa: F401  (registers the envs)

    return gym.make(ENV_ID).unwrapped


def dataset(args: Args) -> dict[str, Any]:
    """The ranked dataset's arrays (observations as float32, as a detector receives them)."""
    from fdi_gym.datasets import generate

    data = generate(
        "dc_motor_ranked",
        args.seed,
        episodes_per_scenario=args.episodes_per_class,
        n_steps=args.n_steps,
        progress=False,
    )
    return {
        "observations": data.arrays["observations"].astype(np.float32),
        "fault_class": data.arrays["fault_class"],
        "onset_step": data.arrays["onset_step"],
        "active": data.arrays["active_fault_class"],
        "info": {
            "dataset": data.metadata["name"],
            "version": data.metadata["version"],
            "command": data.metadata["generator"]["command"],
        },
    }


def chunked_residuals(
    net: rnet.WarmStepNet, obs: NDArray[Any], chunk: int = 256
) -> NDArray[np.float64]:
    return np.concatenate([net.residuals(obs[a : a + chunk]) for a in range(0, len(obs), chunk)])


def classifier_samples(
    res: NDArray[np.float64],
    fault_class: NDArray[np.int64],
    onset: NDArray[np.int64],
    windows: tuple[int, ...],
    shaper: DensityShaper,
    level: float,
    rng: np.random.Generator,
    per_class: int,
) -> tuple[list[NDArray[np.float64]], list[NDArray[np.int64]]]:
    """The isolation MLP's training residuals, per class 0..12: fault-free episodes any step
    from ``t_on`` on; a fault episode the steps within two of its class's detection windows
    after the onset whose fault log-odds exceed ``level`` (the residuals an alarm is raised
    on: ``level`` is the dataset's own fault-free 95 % episode peak). At most ``per_class``
    of each, drawn by ``rng``."""
    steps = np.arange(res.shape[1])
    xs, labels = [], []
    for c in range(N_CLASSES):
        pool = []
        for e in np.flatnonzero(fault_class == c):
            if c == 0:
                keep = steps >= STEADY_FROM
            else:
                keep = (
                    (steps >= onset[e])
                    & (steps < onset[e] + 2 * windows[c])
                    & (fault_log_odds_of(shaper, res[e]) > level)
                )
            pool.append(res[e, keep])
        values = np.concatenate(pool) if pool else np.zeros(0)
        if len(values) > per_class:
            values = values[np.sort(rng.choice(len(values), per_class, replace=False))]
        xs.append(values)
        labels.append(np.full(len(values), c))
    return xs, labels


def train(
    args: Args,
) -> tuple[dict[str, NDArray[np.float64]], dict[str, Any], dict[str, Any], dict[str, float]]:
    """All steps; returns (tensors, decision summary, training record, timings)."""
    import torch

    from baselines.common.decision import calibrate_threshold
    from baselines.common.determinism import deterministic_torch
    from baselines.common.lm import levenberg_marquardt, per_sample_residuals
    from baselines.common.ranked_training import decision_step
    from baselines.common.training_run import Laps
    from baselines.dynamic_nn.ars import adaptive_random_search
    from baselines.dynamic_nn.density import train_density
    from baselines.learned.train import dev_episodes

    generator = deterministic_torch(args.seed)
    rng = np.random.default_rng(args.seed)
    lap = Laps(digits=1)

    env = _env()
    first_onset = int(env.catalogue.onset_range[0])
    windows = tuple(env.class_window_steps)
    data = dataset(args)
    obs, fc, onset = data["observations"], data["fault_class"], data["onset_step"]
    free = np.flatnonzero(fc == 0)
    if len(free) < 2 or args.model_episodes >= len(free):
        raise ValueError(
            f"need more fault-free episodes ({len(free)}) than --model-episodes "
            f"({args.model_episodes})"
        )
    lap("data_s")

    # 2. the model, by ARS on the fault-free episodes' tachometer signal.
    model_obs = obs[free[: args.model_episodes]]
    u = rnet.scaled_inputs(model_obs)
    y = model_obs[..., rnet.TACHOMETER].astype(np.float64) / rnet.OUTPUT_SCALE_V

    def cost(p: NDArray[np.float64]) -> float:
        e = rnet.simulate(p, u) - y
        return float(np.mean(e * e))

    params0 = rnet.initial_params(rng)
    ars = adaptive_random_search(
        cost, params0, rng, n_cycles=args.ars_steps, sigma0=args.sigma0, admissible=rnet.admissible
    )
    net = rnet.WarmStepNet(ars.params)
    lap("ars_s")

    # 3. residuals and density shaping.
    res = chunked_residuals(net, obs)
    held_out = res[free[args.model_episodes :], STEADY_FROM:]
    shaper = train_density(
        res[free, STEADY_FROM:],
        rng,
        n_steps=args.density_steps,
        learning_rate=args.density_learning_rate,
        alpha=args.alpha,
    )
    lap("density_s")

    # 4. the isolation MLP.
    level = calibrate_threshold(fault_log_odds_of(shaper, res[free]), 1, args.budget, first_onset)
    xs, labels = classifier_samples(
        res, fc, onset, windows, shaper, level, rng, args.samples_per_class
    )
    x_all, y_all = np.concatenate(xs), np.concatenate(labels)
    input_scale = float(np.std(x_all))
    x = torch.tensor(x_all / input_scale)
    targets = torch.tensor(classifier.class_codes(y_all))
    theta0 = torch.rand(classifier.N_PARAMS, generator=generator, dtype=torch.float64) - 0.5
    lm_residual, lm_jacobian = per_sample_residuals(
        lambda theta, xi: classifier.forward_torch(theta, xi[None])[0], x, targets
    )
    lm = levenberg_marquardt(lm_residual, theta0, max_iter=args.lm_steps, jacobian_fn=lm_jacobian)
    cls_params = lm.params.numpy().copy()
    lap("classifier_lm_s")

    # 5. the decision layer: calibration episodes, then dev.
    def scores(observations: NDArray[Any]) -> NDArray[np.float64]:
        return log_scores(shaper, cls_params, input_scale, chunked_residuals(net, observations))

    summary = decision_step(
        env,
        ENV_ID,
        scores,
        args,
        dev_episodes,
        persistences=PERSISTENCES,
        margins=MARGINS,
        fixed_class_rule="raise",
    )
    lap("decision_s")

    tensors = {
        "model.params": ars.params,
        "model.input_scales": rnet.INPUT_SCALES,
        "density.w_b_alpha": np.array([shaper.w, shaper.b, shaper.alpha]),
        "classifier.params": cls_params,
        "classifier.input_scale": np.array([input_scale]),
    }
    decoded = classifier.nearest_code(
        classifier.forward_numpy(cls_params, x_all / input_scale), np.arange(N_CLASSES)
    )
    settings = {k: v for k, v in asdict(args).items() if k != "out_dir"}
    record = {
        "args": settings,
        "env_id": ENV_ID,
        "data": data["info"],
        "inputs": [name for name, *_ in rnet.INPUTS],
        "model": {
            "ars_cost_history": [float(c) for c in ars.cost_history],
            "n_cost_evaluations": ars.n_evaluations,
            "train_rmse_v": float(np.sqrt(ars.cost)) * rnet.OUTPUT_SCALE_V,
            "held_out_rmse_v": float(np.sqrt(np.mean(held_out**2))),
            "held_out_mean_residual_v": float(np.mean(held_out)),
        },
        "density": {
            "w_per_v": shaper.w,
            "b": shaper.b,
            "alpha": shaper.alpha,
            "cutoffs_v": list(shaper.cutoffs),
            "per_step_exceedance": float(np.mean(shaper.exceeds(res[free, STEADY_FROM:]))),
        },
        "classifier": {
            "samples_per_class": [len(v) for v in xs],
            "lm_iterations": lm.n_iter,
            "stop_reason": lm.stop_reason,
            "final_cost": lm.cost,
            "training_accuracy": float(np.mean(decoded == y_all)),
        },
    }
    return tensors, summary, record, lap.timings


def save(
    tensors: dict[str, NDArray[np.float64]],
    summary: dict[str, Any],
    record: dict[str, Any],
    out: Path,
) -> None:
    from safetensors.numpy import save_file

    out.mkdir(parents=True, exist_ok=True)
    path = out / WEIGHTS_FILE
    save_file(
        {k: np.ascontiguousarray(v, dtype=np.float64) for k, v in sorted(tensors.items())},
        str(path),
        metadata={"env_id": ENV_ID},
    )
    os.chmod(path, 0o644)  # the sandboxed evaluator reads it as another user
    (out / DECISION_FILE).write_text(json.dumps(summary, indent=1) + "\n")
    (out / TRAINING_FILE).write_text(json.dumps(record, indent=1) + "\n")


def command(args: Args) -> str:
    """The command line that reproduces ``args`` (recorded in ``training_run.json``)."""
    from baselines.common.training_run import changed_options

    parts = changed_options(args, skip=("out_dir", "dev", "n_steps"))
    return " ".join(
        [
            "python -m baselines.dynamic_nn.train --variation realistic",
            f"--seed {args.seed}",
            *[p for p in parts if not p.startswith("--seed")],
        ]
    )


def train_and_save(args: Args) -> dict[str, Any]:
    """:func:`train`, then the files into ``args.output_dir()``; returns the summary."""
    from baselines.common.training_run import write_training_run

    began = time.perf_counter()
    tensors, summary, record, timings = train(args)
    save(tensors, summary, record, args.output_dir())
    write_training_run(
        args.output_dir(), command(args), record["args"], time.perf_counter() - began, timings
    )
    return summary


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m baselines.dynamic_nn.ranked", description=__doc__.splitlines()[0]
    )
    for f in fields(Args):
        if f.name in ("dev", "n_steps"):
            continue
        parser.add_argument(
            f"--{f.name.replace('_', '-')}", type=type(f.default), default=f.default
        )
    import torch

    torch.set_num_threads(1)
    try:
        args = Args(**vars(parser.parse_args(argv)))
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    summary = train_and_save(args)
    print(json.dumps({k: v for k, v in summary.items() if k != "tried"}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
