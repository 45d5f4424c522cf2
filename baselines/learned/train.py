"""Train the learned reference of one ranked env, in one command:

    python -m baselines.learned.train --env TwoTanks-Fault-v1 [--seed 0] [--minutes 8]

1. **Data.** The env's ranked dataset (``fdi_gym.datasets`` recipe ``<plant>_ranked``: every
   class drawn like the official splits, on the dataset's own seeds), ``--episodes-per-class``
   episodes of each class, simulated in memory.
2. **Samples.** The features of :mod:`baselines.learned.features` at every
   ``--stride``-th step from the env's first possible onset on (no alarm is raised before
   it), up to two windows past a faulty episode's onset (later steps are not scored); the
   label is the true active class of the step.
3. **Net.** The MLP of :mod:`baselines.learned.model`, cross-entropy, AdamW, ``--epochs``
   passes (cosine learning rate), single-threaded and seeded; ``--minutes`` caps the
   optimisation's wall time (a run that hits it says so in its log and is not bit-for-bit).
4. **Decision.** :func:`baselines.common.decision.tune`: thresholds calibrated on
   ``--calibration-episodes`` fault-free calibration episodes
   (:mod:`fdi_gym.benchmark.calibration`) to at most ``--budget`` alarmed episodes, the
   persistence, margin and class rule then chosen for the isolation score on the dev split
   (never the test split).

Writes into ``--out`` (default: the committed folder ``baselines/learned/weights/<plant>``)
``mlp.safetensors``, ``decision.json`` (the rule, every candidate tried and the dev figures),
``training_log.json`` (per-epoch loss; a pure function of the code and the seed) and
``training_run.json`` (the command and the wall times; differs run to run).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.common.ranked_training import check_settings, decision_step, labelled_steps
from baselines.common.training_run import Laps, command_without_out, write_training_run
from baselines.learned.detector import (
    DECISION_FILE,
    WEIGHTS_FILE,
    check_privileged_front_end,
    weights_dir,
)
from baselines.learned.features import FRONT_ENDS, make_extractor, plant_of
from baselines.learned.model import (
    HIDDEN,
    build_mlp,
    forward_numpy,
    net_tensors,
    save_weights,
    standardise,
)
from baselines.learned.privileged import use_true_parameters
from fdi_gym.benchmark.privileged import seeded_parameters

#: The decision layer's tuning grid on dev (steps; log-odds above the calibrated threshold).
PERSISTENCES = (1, 3, 10, 30)
MARGINS = (0.0, 1.0, 2.0)
#: Episodes simulated and featurised at once (memory: 64 x 5000 x 144 float32 = 184 MB).
CHUNK = 64


@dataclass(frozen=True)
class TrainConfig:
    """One training run's settings (the command line's options)."""

    env_id: str
    seed: int = 0
    episodes_per_class: int = 128
    epochs: int = 10
    stride: int = 6
    batch_size: int = 1024
    learning_rate: float = 2e-3
    weight_decay: float = 1e-3
    label_smoothing: float = 0.02
    calibration_episodes: int = 200
    budget: float = 0.05
    dev: bool = True
    n_steps: int | None = None
    minutes: float = 25.0
    front_end: str = "residual"
    margins: tuple[float, ...] = MARGINS
    #: Train the privileged twin (:mod:`baselines.learned.privileged`): the bank of every
    #: training, calibration and dev episode runs on its true parameters.
    privileged: bool = False

    def __post_init__(self) -> None:
        plant_of(self.env_id)
        if self.front_end not in FRONT_ENDS:
            raise ValueError(f"front_end must be one of {FRONT_ENDS}, got {self.front_end!r}")
        if self.privileged:
            check_privileged_front_end(self.front_end)
        if not self.margins or any(not m >= 0 for m in self.margins):
            raise ValueError(f"margins must be one or more numbers >= 0, got {self.margins!r}")
        counts = ("seed", "episodes_per_class", "epochs", "stride", "batch_size")
        check_settings(self, (*counts, "calibration_episodes"))


def _env(env_id: str) -> Any:
    import gymnasium as gym

    import fdi_gym  # noqa: F401  (registers the envs)

    return gym.make(env_id).unwrapped


def training_samples(
    config: TrainConfig,
) -> tuple[NDArray[np.float32], NDArray[np.int64], dict[str, Any]]:
    """``(features (n, F), labels (n,), info)`` of the ranked dataset (see the module
    docstring, steps 1-2)."""
    from fdi_gym.datasets import generate

    env = _env(config.env_id)
    first_onset = int(env.catalogue.onset_range[0])
    windows = np.asarray(env.class_window_steps)
    data = generate(
        f"{plant_of(config.env_id)}_ranked",
        config.seed,
        episodes_per_scenario=config.episodes_per_class,
        n_steps=config.n_steps,
        progress=False,
    )
    # The episodes' seeds: the only source of their true parameters (privileged training).
    seeds = data.arrays["episode_seed"] if config.privileged else None
    obs = data.arrays["observations"].astype(np.float32)  # as a detector receives them
    active = data.arrays["active_fault_class"]
    fault_class, onset = data.arrays["fault_class"], data.arrays["onset_step"]
    extractor = make_extractor(config.env_id, first_onset, config.front_end)
    xs, ys = [], []
    for start in range(0, len(obs), CHUNK):
        rows = slice(start, start + CHUNK)
        if seeds is not None:  # the dataset's plant is the env's (a *_ranked recipe)
            use_true_parameters(extractor, seeded_parameters(env.plant, seeds[rows]))
        feats = extractor.episodes(obs[rows])
        for i, e in enumerate(range(start, min(start + CHUNK, len(obs)))):
            c = fault_class[e]
            keep = labelled_steps(obs.shape[1], c, onset[e], windows[c], first_onset, config.stride)
            xs.append(feats[i, keep])
            ys.append(active[e, keep])
    info = {
        "dataset": data.metadata["name"],
        "dataset_version": data.metadata["version"],
        "dataset_command": data.metadata["generator"]["command"],
        "episodes": len(obs),
        "steps": int(obs.shape[1]),
    }
    return np.concatenate(xs), np.concatenate(ys).astype(np.int64), info


def fit(
    config: TrainConfig, x: NDArray[np.float32], y: NDArray[np.int64], n_classes: int
) -> tuple[dict[str, NDArray[np.float32]], list[dict[str, float]], bool]:
    """``(tensors, per-epoch log, hit the time cap)``: the MLP trained on standardised ``x``."""
    import torch

    from baselines.common.determinism import deterministic_torch

    generator = deterministic_torch(config.seed)
    mean = x.mean(axis=0, dtype=np.float64).astype(np.float32)
    std = np.maximum(x.std(axis=0, dtype=np.float64), 1e-6).astype(np.float32)
    z = torch.from_numpy(standardise(x, mean, std))
    labels = torch.from_numpy(y)
    net = build_mlp(z.shape[1], n_classes, HIDDEN, generator)
    optimiser = torch.optim.AdamW(
        net.parameters(), lr=config.learning_rate, weight_decay=config.weight_decay
    )
    batches = -(-len(z) // config.batch_size)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimiser, config.epochs * batches)
    loss_fn = torch.nn.CrossEntropyLoss(label_smoothing=config.label_smoothing)
    log: list[dict[str, float]] = []
    started = time.monotonic()
    capped = False
    for epoch in range(config.epochs):
        order = torch.randperm(len(z), generator=generator)
        total, correct = 0.0, 0
        for b in range(batches):
            index = order[b * config.batch_size : (b + 1) * config.batch_size]
            logits = net(z[index])
            loss = loss_fn(logits, labels[index])
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            schedule.step()
            total += loss.item() * len(index)
            correct += int((logits.argmax(1) == labels[index]).sum())
        log.append(
            {
                "epoch": epoch + 1,
                "loss": round(total / len(z), 6),
                "accuracy": round(correct / len(z), 6),
            }
        )
        print(
            f"epoch {epoch + 1}/{config.epochs}: loss {total / len(z):.4f}, "
            f"accuracy {correct / len(z):.4f}",
            file=sys.stderr,
            flush=True,
        )
        if time.monotonic() - started > 60.0 * config.minutes:
            capped = epoch + 1 < config.epochs
            break
    tensors = net_tensors(net)
    tensors["mean"], tensors["std"] = mean, std
    return tensors, log, capped


def episode_logits(
    env_id: str,
    tensors: dict[str, NDArray[np.float32]],
    observations: NDArray[Any],
    front_end: str = "residual",
    seeds: Any = None,
) -> NDArray[np.float32]:
    """Logits ``(n, steps, n_classes)`` of whole episodes, as the detector computes them
    (with ``seeds``, one per episode: the privileged twin's, its bank on the episodes' true
    parameters)."""
    env = _env(env_id)
    extractor = make_extractor(env_id, int(env.catalogue.onset_range[0]), front_end)
    out = []
    for start in range(0, len(observations), CHUNK):
        if seeds is not None:
            batch = seeds[start : start + CHUNK]
            use_true_parameters(extractor, seeded_parameters(env.plant, batch))
        feats = extractor.episodes(np.asarray(observations[start : start + CHUNK], np.float32))
        out.append(forward_numpy(tensors, standardise(feats, tensors["mean"], tensors["std"])))
    return np.concatenate(out)


def dev_episodes(
    env_id: str,
) -> tuple[NDArray[np.float32], NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """``(observations, fault_class, onset_step, seeds)`` of the dev split, float32 as the
    evaluator gives them (rows are independent, so the batch order does not matter)."""
    from fdi_gym.benchmark.splits import plan_split
    from fdi_gym.datasets.shards import simulate_shard

    env = _env(env_id)
    plan = plan_split(env_id, env.catalogue, "dev")
    scenarios = [e.scenario for e in plan.episodes]
    obs = np.concatenate(
        [
            simulate_shard(
                plant_of(env_id),
                "realistic",
                scenarios[a : a + CHUNK],
                plan.seeds[a : a + CHUNK],
                env.episode_steps,
                {},
            ).astype(np.float32)
            for a in range(0, len(scenarios), CHUNK)
        ]
    )
    fault_class = np.array([s.fault_class for s in scenarios], dtype=np.int64)
    onset = np.array([s.truth_onset_step for s in scenarios], dtype=np.int64)
    return obs, fault_class, onset, np.asarray(plan.seeds, dtype=np.int64)


def train(
    config: TrainConfig, out_dir: str | Path | None = None, command: str | None = None
) -> dict[str, Any]:
    """Run the whole training (module docstring) and write its files into ``out_dir``;
    returns the summary written to ``decision.json``."""
    out = (
        weights_dir(config.env_id, config.front_end, config.privileged)
        if out_dir is None
        else Path(out_dir)
    )
    out.mkdir(parents=True, exist_ok=True)
    env = _env(config.env_id)
    n_classes = len(env.catalogue.class_names)
    laps = Laps(digits=1)
    x, y, data_info = training_samples(config)
    laps("data_s")
    tensors, log, capped = fit(config, x, y, n_classes)
    laps("fit_s")
    summary = decision_step(
        env,
        config.env_id,
        lambda observations, seeds=None: episode_logits(
            config.env_id, tensors, observations, config.front_end, seeds
        ),
        config,
        dev_episodes,
        persistences=PERSISTENCES,
        margins=config.margins,
        fixed_class_rule="cumulative",
        seeded=config.privileged,
    )
    laps("decision_s")
    wall = laps.total()
    metadata = {
        "env_id": config.env_id,
        "classes": list(env.catalogue.class_names),
        "seed": config.seed,
    }
    if config.front_end != "residual":  # the residual row's committed bytes stay as they are
        metadata["front_end"] = config.front_end
    if config.privileged:
        metadata["privileged"] = True
    save_weights(out / WEIGHTS_FILE, tensors, metadata)
    (out / DECISION_FILE).write_text(json.dumps(summary, indent=1) + "\n")
    args = {k: v for k, v in vars(config).items()}
    # Options at their defaults are left out, as before they existed.
    if config.front_end == "residual":
        del args["front_end"]
    if not config.privileged:
        del args["privileged"]
    if config.margins == MARGINS:
        del args["margins"]
    else:
        args["margins"] = list(config.margins)
    (out / "training_log.json").write_text(
        json.dumps(
            {
                "config": args,
                "data": data_info,
                "samples": len(y),
                "class_counts": np.bincount(y, minlength=n_classes).tolist(),
                "epochs": log,
                "time_capped": capped,
            },
            indent=1,
        )
        + "\n"
    )
    command = command or canonical_command(sys.argv[1:])
    laps.timings["total_s"] = round(wall, 1)
    write_training_run(out, command, args, wall, laps.timings)
    return summary


def canonical_command(argv: list[str]) -> str:
    """The training command of ``argv`` without ``--out`` (which only picks the folder the
    files are written to, not what they hold)."""
    return command_without_out("python -m baselines.learned.train", argv)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m baselines.learned.train", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("--env", required=True, help="a ranked env id")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--minutes",
        type=float,
        default=25.0,
        help="cap on the optimisation's wall time (default 25)",
    )
    parser.add_argument("--episodes-per-class", type=int, default=TrainConfig.episodes_per_class)
    parser.add_argument("--epochs", type=int, default=TrainConfig.epochs)
    parser.add_argument(
        "--stride",
        type=int,
        default=TrainConfig.stride,
        help="train on every stride-th step of an episode",
    )
    parser.add_argument(
        "--calibration-episodes", type=int, default=TrainConfig.calibration_episodes
    )
    parser.add_argument(
        "--budget",
        type=float,
        default=TrainConfig.budget,
        help="share of fault-free calibration episodes allowed an alarm",
    )
    parser.add_argument(
        "--front-end",
        choices=FRONT_ENDS,
        default=TrainConfig.front_end,
        help="the features: the nominal-model residuals (row mlp-residual), or those and "
        "the ekf-glr bank's statistics (row mlp-ekf-glr)",
    )
    parser.add_argument(
        "--margins",
        type=float,
        nargs="+",
        default=list(MARGINS),
        help="the decision layer's margins above the calibrated threshold tried on dev "
        f"(log-odds; default {' '.join(str(m) for m in MARGINS)})",
    )
    parser.add_argument(
        "--privileged",
        action="store_true",
        help="train the privileged twin mlp-ekf-glr-privileged (the ceiling's learned row): "
        "the bank of every episode runs on its true parameters (needs --front-end "
        "residual+ekf-glr)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default: the committed weights of the env)",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    import torch

    torch.set_num_threads(1)
    try:
        config = TrainConfig(
            args.env,
            args.seed,
            args.episodes_per_class,
            args.epochs,
            args.stride,
            calibration_episodes=args.calibration_episodes,
            budget=args.budget,
            minutes=args.minutes,
            front_end=args.front_end,
            margins=tuple(args.margins),
            privileged=args.privileged,
        )
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    summary = train(config, args.out)
    print(json.dumps({k: v for k, v in summary.items() if k != "tried"}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
