"""Train a PPO or DQN fault detector on an fdi-gym env (CleanRL-style: one readable script).

    python -m baselines.sb3.train --algo dqn --env-id TwoTanks-Fault-v1 --total-timesteps 2000000

The policy is a feed-forward ``MlpPolicy`` on a window of the last ``history`` samples, through
a fixed linear feature map (standardised samples and step-to-step differences,
:mod:`baselines.sb3.features`) that is folded into the first layer when saving, so the ``.zip``
is a plain SB3 model on the raw window (what the leaderboard's safe loader rebuilds). The zip
says which window in its ``fdi_gym.json`` member (:func:`fdi_gym.detectors.sb3_safe.
add_observation_metadata`), so it is a submission as it is: ``python -m leaderboard evaluate
runs/sb3/models/<name>.zip --env <env>`` keeps the window itself from the one sample per step
it is sent.

The env reward is the ranking score's terms step by step (``fdi_gym.metrics.score.RewardSchedule``:
a credit for the right class inside the class's detection window after the onset, a charge for
every alarm step before the onset and in fault-free episodes and one more for every raised
alarm, capped per episode, 0 elsewhere). No decision changes the plant or ends the episode: the
observations that follow do not depend on the action. Under scoring version 2 each step's
reward depended on that step's decision and the hidden truth only, so for *every* gamma
``Q(s, a) = r(s, a) + gamma * E[V(s') | s]`` had a second term that is the same for every
action, and ``gamma = 0`` (the default) was exact: a contextual bandit. Scoring version 3
charges a *raised* alarm, which depends on the previous decision too, and caps an episode's
charge: a policy that does not see its own last decision can only average over it, and
``gamma = 0`` then ignores what raising an alarm costs later (holding it is free). The
committed models were trained under version 2's reward; retraining them under version 3 (with
the last decision in the observation, or a gamma above 0) is future work (the learned
references issue). Exploration costs nothing here: the states visited do not depend on the
behaviour policy, so DQN's epsilon only sets how the replay data spread over the actions.

Selection: every ``eval_every`` env steps the policy is scored on the dev split (the ranking
score, :mod:`baselines.sb3.evaluation`); the saved model is the evaluation with the best dev
ranking score (never the test split), and the saved (folded) zip is scored once more on dev
through the leaderboard's loader (``committed_dev`` in the log: what ``python -m leaderboard
evaluate ... --split dev`` reports for it).

Outputs (``--out-dir``, default ``runs/sb3`` under the working directory; the committed models
were written with ``--out-dir baselines/sb3``): ``models/<name>.zip`` (folded, with its window),
``logs/<name>.json`` (args, command, seed, wall time, the feature statistics, every dev
evaluation, the selected one), ``results/<name>_learning_curve.png``; ``<name>`` is
``--run-name`` or ``<algo>_<env>``.
"""

from __future__ import annotations

import argparse
import ast
import copy
import dataclasses
import importlib.util
import inspect
import itertools
import json
import shlex
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import DQN, PPO
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.vec_env import VecMonitor

import fdi_gym
from baselines.sb3.evaluation import detector_policy, evaluate_split
from baselines.sb3.features import ScaledWindowVecEnv, WindowScaling, fit_scaling, fold_scaling
from baselines.sb3.vec_env import FaultDetectionSB3VecEnv
from fdi_gym.detectors.sb3_safe import add_observation_metadata, load_sb3_detector
from fdi_gym.metrics.score import SCORING_VERSION

ALGOS = ("ppo", "dqn")
#: Types of the ``Args`` fields whose default is None.
OPTIONAL_TYPES = {
    "eval_episodes": int,
    "tensorboard_log": str,
    "run_name": str,
    "learning_rate_final": float,
}
#: Relative to the working directory, never inside the package (an installed package's
#: directory may be read-only, and a checkout's would fill with untracked runs).
DEFAULT_OUT = Path("runs") / "sb3"


