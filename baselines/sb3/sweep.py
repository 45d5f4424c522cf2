"""A Ray Tune sweep of the SB3 training script: algorithm x history x learning rate.

    python -m baselines.sb3.sweep --env-id DCMotor-Fault-v1 --algo ppo dqn --history 8 32 \\
        --learning-rate 3e-4 1e-3 --total-timesteps 150000 --num-envs 16

(``--ray-address ADDR``: the same sweep on a cluster; default ``$RAY_ADDRESS``, else a local
instance. On more than one node ``--storage-path`` must be a location every node reaches, a
shared file system or a bucket: Tune keeps each trial's model there as a checkpoint.)

Each trial is one :func:`baselines.sb3.train.train` run (one CPU, ``torch_threads=1``) with
the trial's settings on top of the fixed ones; its score is the dev split's, computed at the
end of training by the script's own :class:`~baselines.sb3.train.DevEvalCallback`
(:func:`baselines.sb3.evaluation.evaluate_split`: the official dev episodes and metrics, in
process), and its model is a Tune checkpoint. The best trial (dev isolation score) is then
re-scored by the official evaluator -- ``python -m leaderboard evaluate FILE --env ENV
--split dev --json OUT``, a subprocess, sandboxed -- on a file submission that embeds the
model's bytes (so the submission identity covers the weights). The results table goes to
``baselines/sb3/results/sweep_<env>.md`` (and ``.json``); the models stay in the work
directory (``--work-dir``), not in the repository.
"""

from __future__ import annotations

import argparse
import base64
import dataclasses
import itertools
import json
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import fdi_gym
from baselines.sb3.train import ALGOS, Args, train

RESULTS = Path(__file__).resolve().parent / "results"
REPO = Path(__file__).resolve().parents[2]
METRIC = "dev_isolation_score"

SUBMISSION = '''"""Best trial of the SB3 sweep ({trial}), by python -m baselines.sb3.sweep."""

import base64

from baselines.sb3.submission import load_windowed

MODEL = base64.b64decode({model!r})


def factory(env_id, observation_space, action_space):
    if env_id != {env_id!r}:
        raise ValueError(f"this model was trained on {env_id}, not {{env_id}}")
    return load_windowed(MODEL, observation_space, action_space)
'''


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="python -m baselines.sb3.sweep", description=__doc__.split("\n")[0]
    )
    parser.add_argument(
        "--env-id",
        default="DCMotor-Fault-v1",
        choices=sorted(fdi_gym.SPECS),
        help="the env every trial trains on (default: %(default)s)",
    )
    parser.add_argument(
        "--algo",
        nargs="+",
        default=["ppo", "dqn"],
        choices=ALGOS,
        help="algorithms of the grid (default: %(default)s)",
    )
    parser.add_argument(
        "--history",
        nargs="+",
        type=int,
        default=[8, 32],
        help="window lengths of the grid, samples (default: %(default)s)",
    )
    parser.add_argument(
        "--learning-rate",
        nargs="+",
        type=float,
        default=[3e-4, 1e-3],
        help="learning rates of the grid (default: %(default)s)",
    )
    parser.add_argument(
        "--total-timesteps",
        type=int,
        default=150_000,
        help="env steps per trial (default: %(default)s)",
    )
    parser.add_argument(
        "--num-envs", type=int, default=16, help="sub-envs per trial (default: %(default)s)"
    )
    parser.add_argument(
        "--buffer-size", type=int, default=100_000, help="DQN replay buffer (transitions)"
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="every trial's training seed (default: %(default)s)"
    )
    parser.add_argument(
        "--ray-address",
        default=None,
        help="Ray cluster (default: $RAY_ADDRESS, else a local instance)",
    )
    parser.add_argument(
        "--storage-path",
        type=Path,
        default=None,
        help="Tune's storage (default: under --work-dir; shared on a cluster)",
    )
    parser.add_argument(
        "--work-dir",
        type=Path,
        default=None,
        help="trial directories and the best model (default: a temp dir)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=RESULTS,
        help="where the results table goes (default: baselines/sb3/results)",
    )
    parser.add_argument(
        "--table-from",
        type=Path,
        default=None,
        help="only re-render the table of a sweep's JSON (no training)",
    )
    args = parser.parse_args(argv)
    for name in ("history", "total_timesteps", "num_envs"):
        values = getattr(args, name)
        if min(values if isinstance(values, list) else [values]) < 1:
            parser.error(f"--{name.replace('_', '-')} must be >= 1")
    if min(args.learning_rate) <= 0:
        parser.error("--learning-rate must be > 0")
    return args


