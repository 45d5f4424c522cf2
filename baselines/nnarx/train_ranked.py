"""Retrain the board row ``nnarx-messai2005`` (``baselines/nnarx/weights/ranked/``) in one
command:

    python -m baselines.nnarx.train_ranked --seed 0

(the defaults are the committed weights' settings; the exact command, seed and wall times of
the committed run are in ``weights/ranked/training_run.json``). Steps (the method:
:mod:`baselines.nnarx.ranked`):

1. **NNARX nets** (messai2005 §IV.B, the paper's 21-8-1 structure per tank, own level lags):
   identified by Levenberg-Marquardt from ``--nnarx-inits`` random starts (at most
   ``--nnarx-max-iter`` iterations each; the paper: 20 starts, 5000 iterations; fewer here to
   fit the 30-minute training budget on 2 shared cores, the validation RMS of every start is
   in ``training_log.json``) on the fault-free episodes of the ranked env's training set
   (:func:`baselines.nnarx.data.training_runs` ``"realistic"``: recipe ``two_tanks_ranked``,
   its own dataset seed). No OBS pass (it only reports which lags survive; the detector uses
   the unpruned nets).
2. **Classifier of the residuals**: the ``two_tanks_ranked`` dataset (dataset seed
   :data:`CLASSIFIER_DATASET_SEED`, another than the nets', ``--episodes-per-class`` episodes
   of every class), the features of :class:`baselines.nnarx.ranked.ResidualFeatures` at every
   ``--stride``-th step from the env's first possible onset up to two class windows past a
   faulty episode's onset, labelled with the true active class; the MLP and its optimisation
   of :mod:`baselines.learned` (:func:`baselines.learned.train.fit`: cross-entropy, AdamW,
   cosine schedule, one thread, seeded).
3. **Decision rule**: :func:`baselines.common.decision.tune`: per persistence the threshold on
   the fault log-odds calibrated on ``--calibration-episodes`` fault-free calibration episodes
   (:mod:`fdi_gym.benchmark.calibration`) to at most ``--budget`` alarmed episodes, then the
   persistence, margin and class rule chosen for the isolation score on the dev split (never
   the test split).

``nnarx.safetensors``, ``classifier.safetensors``, ``decision.json`` and ``training_log.json``
are a pure function of the code and ``--seed`` (``tests/test_nnarx_ranked.py`` retrains a
reduced configuration twice and compares the bytes); ``training_run.json`` records the
command and the wall times (they differ from run to run). Only the initial weights and the
batch order depend on ``--seed``; the data seeds are fixed. Checked by hand once: the command
above, run again into a scratch folder (``--out``), wrote those four files byte-identical to
the committed ones (its own ``training_run.json`` recorded another wall time).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.common.ranked_training import check_settings, decision_step, labelled_steps
from baselines.common.training_run import Laps, command_without_out, write_training_run
from baselines.nnarx.ranked import (
    CLASSIFIER_FILE,
    DECISION_FILE,
    ENV_ID,
    NNARX_FILE,
    RANKED_DIR,
    RankedNNARXDetector,
    ResidualFeatures,
)

#: The ``two_tanks_ranked`` dataset seed of the classifier's training episodes (the nets'
#: are :data:`baselines.nnarx.data.REALISTIC_DATASET_SEED`).
CLASSIFIER_DATASET_SEED = 0
#: Episodes featurised at once.
CHUNK = 64


@dataclass(frozen=True)
class RankedConfig:
    """One training run's settings (the command line's options; defaults = the committed)."""

    seed: int = 0
    nnarx_inits: int = 5
    nnarx_max_iter: int = 100
    nnarx_samples: int = 5000
    episodes_per_class: int = 64
    epochs: int = 10
    stride: int = 6
    batch_size: int = 1024
    learning_rate: float = 2e-3
    weight_decay: float = 1e-3
    label_smoothing: float = 0.02
    calibration_episodes: int = 200
    budget: float = 0.05
    dev: bool = True
    #: Episode length of the classifier's and the calibration episodes (None: the env's).
    n_steps: int | None = None
    #: Cap on the classifier's optimisation (minutes; a capped run says so in its log).
    minutes: float = 20.0

    def __post_init__(self) -> None:
        nets = ("nnarx_inits", "nnarx_max_iter", "nnarx_samples")
        classifier = ("episodes_per_class", "epochs", "stride", "batch_size")
        check_settings(self, ("seed", *nets, *classifier, "calibration_episodes"))


def _env() -> Any:
    import gymnasium as gym

    import fdi_gym  # noqa: F401  (registers the envs)

    return gym.make(ENV_ID).unwrapped


def train_nnarx(config: RankedConfig, out: Path) -> dict[str, Any]:
    """Step 1: the two 21-8-1 nets (own level lags) on the ranked env's fault-free training
    episodes, written to ``out / NNARX_FILE`` in :mod:`baselines.nnarx.train`'s format (so
    :class:`~baselines.nnarx.detector.NNARXDetector` loads it). Returns their log."""
    import torch

    from baselines.common import deterministic_torch
    from baselines.nnarx.data import seen_modes, training_runs
    from baselines.nnarx.train import (
        Args,
        fit_reading,
        known_mode_steps,
        reading_metadata,
        save_tensors,
        strip_history,
    )

    args = Args(
        seed=config.seed,
        variation="realistic",
        obs=False,
        n_inits=config.nnarx_inits,
        max_iter=config.nnarx_max_iter,
        n_samples=config.nnarx_samples,
        progress=False,
    )
    generator = deterministic_torch(config.seed)
    runs = training_runs("realistic", config.nnarx_samples)
    modes = seen_modes(np.concatenate(runs.identification))
    known = [known_mode_steps(run, modes) for run in runs.threshold]
    tensors, log = fit_reading("own", runs, known, args, generator)
    lm = log.pop("lm")
    tensors["modes.seen"] = torch.tensor(modes.astype(np.uint8))
    save_tensors(tensors, out / NNARX_FILE, reading_metadata(args, "own", log["n_in"]))
    # safetensors creates the file 0600; the sandboxed evaluator reads it as another user.
    os.chmod(out / NNARX_FILE, 0o644)
    for tank in log["tanks"].values():
        tank["starts"] = strip_history(tank["starts"])
    log["data"] = runs.description
    log["modes_seen"] = np.flatnonzero(modes).tolist()
    log["lm_iterations"] = lm["iterations"]
    return {"log": log, "lm_wall_s": lm["seconds"], "lm_iterations": lm["iterations"]}


def training_samples(
    config: RankedConfig, nnarx: Any
) -> tuple[NDArray[np.float32], NDArray[np.int64], dict[str, Any]]:
    """Step 2's ``(features (n, F), labels (n,), info)``."""
    from fdi_gym.datasets import generate

    env = _env()
    first_onset = int(env.catalogue.onset_range[0])
    windows = np.asarray(env.class_window_steps)
    data = generate(
        "two_tanks_ranked",
        CLASSIFIER_DATASET_SEED,
        episodes_per_scenario=config.episodes_per_class,
        n_steps=config.n_steps,
        progress=False,
    )
    obs = data.arrays["observations"].astype(np.float32).astype(np.float64)  # as detected
    active = data.arrays["active_fault_class"]
    fault_class, onset = data.arrays["fault_class"], data.arrays["onset_step"]
    xs, ys = [], []
    for start in range(0, len(obs), CHUNK):
        part = obs[start : start + CHUNK]
        feats = episode_features(nnarx, part, first_onset)
        for i, e in enumerate(range(start, start + len(part))):
            c = fault_class[e]
            keep = labelled_steps(obs.shape[1], c, onset[e], windows[c], first_onset, config.stride)
            xs.append(feats[i, keep])
            ys.append(active[e, keep])
    info = {
        "dataset": data.metadata["name"],
        "dataset_version": data.metadata["version"],
        "dataset_seed": CLASSIFIER_DATASET_SEED,
        "dataset_command": data.metadata["generator"]["command"],
        "episodes": len(obs),
        "steps": int(obs.shape[1]),
    }
    return np.concatenate(xs), np.concatenate(ys).astype(np.int64), info