@dataclass
class Args:
    """Training settings (every field is a command-line option: ``--field-name``)."""

    algo: str = "ppo"
    """ppo or dqn"""
    env_id: str = "TwoTanks-Fault-v1"
    """an fdi_gym env id"""
    seed: int = 0
    """seeds the envs (sub-env i: seed + i), the feature statistics and torch"""
    total_timesteps: int = 2_000_000
    """env steps over all sub-envs"""
    history: int = 32
    """samples in the policy's window"""
    num_envs: int = 64
    """sub-envs of the native vector env"""
    gamma: float = 0.0
    """discount; 0 = contextual bandit (actions do not affect the plant, see the docstring)"""
    learning_rate: float = 3e-4
    """the optimiser's learning rate (the start, with learning_rate_final)"""
    learning_rate_final: float | None = None
    """if set, the learning rate falls linearly from learning_rate to this over the run"""
    net_arch: list[int] = field(default_factory=lambda: [256, 256])
    """hidden layer widths (ReLU)"""
    # PPO
    n_steps: int = 64
    """PPO: steps per sub-env per rollout"""
    batch_size: int = 1024
    """PPO minibatch / DQN batch"""
    n_epochs: int = 4
    """PPO: passes over each rollout"""
    ent_coef: float = 0.01
    """PPO: entropy bonus coefficient"""
    # DQN
    buffer_size: int = 500_000
    """DQN: replay buffer size, transitions"""
    learning_starts: int = 20_000
    """DQN: env steps of random actions before the first update"""
    train_freq: int = 1
    """DQN: vector steps between updates"""
    gradient_steps: int = 2
    """DQN: gradient steps per update"""
    exploration_fraction: float = 0.1
    """DQN: share of the run over which epsilon falls from 1 to exploration_final_eps"""
    exploration_final_eps: float = 0.02
    """DQN: epsilon after the decay"""
    target_update_interval: int = 10_000
    """DQN: env steps between target network updates"""
    # evaluation and logging
    eval_every: int = 500_000
    """env steps between dev-split evaluations (0 = only at the end)"""
    eval_episodes: int | None = None
    """dev episodes per evaluation (None = the whole official dev split)"""
    tensorboard_log: str | None = None
    """a directory for TensorBoard logs (needs the tensorboard package)"""
    progress_bar: bool = True
    """a tqdm progress bar over env steps (--no-progress-bar: none)"""
    run_name: str | None = None
    """name of the model/log/curve files (None = <algo>_<env>)"""
    out_dir: str = str(DEFAULT_OUT)
    """where models/, logs/ and results/ go (relative: to the working directory)"""
    torch_threads: int = 1
    """torch CPU threads"""


def field_help() -> dict[str, str]:
    """Each ``Args`` field's docstring (the string under it in the class body): its --help."""
    body = ast.parse(inspect.getsource(Args)).body[0].body  # type: ignore[attr-defined]
    helps = {}
    for node, following in itertools.pairwise(body):
        if (
            isinstance(node, ast.AnnAssign)
            and isinstance(node.target, ast.Name)
            and isinstance(following, ast.Expr)
            and isinstance(following.value, ast.Constant)
            and isinstance(following.value.value, str)
        ):
            helps[node.target.id] = " ".join(following.value.value.split())
    return helps


def build_parser() -> argparse.ArgumentParser:
    """The command line: one ``--field-name`` option per ``Args`` field, its docstring the
    help (with the default)."""
    parser = argparse.ArgumentParser(
        prog="python -m baselines.sb3.train", description=__doc__.split("\n\n")[0]
    )
    defaults, helps = Args(), field_help()
    for f in dataclasses.fields(Args):
        flag = "--" + f.name.replace("_", "-")
        default = getattr(defaults, f.name)
        text = helps[f.name] + " (default: %(default)s)"
        if isinstance(default, bool):
            parser.add_argument(
                flag, action=argparse.BooleanOptionalAction, default=default, help=helps[f.name]
            )
        elif isinstance(default, list):
            parser.add_argument(flag, type=int, nargs="+", default=default, help=text)
        elif f.name in OPTIONAL_TYPES:
            parser.add_argument(flag, type=OPTIONAL_TYPES[f.name], default=default, help=text)
        else:
            parser.add_argument(flag, type=type(default), default=default, help=text)
    return parser