def grid(args: argparse.Namespace) -> list[dict[str, Any]]:
    """The trials: every combination of algorithm, history and learning rate."""
    return [
        {"algo": algo, "history": history, "learning_rate": rate}
        for algo, history, rate in itertools.product(args.algo, args.history, args.learning_rate)
    ]


def fixed_settings(args: argparse.Namespace) -> dict[str, Any]:
    """What every trial shares (``Args`` fields)."""
    return {
        "env_id": args.env_id,
        "seed": args.seed,
        "total_timesteps": args.total_timesteps,
        "num_envs": args.num_envs,
        "buffer_size": args.buffer_size,
        "eval_every": 0,
        "progress_bar": False,
        "torch_threads": 1,
    }


def run_trial(config: dict[str, Any], fixed: dict[str, Any]) -> None:
    """One Tune trial: train, score on dev, report the scores with the model as checkpoint."""
    from ray import tune

    with tempfile.TemporaryDirectory(prefix="fdi-trial-") as out:
        settings = Args(**{**fixed, **config, "out_dir": out, "run_name": "model"})
        log = train(settings)
        last = log["dev_history"][-1]
        metrics = {
            METRIC: last["isolation_score"],
            "dev_detection_score": last["detection_score"],
            "dev_r_fd": last["r_fd"],
            "dev_r_td": last["r_td"],
            "dev_t_dt_median": last["t_dt_median"],
            "train_wall_s": log["train_wall_s"],
            "timesteps": log["timesteps"],
        }
        checkpoint = Path(out) / "checkpoint"
        checkpoint.mkdir()
        Path(log["model"]).rename(checkpoint / "model.zip")
        tune.report(metrics, checkpoint=tune.Checkpoint.from_directory(str(checkpoint)))


def rescore(model: bytes, env_id: str, trial: str, work_dir: Path) -> dict[str, Any]:
    """The official evaluator on the dev split (a subprocess, sandboxed) for ``model``."""
    submission = work_dir / "best_submission.py"
    submission.write_text(
        SUBMISSION.format(trial=trial, env_id=env_id, model=base64.b64encode(model).decode())
    )
    out = work_dir / "best_dev.json"
    command = [
        sys.executable,
        "-m",
        "leaderboard",
        "evaluate",
        f"{submission}:factory",
        "--env",
        env_id,
        "--split",
        "dev",
        "--json",
        str(out),
        "--no-progress",
    ]
    done = subprocess.run(command, cwd=REPO, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(
            f"the official evaluator failed ({done.returncode}): "
            f"{(done.stderr or done.stdout)[-800:]}"
        )
    payload = json.loads(out.read_text())
    return {
        "command": f"python -m leaderboard evaluate BEST.py:factory --env {env_id} --split dev",
        "macro": payload["aggregate"]["macro"],
        "isolation_tier": payload["run"]["isolation_tier"],
        "official": payload["run"]["official"],
    }


def _fmt(value: Any, spec: str = ".3f") -> str:
    return "-" if value is None else format(value, spec)


def code_version() -> str:
    """The commit the sweep runs on (``+ uncommitted changes`` when the tree is dirty)."""

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", *args], cwd=REPO, capture_output=True, text=True, check=False
        ).stdout.strip()

    commit = git("rev-parse", "--short", "HEAD") or "unknown"
    return commit + (
        " + uncommitted changes"
        if git("status", "--porcelain", "--", "fdi_gym", "baselines")
        else ""
    )


