"""The episode viewer: a detector's decisions on chosen episodes, drawn by :mod:`fdi_gym.viz`.

    python -m leaderboard view --env ENV_ID --scenario NAME --seed S --detector SPEC \\
        --out episode.png [--html episode.html]
    python -m leaderboard view --run run.json --out per-class.png     # evaluate --json output
    python -m leaderboard view --run 17 [--store PATH] --out per-class.png   # a stored run

Why the command is the leaderboard's. A detector spec is untrusted here too, so its decisions
come from the evaluator's own path: :func:`leaderboard.evaluate.prepare` resolves the spec,
the isolation tier and what to hide, and the chunk runner drives the sandboxed detector
process over the chosen episodes exactly as in a run. ``fdi_gym`` may not import the
leaderboard (the data path runs one way, docs/architecture.md), so :mod:`fdi_gym.viz` holds
the drawings (arrays in, pictures out) and this module the command.

A run's per-class picture is the worst-scored episode of each class
(:func:`fdi_gym.viz.worst_episodes`, from the run's records). The viewer re-plans the run's
split from its metadata, checks that the plan's seed commitment and the detector's SHA-256
are the run's, re-simulates those episodes from their seeds and runs the detector on them
again in one batch; each episode's recomputed term is compared with the run's record, and a
difference is reported (a detector whose decisions depend on its batch, or that is not
deterministic). On a test run on secret seeds the records withhold the seeds: the viewer
re-plans such a split only where the secret is set (the maintainers), and otherwise refuses,
saying so -- the board's per-class view still shows the run's class terms and worst episodes
from its records (without their scenarios: a secret split's onsets are never published, and
``show --pictures`` draws no secret-split row).
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

import fdi_gym
from fdi_gym.benchmark.splits import SplitError
from fdi_gym.faults.catalogue import Scenario
from fdi_gym.metrics import RANKING_METRIC
from fdi_gym.viz import Episode, episode_html, episode_png, per_class_png, simulate
from fdi_gym.viz.per_class import worst_episodes
from leaderboard.evaluate import EvalOptions, PreparedRun, _run_one, failure_message, prepare


class ViewerError(ValueError):
    """A request the viewer cannot draw (the message says why and what would work)."""


def decisions_on(prepared: PreparedRun, episodes: Sequence[tuple[int, int, Scenario]]
                 ) -> np.ndarray:
    """The prepared detector's decisions ``(len(episodes), steps)`` on ``episodes``
    (``(index, seed, scenario)``, one batch, in that order), through the evaluator's chunk
    runner: the sandboxed detector process (a privileged reference in process)."""
    task = dict(prepared.tasks[0], episodes=[tuple(e) for e in episodes])
    result = _run_one(task)
    if result["error"] is not None:  # the evaluator's own message: sanitised, stderr tail
        raise ViewerError(failure_message("the detector failed", result))
    return np.asarray(result["actions"], dtype=np.int64)


def _episode(prepared: PreparedRun, index: int | None, seed: int | None, scenario: Scenario,
             actions: np.ndarray, detector: str, simulate_seed: int) -> Episode:
    return Episode(
        env_id=prepared.env_id, scenario=scenario.name, fault_class=int(scenario.fault_class),
        onset_step=int(scenario.truth_onset_step), magnitude=float(scenario.magnitude),
        samples=simulate(prepared.env_id, scenario, simulate_seed, prepared.steps),
        decisions=actions, zone=prepared.zone,
        detection_window_steps=prepared.detection_window_steps, seed=seed, index=index,
        detector=detector)


def view_episode(spec: str, env_id: str, scenario: str, seed: int, out: str | Path,
                 html: str | Path | None = None, options: EvalOptions | None = None
                 ) -> Episode:
    """Draw ``spec``'s decisions on the episode ``env.reset(seed=seed, options={"scenario":
    scenario})`` as a PNG at ``out`` (and an interactive page at ``html``)."""
    options = options or EvalOptions(progress=False)
    prepared = prepare(spec, env_id, options)
    try:
        chosen = prepared.env.catalogue.scenario(scenario)
    except (KeyError, ValueError) as exc:
        raise ViewerError(str(exc)) from None
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ViewerError(f"seed must be an int >= 0, got {seed!r}")
    if chosen.fault_class and not (prepared.zone.t_on <= chosen.onset_step
                                   <= prepared.zone.t_hor):
        raise ViewerError(f"scenario {scenario!r} has its onset {chosen.onset_step} outside the "
                          f"scored zone [{prepared.zone.t_on}, {prepared.zone.t_hor}]")
    actions = decisions_on(prepared, [(0, seed, chosen)])[0]
    episode = _episode(prepared, None, seed, chosen, actions, spec, seed)
    episode_png(episode, out)
    if html is not None:
        episode_html(episode, html)
    return episode


# -- a run's per-class picture ------------------------------------------------------------------
def load_run(source: str | Path, store: str | Path | None = None) -> dict[str, Any]:
    """A run from ``evaluate --json`` output (a path) or from the store (a run id)."""
    text = str(source)
    if text.isdigit() and not Path(text).exists():
        from leaderboard.store import Store, default_store_path

        runs = [r for r in Store(store or default_store_path()).runs() if r["id"] == int(text)]
        if not runs:
            raise ViewerError(f"no run {text} in the store {store or default_store_path()}")
        return runs[0]
    try:
        payload = json.loads(Path(text).read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise ViewerError(f"cannot read the run {text!r}: {exc} (give a file written by "
                          "'python -m leaderboard evaluate ... --json FILE' or a run id of "
                          "the store)") from None
    if not isinstance(payload, dict) or "episodes" not in payload:
        raise ViewerError(f"{text}: not a run (no 'episodes'); expected the output of "
                          "'python -m leaderboard evaluate ... --json FILE'")
    meta = payload.get("run") or {}
    return {**meta, **{k: v for k, v in payload.items() if k != "run"}}


def _run_options(run: Mapping[str, Any], options: EvalOptions) -> EvalOptions:
    official_steps = fdi_gym.SPECS[run["env_id"]].episode_steps
    steps = int(run["episode_steps"])
    return dataclasses.replace(
        options, split=run["split"], suite=run.get("suite", "drawn"),
        n_episodes=int(run["n_episodes"]),
        episode_steps=None if steps == official_steps else steps,
        public_test=bool(run.get("public")), privileged=bool(run.get("privileged")),
        chunk_episodes=int(run.get("chunk_episodes") or options.chunk_episodes))


def _prepare_run(run: Mapping[str, Any], options: EvalOptions) -> PreparedRun:
    if run.get("status", "ok") != "ok" or not run.get("episodes"):
        raise ViewerError("the run failed or has no episode records: nothing to draw")
    if run["env_id"] not in fdi_gym.SPECS:
        raise ViewerError(f"unknown env {run['env_id']!r}; the suite's envs are "
                          f"{list(fdi_gym.SPECS)}")
    secret = run["split"] == "test" and not run.get("public")
    try:
        prepared = prepare(run["detector"], run["env_id"], _run_options(run, options))
    except SplitError as exc:
        if secret:
            raise ViewerError(
                "this run is on the test split's secret seeds: its records withhold the seeds, "
                "so its episodes cannot be re-simulated here. Where the secret is set "
                "(FDI_LEADERBOARD_SECRET or FDI_LEADERBOARD_SECRET_FILE: the maintainers) the "
                "viewer re-plans the split and draws them; the board's per-class view shows "
                f"this run's class terms and worst episodes from its records ({exc})") from None
        raise ViewerError(str(exc)) from None
    if prepared.plan.commitment != run["seed_commitment"]:
        raise ViewerError(
            "the re-planned split is not the run's (seed commitment "
            f"{prepared.plan.commitment[:16]}... here, {run['seed_commitment'][:16]}... in the "
            "run)" + (": a different test secret is set" if secret else
                      ": the run comes from another version of fdi-gym's splits"))
    if prepared.submission.sha256 != run["submission_sha256"]:
        raise ViewerError(f"the detector {run['detector']!r} is not the run's any more (its "
                          "SHA-256 differs): the decisions would not be the run's")
    return prepared


def view_run(run: Mapping[str, Any], out: str | Path, options: EvalOptions | None = None
             ) -> tuple[list[Episode], list[str]]:
    """Draw the run's per-class picture at ``out``; returns its episodes and notes (an
    episode whose recomputed term differs from the run's record)."""
    options = options or EvalOptions(progress=False)
    prepared = _prepare_run(run, options)
    worst = worst_episodes(run["episodes"])
    planned = {e.index: e for e in prepared.plan.episodes}
    chosen = [planned[record["index"]] for record in worst.values()]
    actions = decisions_on(prepared, [(e.index, e.seed, e.scenario) for e in chosen])
    public = run.get("public") or run["split"] == "dev"
    episodes, notes = [], []
    for planned_episode, record, row in zip(chosen, worst.values(), actions, strict=True):
        episode = _episode(prepared, planned_episode.index,
                           planned_episode.seed if public else None, planned_episode.scenario,
                           row, run.get("name") or run["detector"], planned_episode.seed)
        episodes.append(episode)
        key = RANKING_METRIC.record_key
        again, recorded = episode.values[key], record[key]
        if not (math.isclose(again, recorded, abs_tol=1e-12)
                or (math.isnan(again) and recorded is None)):
            notes.append(f"episode {record['index']} (class {record['fault_class']}): term "
                         f"{again:+.4f} now, {recorded:+.4f} in the run -- the detector's "
                         "decisions depend on its batch or are not deterministic")
    source = f"run {run['id']}" if run.get("id") is not None else "run"
    secret = "" if public else "   SECRET SPLIT: for the maintainers, do not publish"
    title = [f"{run.get('name') or run['detector']} on {run['env_id']} / {run['split']} "
             f"[{run.get('suite', 'drawn')}]: the worst-scored episode of each class{secret}",
             f"{source}, {run['n_episodes']} episodes, seed commitment "
             f"{run['seed_commitment'][:16]}...; decisions re-run now (tier {prepared.tier})"
             + ("" if not notes else f"; {len(notes)} episode(s) differ from the run")]
    per_class_png(episodes, title, out)
    return episodes, notes