def parse_args(argv: list[str] | None = None) -> Args:
    """``Args`` from the command line: one ``--field-name`` option per dataclass field."""
    parser = build_parser()
    args = Args(**vars(parser.parse_args(argv)))
    if args.algo not in ALGOS:
        parser.error(f"--algo must be one of {ALGOS}, got {args.algo!r}")
    if args.env_id not in fdi_gym.SPECS:
        parser.error(f"--env-id must be one of {list(fdi_gym.SPECS)}, got {args.env_id!r}")
    if args.history < 1 or args.num_envs < 1 or args.total_timesteps < 1:
        parser.error("--history, --num-envs and --total-timesteps must be >= 1")
    if args.tensorboard_log is not None and importlib.util.find_spec("tensorboard") is None:
        parser.error(
            "--tensorboard-log needs the tensorboard package (pip install tensorboard); "
            "without it, leave the option out (the dev evaluations are in the JSON log)"
        )
    return args


class ProgressBarCallback(BaseCallback):
    """A tqdm bar over env steps (SB3's own needs ``rich``, which is not a dependency)."""

    def __init__(self, total: int) -> None:
        super().__init__()
        self.total = total

    def _on_training_start(self) -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=self.total, unit="step", unit_scale=True, dynamic_ncols=True)

    def _on_step(self) -> bool:
        self.bar.update(self.training_env.num_envs)
        return True

    def _on_training_end(self) -> None:
        self.bar.close()


class DevEvalCallback(BaseCallback):
    """Every ``every`` env steps: the benchmark's indices on the dev split (not the reward),
    printed, logged (TensorBoard keys ``dev/...``) and kept in :attr:`history`; the policy's
    weights at the best dev ranking score so far are kept in :attr:`best_state`."""

    def __init__(
        self,
        env_id: str,
        scaling: WindowScaling,
        transform: Any,
        every: int,
        n_episodes: int | None,
    ) -> None:
        super().__init__()
        self.env_id, self.scaling, self.transform = env_id, scaling, transform
        self.every, self.n_episodes = every, n_episodes
        self.history: list[dict[str, Any]] = []
        self.best: dict[str, Any] | None = None
        self.best_state: dict[str, Any] | None = None
        self._next = every if every > 0 else None
        self._start = time.perf_counter()
        self._rewards: list[float] = []

    def _on_step(self) -> bool:
        self._rewards.append(float(np.mean(self.locals["rewards"])))
        if self._next is not None and self.num_timesteps >= self._next:
            self._next += self.every
            self.evaluate()
        return True

    def evaluate(self) -> dict[str, Any]:
        policy = self.model.policy

        def decide(observation: np.ndarray) -> np.ndarray:
            return policy.predict(self.transform(observation), deterministic=True)[0]

        was_training = policy.training
        policy.set_training_mode(False)
        result = evaluate_split(decide, self.env_id, self.scaling.history, "dev", self.n_episodes)
        policy.set_training_mode(was_training)
        macro = result["macro"]
        record = {
            "timesteps": int(self.num_timesteps),
            "wall_s": round(time.perf_counter() - self._start, 1),
            "train_reward_per_step": float(np.mean(self._rewards)) if self._rewards else None,
            "isolation_score": macro["isolation_score"],
            "detection_score": macro["detection_score"],
            "r_td": macro["r_td"],
            "r_fd": macro["r_fd"],
            "t_dt_median": macro["t_dt_median"],
            "isolation_accuracy": macro["isolation_accuracy"],
            "detected_share": macro["detected_share"],
        }
        self._rewards = []
        self.history.append(record)
        score = record["isolation_score"]
        if score is not None and (self.best is None or score > self.best["isolation_score"]):
            self.best = record
            self.best_state = copy.deepcopy(policy.state_dict())
        for key, value in record.items():
            if key != "timesteps" and value is not None:
                self.logger.record(f"dev/{key}", value)
        print(
            f"[dev @ {record['timesteps']:>9}] isolation {fmt(record['isolation_score'])} "
            f"detection {fmt(record['detection_score'])} r_td {fmt(record['r_td'])} "
            f"r_fd {fmt(record['r_fd'])} t_dt {record['t_dt_median']} "
            f"iso_acc {fmt(record['isolation_accuracy'])} "
            f"train r/step {fmt(record['train_reward_per_step'])}",
            file=sys.stderr,
        )
        return record