def episode_features(
    nnarx: Any, observations: NDArray[np.float64], first_onset: int
) -> NDArray[np.float32]:
    """The residual features ``(n, steps, F)`` of whole episodes, stepped exactly as the
    detector steps them."""
    n, steps, _ = observations.shape
    nnarx.start_batch(n)
    features = ResidualFeatures(first_onset)
    features.reset(np.arange(n), n)
    out = np.empty((n, steps, features.n_features), dtype=np.float32)
    for k in range(steps):
        commands = nnarx.lags[:, -1, 2:]
        out[:, k] = features.step(nnarx.step_residuals(observations[:, k]), commands)
    return out


def train(
    config: RankedConfig, out_dir: str | Path | None = None, command: str | None = None
) -> dict[str, Any]:
    """Run steps 1-3 and write the files into ``out_dir`` (default: the committed
    ``weights/ranked/``); returns the summary written to ``decision.json``."""
    from baselines.common.decision import DecisionRule
    from baselines.learned.model import save_weights
    from baselines.learned.train import MARGINS, PERSISTENCES, dev_episodes, fit
    from baselines.nnarx.detector import NNARXDetector

    out = RANKED_DIR if out_dir is None else Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    env = _env()
    n_classes = len(env.catalogue.class_names)
    first_onset = int(env.catalogue.onset_range[0])
    laps = Laps(digits=1)
    nnarx_result = train_nnarx(config, out)
    nnarx = NNARXDetector(out / NNARX_FILE)
    laps("nnarx_s")
    laps.timings["nnarx_lm"] = {
        "iterations": nnarx_result["lm_iterations"],
        "wall_s": round(nnarx_result["lm_wall_s"], 1),
    }
    x, y, data_info = training_samples(config, nnarx)
    laps("classifier_data_s")
    tensors, epochs, capped = fit(config, x, y, n_classes)
    laps("classifier_fit_s")
    detector = RankedNNARXDetector(nnarx, tensors, DecisionRule(0.0), n_classes, first_onset)
    summary = decision_step(
        env,
        ENV_ID,
        detector.episode_logits,
        config,
        dev_episodes,
        persistences=PERSISTENCES,
        margins=MARGINS,
        fixed_class_rule="cumulative",
    )
    laps("decision_s")
    save_weights(
        out / CLASSIFIER_FILE,
        tensors,
        {
            "env_id": ENV_ID,
            "classes": list(env.catalogue.class_names),
            "seed": config.seed,
            "features": ResidualFeatures(first_onset).feature_names,
        },
    )
    (out / DECISION_FILE).write_text(json.dumps(summary, indent=1) + "\n")
    args = asdict(config)
    (out / "training_log.json").write_text(
        json.dumps(
            {
                "config": args,
                "nnarx": nnarx_result["log"],
                "classifier_data": data_info,
                "samples": len(y),
                "class_counts": np.bincount(y, minlength=n_classes).tolist(),
                "epochs": epochs,
                "time_capped": capped,
            },
            indent=1,
        )
        + "\n"
    )
    wall = laps.total()
    laps.timings["total_s"] = round(wall, 1)
    write_training_run(out, command or canonical_command(sys.argv[1:]), args, wall, laps.timings)
    return summary


def canonical_command(argv: list[str]) -> str:
    """The training command of ``argv`` without ``--out`` (it only picks the folder)."""
    return command_without_out("python -m baselines.nnarx.train_ranked", argv)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m baselines.nnarx.train_ranked", description=__doc__.split("\n\n")[0]
    )
    defaults = RankedConfig()
    for name in (
        "seed",
        "nnarx_inits",
        "nnarx_max_iter",
        "episodes_per_class",
        "epochs",
        "stride",
        "calibration_episodes",
    ):
        parser.add_argument(
            f"--{name.replace('_', '-')}", type=int, default=getattr(defaults, name)
        )
    parser.add_argument(
        "--budget",
        type=float,
        default=defaults.budget,
        help="share of fault-free calibration episodes allowed an alarm",
    )
    parser.add_argument(
        "--minutes",
        type=float,
        default=defaults.minutes,
        help="cap on the classifier's optimisation wall time",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default: the committed weights/ranked/)",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    options = {k: v for k, v in vars(args).items() if k != "out"}
    try:
        config = RankedConfig(**options)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    command = canonical_command(sys.argv[1:] if argv is None else argv)
    summary = train(config, args.out, command)
    print(json.dumps({k: v for k, v in summary.items() if k != "tried"}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
