"""Regenerate ``baselines/sb3/RESULTS.md`` from the committed models and their training logs.

    python -m baselines.sb3.report --jobs 2   # the envs in 2 processes

For every env with committed models (:data:`baselines.sb3.submission.MODELS`) it runs, on the
dev split (never the test split), the committed DQN and PPO zips through their leaderboard
factories and the CUSUM reference (``baselines.reference.cusum:cusum``) on the same episodes,
all in process (:func:`baselines.sb3.evaluation.run_split`, which scores what ``python -m
leaderboard evaluate SPEC --env ENV --split dev`` scores: ``tests/test_sb3_submission.py``),
and writes

* the scores with their 95 % stratified-bootstrap intervals and the paired difference to CUSUM
  (:mod:`fdi_gym.metrics.uncertainty`), per class terms, the training runs (command, seed, wall
  time, selected evaluation) from ``logs/<name>.json``, into ``RESULTS.md``;
* the same numbers as JSON into ``results/dev_report.json``.

Every number in RESULTS.md comes from this run or from a training log; the prose around them
is :data:`FINDINGS` (no figures typed by hand). The report refuses to write when a committed
zip no longer scores what its training log recorded for it (``committed_dev``).
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import fdi_gym
from baselines.common.regeneration import floats_close
from baselines.reference.cusum import cusum
from baselines.sb3 import submission
from baselines.sb3.evaluation import detector_policy, run_split
from fdi_gym.metrics import Decisions, episode_values
from fdi_gym.metrics.registry import metric
from fdi_gym.metrics.score import SCORING_VERSION
from fdi_gym.metrics.uncertainty import estimate, paired_difference, stratified_resamples

HERE = Path(__file__).resolve().parent
ALGOS = ("dqn", "ppo")
REFERENCE = "cusum"
#: The metrics of the main table, in order.
TABLE_METRICS = (
    "isolation_score",
    "detection_score",
    "isolation_credit",
    "r_fd",
    "fault_free_alarm_share",
    "t_dt_median",
)
#: Bootstrap seed (the board's intervals use seed 0 too).
BOOTSTRAP_SEED = 0

#: Hand-written reading of the results (no numbers: they are in the tables above it).
FINDINGS = """\
## What was decided, and why

* **gamma = 0, under scoring version 2's reward.** These models were trained when the reward
  of a step depended on that step's decision and the hidden truth only (the right class inside
  the detection window, the charge for an alarm before the onset or in a fault-free episode),
  and no decision changes the plant or ends the episode. So `Q(s, a) = r(s, a) + gamma
  E[V(s') | s]` had a second term that is the same for every action, whatever gamma: the best
  policy maximised each step's expected reward, and a gamma above 0 would only add the
  action-independent future value, bootstrapped and noisy, to every action's estimate.
  Scoring version 3 also charges each *raised* alarm, which depends on the previous decision:
  a bandit that does not see its last decision cannot learn that holding an alarm is cheaper
  than raising it again, so these models flicker and pay for it (the scores below are under
  version 3). Retraining is for the learned-references work.
* **Exploration is free, so DQN explores a lot.** The states visited do not depend on the
  behaviour policy, so epsilon only decides how the replay data spread over the actions:
  epsilon falls from 1 to 0.2 over the first 40 % of the run and stays there, so every class
  keeps being tried in every state (PPO's failure mode, below, is a class that stops being
  sampled).
* **A window, not a recurrent policy** (the safe loader rebuilds `MlpPolicy` only): 128 samples
  for the two tanks (a blocked valve shows only while its command differs) and, untuned, for
  the three tanks; 200 for the DC motor (the tachometer dropout repeats every 200 steps). The
  windows were chosen on the v0 envs' dev split; this round did not tune them again.
* **A limited budget, one dev evaluation per run.** This round had about 75 minutes of wall
  time for all six runs on the shared 2-core machine (two runs at a time under `nice -n 10`,
  each getting a fraction of a core), so every run has far fewer env steps than the v0 models
  had (the table above has the steps) and is scored on the 128-episode dev split once, at its
  end (`--eval-every 0`): an evaluation of the whole dev split costs as much as several
  hundred thousand training steps. So there was no choice among checkpoints, and the dev
  scores carry no checkpoint-selection bias (only that of the v0-era design choices above);
  the learning curves are single points. These are budget-limited models, not converged ones.