def fmt(value: float | None) -> str:
    return "-" if value is None else f"{value:.3f}"


def make_model(args: Args, venv: Any) -> PPO | DQN:
    policy_kwargs = {"net_arch": list(args.net_arch), "activation_fn": torch.nn.ReLU}
    learning_rate: Any = args.learning_rate
    if args.learning_rate_final is not None:
        start, end = args.learning_rate, args.learning_rate_final

        def learning_rate(progress_remaining: float) -> float:  # SB3: 1 at the start, 0 at the end
            return end + (start - end) * progress_remaining

    common = {
        "learning_rate": learning_rate,
        "gamma": args.gamma,
        "seed": args.seed,
        "policy_kwargs": policy_kwargs,
        "tensorboard_log": args.tensorboard_log,
        "device": "cpu",
        "verbose": 0,
    }
    if args.algo == "ppo":
        return PPO(
            "MlpPolicy",
            venv,
            n_steps=args.n_steps,
            batch_size=args.batch_size,
            n_epochs=args.n_epochs,
            ent_coef=args.ent_coef,
            gae_lambda=0.95,
            **common,
        )
    return DQN(
        "MlpPolicy",
        venv,
        buffer_size=args.buffer_size,
        learning_starts=args.learning_starts,
        batch_size=args.batch_size,
        train_freq=args.train_freq,
        gradient_steps=args.gradient_steps,
        exploration_fraction=args.exploration_fraction,
        exploration_final_eps=args.exploration_final_eps,
        target_update_interval=args.target_update_interval,
        **common,
    )


def save_folded(model: PPO | DQN, args: Args, scaling: WindowScaling, path: Path) -> None:
    """Save ``model`` as the same algorithm on the raw window (scaling folded in)."""
    raw_env = FaultDetectionSB3VecEnv.make(args.env_id, 1, history=args.history)
    raw = make_model(
        dataclasses.replace(args, tensorboard_log=None, buffer_size=1, learning_starts=0), raw_env
    )
    folded = fold_scaling(model.policy.state_dict(), args.algo, scaling)
    raw.policy.load_state_dict(folded, strict=True)
    raw.num_timesteps = model.num_timesteps
    path.parent.mkdir(parents=True, exist_ok=True)
    # Only what inference needs: no replay buffer, no optimizer state worth shipping.
    raw.save(path, exclude=["replay_buffer", "tensorboard_log"])
    # The window the policy reads, so that the zip is a leaderboard submission by itself.
    add_observation_metadata(path, args.history, args.env_id)
    raw_env.close()


def evaluate_saved(path: Path, env_id: str, n_episodes: int | None) -> dict[str, Any]:
    """The dev-split macro indices of the saved zip, loaded and driven as the leaderboard does
    (:func:`fdi_gym.detectors.sb3_safe.load_sb3_detector`, one sample per step)."""
    single = gym.make(env_id).unwrapped
    detector = load_sb3_detector(path.read_bytes(), single.observation_space, single.action_space)
    result = evaluate_split(detector_policy(detector), env_id, 1, "dev", n_episodes)
    return {
        key: result["macro"][key]
        for key in (
            "isolation_score",
            "detection_score",
            "r_fd",
            "isolation_accuracy",
            "t_dt_median",
        )
    }


