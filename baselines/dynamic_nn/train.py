"""Train the patan2007 dynamic-network detector and write its weight files.

    python -m baselines.dynamic_nn.train --seed 0                          # weights/paper/
    python -m baselines.dynamic_nn.train --seed 0 --variation realistic    # weights/realistic/

``paper`` (this module) trains on ``DCMotor-Fault-Paper-v1`` and reproduces
``dynamic_nn.safetensors`` and ``training.json`` of ``baselines/dynamic_nn/weights/paper/`` bit
for bit (fixed data seeds from :mod:`baselines.dynamic_nn.data`, one numpy generator and one
single-threaded torch generator from ``--seed``): the reproduction report's weights.
``realistic`` hands over to :mod:`baselines.dynamic_nn.ranked` (its options, see ``--help``
there): the board row's weights and decision rule, the paper's method applied to the ranked
``DCMotor-Fault-v1`` as a user would (its own variation, the load and reference as inputs, the
warm start, the ranked dataset, the shared decision layer). ``training_run.json`` beside the
weights records the command and the wall time of each step (not bit for bit: timings vary).

Paper mode, steps (patan2007 §6):

Steps (patan2007 §6):

1. Model T = f(C_m) (eqs. 3-8), two data variants, each trained by ARS (eqs. 10-12, 100 steps,
   sigma_0 = 0.1) and, as the option, by gradient through time (Adam on the mean squared
   error, backpropagation through the 1000-step recursion), all four from the same start:

   * ``open_loop`` (the paper's): 1000 samples of the eq. (27) open-loop run;
   * ``open_closed`` (ours): the same 1000 samples plus the first 1000 samples (start-up and
     steady state) of a fault-free closed-loop run. The open-loop input spans +-8.4 V while the
     closed loop at 2000 rpm holds C_m in a narrow band (the report prints its measured mean
     and std), after a start-up the open-loop run does not contain:
     a model of the open-loop data alone has seen that regime only in passing, which the
     paper's Fig. 6 does not show for its rig.

   The detector uses the model with the lowest RMSE on a held-out fault-free closed-loop run
   (steps 200..4999): the detector works in closed loop.
2. Residuals ``r = T - T_model`` of 21 fault-free closed-loop runs (steps 200..4999) train the
   density-shaping unit on-line for 100 000 steps (eqs. 19-21); threshold at alpha = 0.05 (22).
3. The isolation MLP 1-15-7-4 on 100 residual samples per class (fault-free + f11..f24, 1100
   samples, one run per class), Levenberg-Marquardt for 500 steps (``baselines.common.lm``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from safetensors.numpy import save_file
from tqdm import tqdm

from baselines.common.determinism import deterministic_torch
from baselines.common.lm import levenberg_marquardt, per_sample_residuals
from baselines.common.training_run import Laps, changed_options, write_training_run
from baselines.dynamic_nn import classifier, data
from baselines.dynamic_nn import model as net
from baselines.dynamic_nn.ars import adaptive_random_search
from baselines.dynamic_nn.density import train_density

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
WEIGHTS_FILE = "dynamic_nn.safetensors"
TRAINING_FILE = "training.json"
N_TRAIN = 1000
#: Steps of a closed-loop run that count as steady operation (the env's t_on).
STEADY_FROM = 200


@dataclass
class Args:
    """Training settings (defaults = the committed weights)."""

    seed: int = 0
    variation: str = "paper"
    ars_steps: int = 100
    sigma0: float = 0.1
    bptt_epochs: int = 150
    bptt_learning_rate: float = 0.01
    density_steps: int = 100_000
    density_learning_rate: float = 0.01
    alpha: float = 0.05
    n_density_runs: int = len(data.DENSITY_SEEDS)
    samples_per_class: int = 100
    lm_steps: int = 500
    #: Default: ``weights/<variation>``.
    out_dir: str = ""

    def output_dir(self) -> Path:
        return Path(self.out_dir) if self.out_dir else WEIGHTS_DIR / self.variation


def rmse(a: np.ndarray, b: np.ndarray) -> float:
    """Root mean squared difference."""
    return float(np.sqrt(np.mean((np.asarray(a) - np.asarray(b)) ** 2)))


def model_output_v(params: np.ndarray, control_signal_v: np.ndarray) -> np.ndarray:
    """Model tachometer signal (V) ``(..., T)`` for C_m (V) ``(..., T)``, from rest."""
    u = net.scaled_input(control_signal_v)
    return net.simulate(params, u.reshape(-1, u.shape[-1])).reshape(u.shape) * net.OUTPUT_SCALE_V


def residuals_v(params: np.ndarray, observations: np.ndarray) -> np.ndarray:
    """Residuals ``T - T_model`` (V) ``(..., T)`` of episodes ``(..., T, 5)``."""
    return observations[..., data.TACHOMETER] - model_output_v(
        params, observations[..., data.CONTROL]
    )


def training_sets(open_loop: np.ndarray, closed_loop: np.ndarray) -> dict[str, tuple]:
    """Scaled ``(U, Y)`` ``(n_seq, 1000)`` of both data variants."""
    seqs = {
        "open_loop": [open_loop[:N_TRAIN]],
        "open_closed": [open_loop[:N_TRAIN], closed_loop[:N_TRAIN]],
    }
    out = {}
    for name, parts in seqs.items():
        u = np.stack([net.scaled_input(p[:, data.CONTROL]) for p in parts])
        y = np.stack([p[:, data.TACHOMETER] for p in parts]) / net.OUTPUT_SCALE_V
        out[name] = (u, y)
    return out


def train_bptt(
    params0: np.ndarray, u: np.ndarray, y: np.ndarray, epochs: int, lr: float, desc: str
) -> tuple[np.ndarray, list[float]]:
    """Adam on the MSE by backpropagation through time; the IIR poles are projected back into
    the admissible set after every step."""
    p = torch.tensor(params0, dtype=torch.float64, requires_grad=True)
    opt = torch.optim.Adam([p], lr=lr)
    ut, yt = torch.tensor(u), torch.tensor(y)
    history = []
    limit = net.POLE_LIMIT - 1e-3
    for _ in tqdm(range(epochs), desc=desc, leave=False):
        opt.zero_grad()
        loss = torch.mean((net.simulate_torch(p, ut) - yt) ** 2)
        loss.backward()
        opt.step()
        with torch.no_grad():
            p[net.A1_SLICE].clamp_(-limit, limit)
        history.append(float(loss.detach()))
    final = p.detach().numpy().copy()
    history.append(float(np.mean((net.simulate(final, u) - y) ** 2)))
    return final, history


def train(args: Args) -> tuple[dict[str, np.ndarray], dict, dict[str, float]]:
    """Run all training steps; returns (tensors, training record, wall times of the steps in
    seconds)."""
    variation = data.check_variation(args.variation)
    if variation != "paper":
        raise ValueError(
            "train() is paper mode; realistic mode is baselines.dynamic_nn.ranked "
            "(python -m baselines.dynamic_nn.train --variation realistic)"
        )
    generator = deterministic_torch(args.seed)
    rng = np.random.default_rng(args.seed)
    lap = Laps()

    open_loop = data.simulate(
        ["nominal"], [data.OPEN_LOOP_SEED], "open_loop", 2 * N_TRAIN, variation
    )[0]
    closed_train = data.simulate(
        ["nominal"],
        data.fault_free_seeds(variation, "train", 1),
        "closed_loop",
        2 * N_TRAIN,
        variation,
    )[0]
    check_seeds = data.fault_free_seeds(variation, "check", 1)
    closed_check = data.simulate(["nominal"], check_seeds, variation=variation)[0]
    lap("simulate_s")
    params0 = net.initial_params(rng)
    tensors: dict[str, np.ndarray] = {"model.initial": params0}
    settings = {k: v for k, v in asdict(args).items() if k != "out_dir"}  # same file anywhere
    record: dict = {
        "args": settings,
        "env_id": data.ENV_IDS[variation],
        "check_seed": check_seeds[0],
        "models": {},
    }
    for variant, (u, y) in training_sets(open_loop, closed_train).items():

        def cost(p: np.ndarray, u: np.ndarray = u, y: np.ndarray = y) -> float:
            e = net.simulate(p, u) - y
            return float(np.mean(e * e))

        bar = tqdm(total=args.ars_steps, desc=f"ARS {variant}", leave=False)
        ars = adaptive_random_search(
            cost,
            params0,
            rng,
            n_cycles=args.ars_steps,
            sigma0=args.sigma0,
            admissible=net.admissible,
            progress=lambda _c, _j: bar.update(),  # noqa: B023
        )
        bar.close()
        lap("ars_s")
        bptt, bptt_history = train_bptt(
            params0, u, y, args.bptt_epochs, args.bptt_learning_rate, f"BPTT {variant}"
        )
        lap("bptt_s")
        for optimiser, params, history in (
            ("ars", ars.params, ars.cost_history),
            ("bptt", bptt, bptt_history),
        ):
            name = f"{optimiser}_{variant}"
            tensors[f"model.{name}"] = params
            ol_pred = model_output_v(params, open_loop[:, data.CONTROL])
            cl_res = residuals_v(params, closed_check)[STEADY_FROM:]
            record["models"][name] = {
                "optimiser": optimiser,
                "data": variant,
                "train_rmse_v": float(np.sqrt(history[-1])) * net.OUTPUT_SCALE_V,
                "open_loop_test_rmse_v": rmse(
                    ol_pred[N_TRAIN:], open_loop[N_TRAIN:, data.TACHOMETER]
                ),
                "closed_loop_rmse_v": float(np.sqrt(np.mean(cl_res**2))),
                "closed_loop_mean_residual_v": float(np.mean(cl_res)),
                "cost_history": [float(c) for c in history],
                "n_cost_evaluations": ars.n_evaluations if optimiser == "ars" else None,
                "ars_selected_variance": ars.selected if optimiser == "ars" else None,
            }
    selected = min(record["models"], key=lambda n: record["models"][n]["closed_loop_rmse_v"])
    record["selected_model"] = selected
    params = tensors[f"model.{selected}"]
    tensors["detector.model"] = params

    density_seeds = data.fault_free_seeds(variation, "density", args.n_density_runs)
    density_runs = data.simulate(
        ["nominal"] * len(density_seeds), density_seeds, variation=variation
    )
    lap("simulate_s")
    fault_free = residuals_v(params, density_runs)[:, STEADY_FROM:]
    shaper = train_density(
        fault_free,
        rng,
        n_steps=args.density_steps,
        learning_rate=args.density_learning_rate,
        alpha=args.alpha,
    )
    scale = float(np.std(fault_free))
    tensors["density.w_b_alpha"] = np.array([shaper.w, shaper.b, shaper.alpha])
    tensors["residual.scale"] = np.array([scale])
    lap("density_s")
    record["density"] = {
        "n_runs": len(density_seeds),
        "seeds": [int(density_seeds[0]), int(density_seeds[-1])],
        "w_per_v": shaper.w,
        "b": shaper.b,
        "alpha": shaper.alpha,
        "threshold": shaper.threshold,
        "cutoffs_v": list(shaper.cutoffs),
        "residual_std_v": scale,
        "residual_mean_v": float(np.mean(fault_free)),
        "per_step_exceedance": float(np.mean(shaper.exceeds(fault_free))),
    }

    scenarios: list = ["nominal", *data.PAPER_SCENARIO_NAMES]
    record["classifier_scenarios"] = list(scenarios)
    runs = data.simulate(
        scenarios, [data.CLASSIFIER_SEED + i for i in range(len(scenarios))], variation=variation
    )
    lap("simulate_s")
    res = residuals_v(params, runs)
    xs, labels = [], []
    for c in range(len(scenarios)):
        start = STEADY_FROM if c == 0 else data.ONSET_STEP
        steps = rng.choice(np.arange(start, data.N_STEPS), args.samples_per_class, replace=False)
        xs.append(res[c, np.sort(steps)])
        labels.append(np.full(args.samples_per_class, c))
    input_scale = float(np.std(np.concatenate(xs)))
    tensors["classifier.input_scale"] = np.array([input_scale])
    x = torch.tensor(np.concatenate(xs) / input_scale)
    targets = torch.tensor(classifier.class_codes(np.concatenate(labels)))
    theta0 = torch.rand(classifier.N_PARAMS, generator=generator, dtype=torch.float64) - 0.5

    # Per-sample Jacobians: the same numbers as jacrev through the whole batch, ~90x faster.
    lm_residual, lm_jacobian = per_sample_residuals(
        lambda theta, xi: classifier.forward_torch(theta, xi[None])[0], x, targets
    )
    with tqdm(total=1, desc=f"LM classifier ({args.lm_steps} steps)", leave=False) as bar:
        lm = levenberg_marquardt(
            lm_residual, theta0, max_iter=args.lm_steps, jacobian_fn=lm_jacobian
        )
        bar.update()
    lap("classifier_lm_s")
    tensors["classifier.params"] = lm.params.numpy().copy()
    decoded = classifier.nearest_code(
        classifier.forward_numpy(lm.params.numpy(), x.numpy()), np.arange(len(scenarios))
    )
    record["classifier"] = {
        "n_samples": int(x.shape[0]),
        "lm_iterations": lm.n_iter,
        "stop_reason": lm.stop_reason,
        "final_cost": lm.cost,
        "training_accuracy": float(np.mean(decoded == np.concatenate(labels))),
        "cost_history": [float(c) for c in lm.cost_history],
    }
    timings = lap.timings
    timings["classifier_lm_seconds_per_iteration"] = timings["classifier_lm_s"] / max(lm.n_iter, 1)
    return tensors, record, timings


def save(tensors: dict[str, np.ndarray], record: dict, out_dir: str | Path) -> None:
    """Write ``dynamic_nn.safetensors`` and ``training.json`` into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    save_file(
        {k: np.ascontiguousarray(v, dtype=np.float64) for k, v in tensors.items()},
        str(out / WEIGHTS_FILE),
        metadata={"selected_model": record["selected_model"]},
    )
    (out / TRAINING_FILE).write_text(json.dumps(record, indent=1) + "\n")