* **A decaying learning rate** (3e-4 to 3e-5) damps the evaluation-to-evaluation swings of
  the greedy policy: with 13-17 nearly equal Q-values, small changes flip many decisions.

## Where the learned detectors fall short, and why

All six are below CUSUM on every env (the "- CUSUM" intervals exclude 0); these are
budget-limited runs (the training table), and the shortfalls below are what the tables show.

* **PPO never alarms.** All three PPO runs ended at the never-alarm policy (score exactly 0,
  no alarm in any episode). Every alarm outside the detection window is charged and only the
  right class inside it pays, so early in training "no alarm" has the best expected reward in
  almost every window; on-policy PPO moves its probability mass there faster than it finds the
  right class in the few windows that pay, and once a class is no longer sampled it gets no
  gradient. Its entropy bonus (the default 0.01) did not keep the classes alive within this
  budget. DQN's epsilon-greedy replay keeps estimating every action, which is why it learned
  some classes.
* **DQN alarms in every fault-free episode, and late.** Its r_fd is low, but the
  fault-free-alarm column shows at least one alarm in each fault-free episode: with 13-17
  nearly equal Q-values, a head that is a little overestimated in some fault-free window wins
  the greedy choice there. CUSUM's thresholds are calibrated on fault-free episodes; the
  learned detectors have no such calibration. Its median first detection comes long after the
  detection window (CUSUM's is inside it): with gamma 0 an alarm after the window is neither
  paid nor charged, so nothing pushes it to be early except the few samples inside the window.
* **What it learned: the abrupt, large signatures.** DQN scores on the classes whose window
  changes at once and a lot -- a stopped pump and frozen level sensors (two tanks), a closed V1,
  the clogged pipes and worn pumps (three tanks, where CUSUM reports the worn pumps as leaks
  and DQN does better than it), the large negative torque fault and the dropout (DC motor) --
  and is at or below 0 on most biases, on the drifts, the leaks and the DC motor's tachometer
  gain faults (where CUSUM is strong). Likely reason (not tested here): a gain error of a few
  percent or a slow drift changes the window little against the per-episode parameter spread
  and disturbances of the v1 plants, and learning it from a sparse reward needs far more
  samples than this budget had.
* **Sparse learning signal.** Only the detection window after the onset pays for the right
  class: a small part of a faulty episode, split over 12-16 classes and spread over the actions
  by exploration, and DQN learns an action's value only from the samples where it was taken.
* **What a window cannot see.** A feed-forward policy on a fixed window forgets: a sensor bias
  or a blocked actuator that the closed loop compensates leaves the window's view a few
  hundred steps after its onset. CUSUM integrates over the whole episode. A detector with
  memory (recurrent, or a latch) would be needed; the safe loader has no recurrent policy.
"""


def git_head() -> str:
    try:
        return subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            cwd=HERE,
            text=True,
            capture_output=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def training_log(algo: str, env_id: str) -> dict[str, Any]:
    """The committed training log of the (algo, env) model (same stem as its zip)."""
    file_name, _ = submission.MODELS[(algo, env_id)]
    path = HERE / "logs" / (Path(file_name).stem + ".json")
    if not path.exists():
        raise FileNotFoundError(f"no training log {path} for the committed {file_name}")
    return json.loads(path.read_text())


def run_detectors(env_id: str, n_episodes: int | None) -> dict[str, tuple[Decisions, float]]:
    """``{name: (dev decisions, wall seconds)}`` of the committed models and of CUSUM."""
    single = gym.make(env_id).unwrapped
    spaces = (single.observation_space, single.action_space)
    detectors = {
        algo: getattr(submission, algo)(env_id, *spaces)
        for algo in ALGOS
        if (algo, env_id) in submission.MODELS
    }
    detectors[REFERENCE] = cusum(env_id=env_id, observation_space=spaces[0], action_space=spaces[1])
    out = {}
    for name, detector in detectors.items():
        start = time.perf_counter()
        decisions = run_split(detector_policy(detector), env_id, 1, "dev", n_episodes)
        out[name] = (decisions, time.perf_counter() - start)
        print(f"{env_id} {name}: {time.perf_counter() - start:.0f} s", flush=True)
    return out


def summarise_env(env_id: str, runs: dict[str, tuple[Decisions, float]]) -> dict[str, Any]:
    """Estimates, paired differences to the reference and per-class terms of one env."""
    reference = runs[REFERENCE][0]
    fc = reference.fault_class
    resamples = stratified_resamples(fc, seed=BOOTSTRAP_SEED)
    values = {name: episode_values(d) for name, (d, _) in runs.items()}
    ranking = metric("isolation_score")
    out: dict[str, Any] = {"n_episodes": int(fc.size), "detectors": {}}
    for name, (decisions, wall_s) in runs.items():
        if not np.array_equal(decisions.fault_class, fc):
            raise RuntimeError(f"{env_id}: {name} ran other episodes than {REFERENCE}")
        entry: dict[str, Any] = {"eval_wall_s": round(wall_s, 1)}
        for key in TABLE_METRICS:
            m = metric(key)
            e = estimate(m, values[name][m.record_key], fc, resamples)
            entry[key] = {"value": e.value, "low": e.low, "high": e.high}
        if name != REFERENCE:
            d = paired_difference(
                ranking,
                values[name][ranking.record_key],
                values[REFERENCE][ranking.record_key],
                fc,
                resamples,
            )
            entry["minus_reference"] = {"value": d.value, "low": d.low, "high": d.high}
        terms = ranking.class_values(np.asarray(values[name][ranking.record_key]), fc)
        entry["class_terms"] = {str(c): float(v) for c, v in terms.items()}
        out["detectors"][name] = entry
    return out


def num(value: float | None, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    return f"{value:.{digits}f}"


def with_interval(e: dict[str, float], digits: int = 3) -> str:
    return f"{num(e['value'], digits)} [{num(e['low'], digits)}, {num(e['high'], digits)}]"


def markdown(report: dict[str, Any]) -> str:
    lines = [
        "# SB3 learned detectors: results (dev split)",
        "",
        "Generated by `python -m baselines.sb3.report` (do not edit by hand) at git commit "
        f"`{report['git']}`, {report['date']}. Every score is on the dev split "
        "(128 episodes: the seeds and scenarios of `python -m leaderboard evaluate SPEC --env ENV "
        "--split dev`, scored by the same `fdi_gym.metrics`); the committed zips run through "
        "their leaderboard factories (`baselines.sb3.submission`), CUSUM "
        "(`baselines.reference.cusum:cusum`) on the same episodes. Intervals: 95 % stratified "
        "bootstrap over episodes (`fdi_gym.metrics.uncertainty`, 10000 resamples, seed "
        f'{BOOTSTRAP_SEED}); "- CUSUM" is the paired difference of the ranking score on the '
        "same resamples. No test-split numbers here: the lead publishes the board.",
        "",
        f"Ranking = **isolation score** (`fdi_gym.metrics.score`, scoring version "
        f"{report['scoring_version']}): mean over fault classes of (windowed isolation "
        "credit - pre-fault false-alarm charge) - fault-free false-alarm charge, every raised "
        "false alarm charged once more; 1 is perfect, 0 is never alarming.",
        "",
        "## Scores",
        "",
        "| env | detector | isolation score [95 %] | - CUSUM [95 %] | detection score | "
        "isolation credit | r_fd | fault-free episodes with an alarm | median t_dt (steps) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for env_id, env in report["envs"].items():
        for name in (*ALGOS, REFERENCE):
            if name not in env["detectors"]:
                continue
            d = env["detectors"][name]
            label = f"sb3-{name}" if name in ALGOS else "cusum-residual (reference)"
            diff = with_interval(d["minus_reference"]) if "minus_reference" in d else ""
            lines.append(
                f"| {env_id} | {label} | {with_interval(d['isolation_score'])} | {diff} | "
                f"{num(d['detection_score']['value'])} | "
                f"{num(d['isolation_credit']['value'])} | {num(d['r_fd']['value'])} | "
                f"{num(d['fault_free_alarm_share']['value'], 2)} | "
                f"{num(d['t_dt_median']['value'], 0)} |"
            )
    lines += [
        "",
        "## Per class (dev): the class's term of the ranking score",
        "",
        "Fault classes: mean over the class's episodes of (isolation credit - pre-fault "
        "false-alarm charge); class 0: -(fault-free false-alarm charge). The ranking "
        "score is the mean of the fault classes' terms plus the class-0 term.",
        "",
    ]
    for env_id, env in report["envs"].items():
        names = [n for n in (*ALGOS, REFERENCE) if n in env["detectors"]]
        class_names = gym.make(env_id).unwrapped.catalogue.class_names
        lines += [
            f"{env_id} ({env['n_episodes']} episodes):",
            "",
            "| class | " + " | ".join(f"sb3-{n}" if n in ALGOS else n for n in names) + " |",
            "|---|" + "---|" * len(names),
        ]
        for c, class_name in enumerate(class_names):
            cells = [num(env["detectors"][n]["class_terms"].get(str(c)), 2) for n in names]
            lines.append(f"| {c} {class_name} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += [
        "## Training runs",
        "",
        "All seed 0, `gamma = 0`, 64 sub-envs of the native vector env "
        "(`baselines/sb3/vec_env.py`), ReLU MLP, `torch.set_num_threads(1)`, `nice -n 10`, on "
        "the 2-core machine shared with other helpers' jobs (two of these runs at a time), so "
        'wall times are those of a loaded machine. "dev at selection" is the training-time '
        'evaluation of the selected weights (before folding); "committed dev" is the saved '
        "zip through the leaderboard's loader, what the tables above show when the version "
        "it was scored under is the current one (folding the "
        "scaling into the first layer changes float32 rounding and can flip near-tie "
        "decisions).",
        "",
        "| model (`models/`) | command (`python -m baselines.sb3.train ...`) | env steps | "
        "train wall (s) | evaluations | selected at (steps) | dev at selection | "
        "committed dev | scored under |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in report["training"]:
        lines.append(
            f"| `{row['model']}` | `{row['command']}` | {row['timesteps']:,} | "
            f"{row['train_wall_s']:.0f} | {row['evaluations']} | {row['selected']:,} | "
            f"{num(row['selected_dev'])} | {num(row['committed_dev'])} | scoring version "
            f"{row.get('scoring_version', 2)} |"
        )
    total = sum(row["train_wall_s"] for row in report["training"])
    lines += [
        "",
        f"Training wall time of the {len(report['training'])} runs: {total / 60:.0f} min of "
        "process wall time. Exact args, feature statistics and every evaluation: "
        "`logs/<name>.json`; learning curves (dev isolation score, detection score, r_fd and "
        "training reward per step against env steps; the dotted line is the selected "
        "evaluation): `results/<name>_learning_curve.png`.",
        "",
        "Evaluation wall time of this report (in process, 128 episodes x 5000 steps): "
        + ", ".join(
            f"{env_id} {name} {d['eval_wall_s']:.0f} s"
            for env_id, env in report["envs"].items()
            for name, d in env["detectors"].items()
        )
        + ".",
        "",
        FINDINGS,
    ]
    return "\n".join(lines)


def build(n_episodes: int | None = None, jobs: int = 1) -> dict[str, Any]:
    envs = [
        env_id
        for env_id in fdi_gym.SPECS
        if any((algo, env_id) in submission.MODELS for algo in ALGOS)
    ]
    report: dict[str, Any] = {
        "git": git_head(),
        "date": time.strftime("%Y-%m-%d"),
        "scoring_version": SCORING_VERSION,
        "envs": {},
        "training": [],
    }
    # The envs' runs are independent (each is deterministic): one process per env, up to jobs.
    with ProcessPoolExecutor(max_workers=max(1, jobs)) as pool:
        env_runs = list(pool.map(run_detectors, envs, [n_episodes] * len(envs)))
    for env_id, runs in zip(envs, env_runs, strict=True):
        report["envs"][env_id] = summarise_env(env_id, runs)
        for algo in ALGOS:
            if (algo, env_id) not in submission.MODELS:
                continue
            log = training_log(algo, env_id)
            recorded = log["committed_dev"]["isolation_score"]
            # A log written under another scoring version (logs before version 3 carry none:
            # version 2) is compared on the patan2007 indices, which no scoring version
            # changes; the committed-results tolerance (baselines/common/regeneration.py) for
            # the float means: one decision that differs moves them far beyond it.
            version = log.get("scoring_version", 2)
            keys = ("isolation_score",) if version == SCORING_VERSION else ("r_fd", "t_dt_median")
            for key in keys if n_episodes is None else ():
                measured = report["envs"][env_id]["detectors"][algo][key]["value"]
                logged = log["committed_dev"][key]
                undefined = [v is None or math.isnan(v) for v in (measured, logged)]
                # An undefined median (no episode detected) must be undefined in both.
                if undefined[0] != undefined[1] or (
                    not any(undefined)
                    and not (
                        floats_close(measured, logged)
                        if key == "isolation_score"
                        else abs(measured - logged) <= index_tolerance(key)
                    )
                ):
                    raise RuntimeError(
                        f"{log['name']}: the committed zip's dev {key} is {measured}, its "
                        f"training log recorded {log['committed_dev'][key]}: the zip or the "
                        "env changed since training"
                    )
            selected = next(
                h for h in log["dev_history"] if h["timesteps"] == log["selected"]["timesteps"]
            )
            report["training"].append(
                {
                    "model": submission.MODELS[(algo, env_id)][0],
                    "command": log["command"].removeprefix("python -m baselines.sb3.train "),
                    "timesteps": log["timesteps"],
                    "train_wall_s": log["train_wall_s"],
                    "evaluations": len(log["dev_history"]),
                    "selected": log["selected"]["timesteps"],
                    "selected_dev": selected["isolation_score"],
                    "committed_dev": recorded,
                    "scoring_version": version,
                }
            )
    return report


#: How far a committed zip's dev r_fd may be from its training log's when the log is of
#: another scoring version (so compared on the indices): another CPU's BLAS can flip a near-tie
#: decision of the net (measured: dqn_three_tanks' r_fd moved by 3.6e-6 on the project
#: machine's AMD EPYC, one alarm step of one episode); a changed zip or env moves it by far
#: more.
R_FD_TOLERANCE = 1e-4
#: The same for the median detection time (steps): a flipped decision can move one
#: episode's t_dt, so the median by a few steps.
T_DT_TOLERANCE = 5.0


def index_tolerance(key: str) -> float:
    """The tolerance of a version-independent index (see :data:`R_FD_TOLERANCE`)."""
    return {"r_fd": R_FD_TOLERANCE, "t_dt_median": T_DT_TOLERANCE}[key]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--out",
        type=Path,
        default=HERE / "RESULTS.md",
        help="the Markdown report (default: baselines/sb3/RESULTS.md)",
    )
    parser.add_argument(
        "--json",
        type=Path,
        default=HERE / "results" / "dev_report.json",
        help="its numbers as JSON (default: baselines/sb3/results/dev_report.json)",
    )
    parser.add_argument(
        "--n-episodes",
        type=int,
        default=None,
        help="a smaller dev plan (a quick check; skips the log comparison)",
    )
    parser.add_argument(
        "--jobs",
        type=int,
        default=1,
        help="processes (one env each); the results do not depend on it",
    )
    parser.add_argument(
        "--render-only",
        action="store_true",
        help="rewrite RESULTS.md from the --json of an earlier run (new prose, "
        "same numbers and commit) without running anything",
    )
    args = parser.parse_args(argv)
    if args.render_only:
        if not args.json.exists():
            parser.error(f"--render-only needs the JSON of an earlier run; {args.json} is missing")
        report = json.loads(args.json.read_text())
    else:
        report = build(args.n_episodes, args.jobs)
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=1) + "\n")
    args.out.write_text(markdown(report) + "\n")
    print(f"wrote {args.out} and {args.json}")


if __name__ == "__main__":
    main()
