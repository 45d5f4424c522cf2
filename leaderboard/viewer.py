"""The episode viewer: a detector's decisions on chosen episodes, drawn by :mod:`fdi_gym.viz`.

    python -m leaderboard view --env ENV_ID --scenario NAME --seed S --detector SPEC \\
        --out episode.png [--html episode.html]
    python -m leaderboard view --run run.json --out per-class.png     # evaluate --json output
    python -m leaderboard view --run 17 [--store PATH] --out per-class.png   # a stored run

Why the command is the leaderboard's. A detector spec is untrusted here too, so its decisions
come from the evaluator's own path: :func:`leaderboard.prepare.prepare` resolves the spec,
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

What is re-run, and how trusted, is the operator's command's, not the run's. A run file
(``evaluate --json``) is the submitter's and a stored run is data, so the viewer takes from a
run only what to re-plan (env, split, suite, episode count and length: then checked against
its seed commitment and SHA-256); the isolation tier, the limits and the store to hide come
from the command, and privilege (in process, unsandboxed, the true plant) only from
``leaderboard/references.py`` (:func:`trusted_privilege`): a run that claims it without the
table backing its detector spec is refused (issue 21, attack 2).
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
from leaderboard.chunk import run_task
from leaderboard.prepare import prepare
from leaderboard.records import PRIVILEGED_TIER, EvalOptions, PreparedRun
from leaderboard.references import privileged_reference, reference_source, references_for
from leaderboard.results import failure_message
from leaderboard.untrusted import one_line


class ViewerError(ValueError):
    """A request the viewer cannot draw (the message says why and what would work)."""


def decisions_on(
    prepared: PreparedRun, episodes: Sequence[tuple[int, int, Scenario]]
) -> np.ndarray:
    """The prepared detector's decisions ``(len(episodes), steps)`` on ``episodes``
    (``(index, seed, scenario)``, one batch, in that order), through the evaluator's chunk
    runner: the sandboxed detector process (in process only for a reference that
    ``leaderboard/references.py`` marks privileged: :func:`trusted_privilege`)."""
    task = dataclasses.replace(
        prepared.tasks[0], episodes=[(index, seed, scenario) for index, seed, scenario in episodes]
    )
    result = run_task(task)
    if result.error is not None:  # the evaluator's own message: sanitised, stderr tail
        raise ViewerError(failure_message("the detector failed", result))
    return np.asarray(result.actions, dtype=np.int64)


def _episode(
    prepared: PreparedRun,
    index: int | None,
    seed: int | None,
    scenario: Scenario,
    actions: np.ndarray,
    detector: str,
    simulate_seed: int,
) -> Episode:
    return Episode(
        env_id=prepared.env_id,
        scenario=scenario.name,
        fault_class=int(scenario.fault_class),
        onset_step=int(scenario.truth_onset_step),
        magnitude=float(scenario.magnitude),
        samples=simulate(prepared.env_id, scenario, simulate_seed, prepared.steps),
        decisions=actions,
        zone=prepared.zone,
        detection_window_steps=prepared.detection_window_steps,
        seed=seed,
        index=index,
        detector=detector,
    )


def view_episode(
    spec: str,
    env_id: str,
    scenario: str,
    seed: int,
    out: str | Path,
    html: str | Path | None = None,
    options: EvalOptions | None = None,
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
    if chosen.fault_class and not (prepared.zone.t_on <= chosen.onset_step <= prepared.zone.t_hor):
        raise ViewerError(
            f"scenario {scenario!r} has its onset {chosen.onset_step} outside the "
            f"scored zone [{prepared.zone.t_on}, {prepared.zone.t_hor}]"
        )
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
        raise ViewerError(
            f"cannot read the run {text!r}: {exc} (give a file written by "
            "'python -m leaderboard evaluate ... --json FILE' or a run id of "
            "the store)"
        ) from None
    if not isinstance(payload, dict) or "episodes" not in payload:
        raise ViewerError(
            f"{text}: not a run (no 'episodes'); expected the output of "
            "'python -m leaderboard evaluate ... --json FILE'"
        )
    meta = payload.get("run") or {}
    return {**meta, **{k: v for k, v in payload.items() if k != "run"}}


def _whole_number(run: Mapping[str, Any], key: str, default: Any = None) -> int:
    """``run[key]`` as an int >= 1, ``default`` where it is absent or null (older run files);
    a run file is data: a clear error, not a traceback."""
    value = run.get(key)
    if value is None:
        value = default
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ViewerError(
            f"the run's {key!r} is {one_line(repr(value), 80)}: expected an "
            "int >= 1, as 'python -m leaderboard evaluate ... --json FILE' writes"
        )
    return value


def claims_privilege(run: Mapping[str, Any]) -> bool:
    """Whether ``run`` says it ran privileged (its flag, its tier, or either in the nested
    ``run`` metadata of a stored run). A claim only: see :func:`trusted_privilege`."""
    nested = run.get("run")
    meta: Mapping[str, Any] = nested if isinstance(nested, Mapping) else {}
    return any(
        bool(m.get("privileged")) or m.get("isolation_tier") == PRIVILEGED_TIER for m in (run, meta)
    )


def trusted_privilege(run: Mapping[str, Any]) -> bool:
    """Whether the viewer runs ``run``'s detector again as a privileged reference: in this
    process, unsandboxed, given the true plant (:func:`leaderboard.chunk.
    run_privileged_chunk`).

    Only when the run says it was privileged AND ``leaderboard/references.py`` registers its
    detector spec as a privileged reference for its env: a run file (``evaluate --json``) is
    the submitter's, and a stored run is data, so neither can grant privilege (issue 21,
    attack 2: a submitter's own run file with ``privileged`` flipped had its factory run as
    root in the operator's process). A claim the table does not back is refused, naming
    both; a run that does not claim privilege is re-run sandboxed, whatever its spec (asking
    for less trust is always safe)."""
    if not claims_privilege(run):
        return False
    reference = privileged_reference(str(run["detector"]), str(run["env_id"]))
    if reference is None:
        registered = [r.spec for r in references_for(str(run["env_id"]), privileged=True)]
        raise ViewerError(
            f"the run says it ran privileged (in process, unsandboxed), but its detector "
            f"{one_line(repr(run['detector']), 120)} is not a privileged reference of "
            f"leaderboard/references.py for {one_line(run['env_id'], 60)} (those are: "
            f"{registered or 'none'}). Privilege comes only from that table, never from a run "
            "file or the store: this run (its file or its stored row) was edited, or comes "
            "from another checkout; the viewer does not run it"
        )
    return True


def _run_options(run: Mapping[str, Any], options: EvalOptions) -> EvalOptions:
    """The options of the re-run: what to re-plan (split, suite, episodes, steps) from the
    run; everything that bounds or isolates the detector (tier, limits, store to hide) from
    the operator's command (``options``), never from the run, and privilege only from
    ``leaderboard/references.py`` (:func:`trusted_privilege`)."""
    official_steps = fdi_gym.spec_of(run["env_id"]).episode_steps
    steps = _whole_number(run, "episode_steps")
    return dataclasses.replace(
        options,
        split=run["split"],
        suite=run.get("suite", "drawn"),
        n_episodes=_whole_number(run, "n_episodes"),
        episode_steps=None if steps == official_steps else steps,
        public_test=bool(run.get("public")),
        privileged=trusted_privilege(run),
        chunk_episodes=_whole_number(run, "chunk_episodes", options.chunk_episodes),
    )


def _prepare_run(run: Mapping[str, Any], options: EvalOptions) -> PreparedRun:
    if run.get("status", "ok") != "ok" or not run.get("episodes"):
        raise ViewerError("the run failed or has no episode records: nothing to draw")
    if not isinstance(run["episodes"], list):
        raise ViewerError(
            "the run's 'episodes' is not a list of episode records, as "
            "'python -m leaderboard evaluate ... --json FILE' writes"
        )
    for key in ("detector", "env_id", "split", "seed_commitment", "submission_sha256"):
        if not isinstance(run.get(key), str):
            raise ViewerError(
                f"the run's {key!r} is {one_line(repr(run.get(key)), 80)}: "
                "expected a string, as 'python -m leaderboard evaluate ... "
                "--json FILE' writes"
            )
    if run.get("env_id") not in fdi_gym.SPECS and run.get("env_id") not in fdi_gym.PAPER_SPECS:
        raise ViewerError(
            f"unknown env {one_line(repr(run.get('env_id')), 80)}; the suite's "
            f"envs are {list(fdi_gym.SPECS)} and {list(fdi_gym.PAPER_SPECS)}"
        )
    secret = run["split"] == "test" and not run.get("public")
    run_options = _run_options(run, options)
    try:
        prepared = prepare(run["detector"], run["env_id"], run_options)
    except SplitError as exc:
        if secret:
            raise ViewerError(
                "this run is on the test split's secret seeds: its records withhold the seeds, "
                "so its episodes cannot be re-simulated here. Where the secret is set "
                "(FDI_LEADERBOARD_SECRET or FDI_LEADERBOARD_SECRET_FILE: the maintainers) the "
                "viewer re-plans the split and draws them; the board's per-class view shows "
                f"this run's class terms and worst episodes from its records ({exc})"
            ) from None
        raise ViewerError(str(exc)) from None
    if run_options.privileged:
        # A file-spec reference is the file references.py names (from the repository root),
        # not whatever a relative path means in the operator's working directory.
        reference = privileged_reference(str(run["detector"]), str(run["env_id"]))
        expected = reference_source(reference) if reference is not None else None
        if (
            reference is not None
            and expected is not None
            and Path(prepared.submission.source).resolve() != expected
        ):
            raise ViewerError(
                f"the privileged reference {reference.spec!r} resolves here to "
                f"{prepared.submission.source}, not to {expected} (the file "
                "leaderboard/references.py names): run the viewer from the repository root"
            )
    if prepared.plan.commitment != run["seed_commitment"]:
        raise ViewerError(
            "the re-planned split is not the run's (seed commitment "
            f"{prepared.plan.commitment[:16]}... here, {run['seed_commitment'][:16]}... in the "
            "run)"
            + (
                ": a different test secret is set"
                if secret
                else ": the run comes from another version of fdi-gym's splits"
            )
        )
    if prepared.submission.sha256 != run["submission_sha256"]:
        raise ViewerError(
            f"the detector {run['detector']!r} is not the run's any more (its "
            "SHA-256 differs): the decisions would not be the run's"
        )
    # Whether seeds may be shown (and the picture published) is the re-planned split's, not
    # the run's word: a secret split's run file with "public" flipped would otherwise draw
    # its seeds without the warning.
    if prepared.plan.split == "test" and not prepared.plan.public and run.get("public"):
        raise ViewerError(
            "the run says its test seeds are public, but its seed commitment is that of the "
            "secret test split: this run file was edited; the viewer does not draw it"
        )
    planned = {e.index for e in prepared.plan.episodes}
    unknown = [
        r.get("index") if isinstance(r, Mapping) else r
        for r in run["episodes"]
        if not isinstance(r, Mapping) or r.get("index") not in planned
    ]
    if unknown:
        raise ViewerError(
            f"the run's episode records name episodes its split does not have "
            f"({one_line(repr(unknown[:3]), 80)}; the split has indices 0.."
            f"{len(planned) - 1})"
        )
    return prepared


def view_run(
    run: Mapping[str, Any], out: str | Path, options: EvalOptions | None = None
) -> tuple[list[Episode], list[str]]:
    """Draw the run's per-class picture at ``out``; returns its episodes and notes (an
    episode whose recomputed term differs from the run's record)."""
    options = options or EvalOptions(progress=False)
    prepared = _prepare_run(run, options)
    try:
        worst = worst_episodes(run["episodes"])
    except (KeyError, TypeError, ValueError) as exc:  # a run file is data
        raise ViewerError(
            f"the run's episode records are not the evaluator's (each needs "
            f"'index', 'fault_class' and {RANKING_METRIC.record_key!r}): "
            f"{one_line(repr(exc), 120)}"
        ) from None
    planned = {e.index: e for e in prepared.plan.episodes}
    chosen = [planned[record["index"]] for record in worst.values()]
    actions = decisions_on(prepared, [(e.index, e.seed, e.scenario) for e in chosen])
    public = prepared.plan.public  # (the dev split's too)
    episodes, notes = [], []
    for planned_episode, record, row in zip(chosen, worst.values(), actions, strict=True):
        episode = _episode(
            prepared,
            planned_episode.index,
            planned_episode.seed if public else None,
            planned_episode.scenario,
            row,
            run.get("name") or run["detector"],
            planned_episode.seed,
        )
        episodes.append(episode)
        key = RANKING_METRIC.record_key
        again, recorded = episode.values[key], record[key]
        if not (
            math.isclose(again, recorded, abs_tol=1e-12) or (math.isnan(again) and recorded is None)
        ):
            notes.append(
                f"episode {record['index']} (class {record['fault_class']}): term "
                f"{again:+.4f} now, {recorded:+.4f} in the run -- the detector's "
                "decisions depend on its batch or are not deterministic"
            )
    source = f"run {run['id']}" if run.get("id") is not None else "run"
    secret = "" if public else "   SECRET SPLIT: for the maintainers, do not publish"
    title = [
        f"{run.get('name') or run['detector']} on {run['env_id']} / {run['split']} "
        f"[{run.get('suite', 'drawn')}]: the worst-scored episode of each class{secret}",
        f"{source}, {run['n_episodes']} episodes, seed commitment "
        f"{run['seed_commitment'][:16]}...; decisions re-run now (tier {prepared.tier})"
        + ("" if not notes else f"; {len(notes)} episode(s) differ from the run"),
    ]
    per_class_png(episodes, title, out)
    return episodes, notes