def plot_curve(history: list[dict[str, Any]], selected: int, title: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [h["timesteps"] / 1e6 for h in history]
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.axvline(selected / 1e6, color="black", ls=":", lw=1, label="selected (best dev score)")
    for key, label in [
        ("isolation_score", "dev isolation score (ranking)"),
        ("detection_score", "dev detection score"),
        ("r_fd", "dev r_fd"),
        ("train_reward_per_step", "training reward per step"),
    ]:
        values = [np.nan if h[key] is None else h[key] for h in history]
        ax.plot(steps, values, marker="o", label=label)
    ax.axhline(0.0, color="grey", lw=0.8)
    ax.set_xlabel("env steps (millions)")
    ax.set_title(title)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def train(args: Args, command: str | None = None) -> dict[str, Any]:
    """Train, evaluate on dev, save the folded model, the log and the learning curve."""
    torch.set_num_threads(args.torch_threads)
    start = time.perf_counter()
    scaling = fit_scaling(args.env_id, args.history, seed=args.seed + 1_000_000)
    raw = FaultDetectionSB3VecEnv.make(args.env_id, args.num_envs, history=args.history)
    raw.seed(args.seed)
    venv = ScaledWindowVecEnv(VecMonitor(raw), scaling)
    model = make_model(args, venv)
    evaluator = DevEvalCallback(
        args.env_id, scaling, venv.transform, args.eval_every, args.eval_episodes
    )
    callbacks: list[BaseCallback] = [evaluator]
    if args.progress_bar:
        callbacks.append(ProgressBarCallback(args.total_timesteps))
    model.learn(args.total_timesteps, callback=CallbackList(callbacks))
    evaluator.model = model
    if not evaluator.history or evaluator.history[-1]["timesteps"] != model.num_timesteps:
        evaluator.evaluate()
    train_s = time.perf_counter() - start
    # Model selection on the dev split: the weights of the best evaluation.
    assert evaluator.best is not None and evaluator.best_state is not None
    model.policy.load_state_dict(evaluator.best_state)
    name = args.run_name or f"{args.algo}_{fdi_gym.SPECS[args.env_id].name}"
    out = Path(args.out_dir)
    model_path = out / "models" / f"{name}.zip"
    save_folded(model, args, scaling, model_path)
    committed = evaluate_saved(model_path, args.env_id, args.eval_episodes)
    log = {
        "name": name,
        "command": command,
        "args": dataclasses.asdict(args),
        "train_wall_s": round(train_s, 1),
        "total_wall_s": round(time.perf_counter() - start, 1),
        "timesteps": int(model.num_timesteps),
        "scaling": scaling.to_json(),
        "dev_history": evaluator.history,
        "selected": {
            "timesteps": evaluator.best["timesteps"],
            "rule": "best dev isolation score (the ranking score) over the evaluations",
        },
        "committed_dev": committed,
        "scoring_version": SCORING_VERSION,
        "model": str(model_path),
        "versions": {"torch": torch.__version__, "numpy": np.__version__},
    }
    (out / "logs").mkdir(parents=True, exist_ok=True)
    (out / "logs" / f"{name}.json").write_text(json.dumps(log, indent=1) + "\n")
    plot_curve(
        evaluator.history,
        evaluator.best["timesteps"],
        f"{args.algo.upper()} on {args.env_id} (seed {args.seed})",
        out / "results" / f"{name}_learning_curve.png",
    )
    venv.close()
    return log


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    args = parse_args(argv)
    log = train(args, "python -m baselines.sb3.train " + shlex.join(argv))
    committed = log["committed_dev"]
    print(
        f"saved {log['model']} (from {log['selected']['timesteps']} steps): dev isolation "
        f"score {fmt(committed['isolation_score'])}, detection score "
        f"{fmt(committed['detection_score'])}, wall {log['total_wall_s']} s"
    )


if __name__ == "__main__":
    main()