def command(args: Args) -> str:
    """The command line that reproduces ``args`` (what ``training_run.json`` records)."""
    return " ".join(["python -m baselines.dynamic_nn.train", *changed_options(args, ("out_dir",))])


def train_and_save(args: Args) -> tuple[dict[str, np.ndarray], dict]:
    """:func:`train`, then the weight files and ``training_run.json`` into
    ``args.output_dir()``."""
    began = time.perf_counter()
    tensors, record, timings = train(args)
    save(tensors, record, args.output_dir())
    write_training_run(
        args.output_dir(), command(args), record["args"], time.perf_counter() - began, timings
    )
    return tensors, record


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else list(argv)
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--variation", default="paper")
    known, rest = pre.parse_known_args(argv)
    if data.check_variation(known.variation) == "realistic":
        from baselines.dynamic_nn import ranked

        raise SystemExit(ranked.main(rest))
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for name, value in asdict(Args()).items():
        parser.add_argument(f"--{name.replace('_', '-')}", type=type(value), default=value)
    args = Args(**vars(parser.parse_args(argv)))
    _, record = train_and_save(args)
    for name, m in record["models"].items():
        print(
            f"{name:18s} train {m['train_rmse_v']:.4f} V  open-loop test "
            f"{m['open_loop_test_rmse_v']:.4f} V  closed loop {m['closed_loop_rmse_v']:.4f} V"
        )
    print(
        f"selected {record['selected_model']}; density {record['density']}; classifier "
        f"accuracy {record['classifier']['training_accuracy']:.3f}"
    )


if __name__ == "__main__":
    main()