def table(
    rows: list[dict[str, Any]],
    best: dict[str, Any],
    official: dict[str, Any],
    command: str,
    env_id: str,
    wall_s: float,
    cpus: int,
    ran_on: str,
) -> str:
    gone = (
        ""
        if env_id in fdi_gym.SPECS
        else f" {env_id} is no longer registered (the suite's envs now: "
        f"{', '.join(fdi_gym.SPECS)}): these figures are that env's, kept as the record "
        "of this sweep; rerun the command with a current `--env-id` for today's."
    )
    lines = [
        f"# SB3 sweep on {env_id} (Ray Tune)",
        "",
        f"Command: `{command}` ({len(rows)} trials, {cpus} CPUs, {wall_s / 60:.1f} min "
        f"of wall time), run on {ran_on}.{gone} Each trial: `baselines.sb3.train` with "
        "its settings, scored at the end on the official dev split in process (the "
        "training script's dev evaluation). Sorted by the dev isolation score (the "
        "ranking score).",
        "",
        "| algo | history | learning rate | timesteps | dev isolation score | "
        "dev detection score | dev r_fd | dev r_td | train wall |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        lines.append(
            f"| {row['algo']} | {row['history']} | {row['learning_rate']:g} | "
            f"{row['timesteps']:,} | {_fmt(row[METRIC])} | "
            f"{_fmt(row['dev_detection_score'])} | {_fmt(row['dev_r_fd'])} | "
            f"{_fmt(row['dev_r_td'])} | {row['train_wall_s']:.0f} s |"
        )
    macro = official["macro"]
    lines += [
        "",
        f"Best trial: {best['algo']}, history {best['history']}, learning rate "
        f"{best['learning_rate']:g}. Re-scored by the official evaluator "
        f"(`{official['command']}`, isolation tier {official['isolation_tier']}): "
        f"isolation score {_fmt(macro['isolation_score'])}, detection score "
        f"{_fmt(macro['detection_score'])}, r_fd {_fmt(macro['r_fd'])}, r_td "
        f"{_fmt(macro['r_td'])} (in process: {_fmt(best[METRIC])}).",
        "",
        "A small sweep, sized for two shared cores (DQN's updates dominate its wall "
        "time): the trials are far shorter than the committed models' training "
        "(baselines/sb3/RESULTS.md), so the scores say which settings learn fastest, "
        "not what they reach. `--ray-address` runs the same command on a cluster, one "
        "CPU per trial.",
    ]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    args = parse_args(argv)
    if args.table_from is not None:
        saved = json.loads(args.table_from.read_text())
        args.table_from.with_suffix(".md").write_text(
            table(
                saved["trials"],
                saved["best"],
                saved["official_rescore"],
                saved["command"],
                saved["fixed"]["env_id"],
                saved["wall_s"],
                saved["cpus"],
                saved.get("ran_on", "an unrecorded commit"),
            )
        )
        return 0
    from ray import tune

    from fdi_gym.distributed import connect

    command = "python -m baselines.sb3.sweep " + shlex.join(argv)
    ran_on = f"commit {code_version()}"
    work_dir = args.work_dir or Path(tempfile.mkdtemp(prefix="fdi-sweep-"))
    work_dir.mkdir(parents=True, exist_ok=True)
    storage = (args.storage_path or work_dir / "tune").resolve()
    ray, started_here = connect(args.ray_address)
    try:
        cpus = int(ray.cluster_resources().get("CPU", 1))
        trainable = tune.with_resources(
            tune.with_parameters(run_trial, fixed=fixed_settings(args)), {"cpu": 1}
        )
        space = {
            key: tune.grid_search(sorted({trial[key] for trial in grid(args)}))
            for key in ("algo", "history", "learning_rate")
        }
        start = time.perf_counter()
        tuner = tune.Tuner(
            trainable,
            param_space=space,
            tune_config=tune.TuneConfig(metric=METRIC, mode="max"),
            run_config=tune.RunConfig(name="sb3_sweep", storage_path=str(storage), verbose=1),
        )
        results = tuner.fit()
        wall_s = time.perf_counter() - start
        errors = [r.error for r in results if r.error is not None]
        if errors:
            raise RuntimeError(f"{len(errors)} trials failed; the first: {errors[0]}")
        rows = sorted(
            (
                {
                    **r.config,
                    **{
                        k: r.metrics[k]
                        for k in (
                            METRIC,
                            "dev_detection_score",
                            "dev_r_fd",
                            "dev_r_td",
                            "dev_t_dt_median",
                            "train_wall_s",
                            "timesteps",
                        )
                    },
                }
                for r in results
            ),
            key=lambda row: -row[METRIC],
        )
        best = results.get_best_result()
        with best.checkpoint.as_directory() as directory:
            model = (Path(directory) / "model.zip").read_bytes()
    finally:
        if started_here:
            ray.shutdown()
    best_row = {**best.config, METRIC: best.metrics[METRIC]}
    official = rescore(model, args.env_id, json.dumps(best.config, sort_keys=True), work_dir)
    name = f"sweep_{fdi_gym.SPECS[args.env_id].name}"
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / f"{name}.md").write_text(
        table(rows, best_row, official, command, args.env_id, wall_s, cpus, ran_on)
    )
    (args.out / f"{name}.json").write_text(
        json.dumps(
            {
                "command": command,
                "ran_on": ran_on,
                "wall_s": wall_s,
                "cpus": cpus,
                "fixed": fixed_settings(args),
                "trials": rows,
                "best": best_row,
                "official_rescore": official,
                "args_defaults": dataclasses.asdict(Args()),
            },
            indent=1,
        )
        + "\n"
    )
    print(
        f"wrote {args.out / f'{name}.md'}; best {best_row}; official dev isolation score "
        f"{_fmt(official['macro']['isolation_score'])}; models in {work_dir}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
