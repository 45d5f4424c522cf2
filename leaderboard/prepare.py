"""A plan becomes tasks: a run's spec resolved, its split planned and cut, in the plan's keyed
row order, into the chunk tasks of :mod:`leaderboard.chunk` (:func:`prepare`).

Episodes run in chunks of at most ``CHUNK_EPISODES`` (one batch per chunk, one detector
process per chunk; a split is cut into the fewest such chunks, of equal sizes up to one
episode; every official split is a multiple of it, so all its batches have exactly that
shape). Episodes enter batch rows in the plan's keyed ``row_order`` and results are mapped
back to episode indices (:mod:`leaderboard.results`), so records and scores are in index order
and do not depend on the rows. The chunking depends on the episode count only, never on the
number of parallel jobs, so a parallel run computes exactly what a serial run computes (each
chunk is the same batch either way).

Here too: what no detector may see (:func:`hidden_paths`: the secret, every store location),
and a spec resolved as the detector process will load it (:func:`resolve_submission`).
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any

import fdi_gym
from fdi_gym.benchmark.splits import (
    CHUNK_EPISODES,
    SECRET_FILE_ENV,
    SplitPlan,
    plan_split,
    secret_paths,
)
from fdi_gym.metrics import BenchmarkZone
from fdi_gym.metrics.score import blind_policy_bound, check_detection_window
from leaderboard.chunk import make_env
from leaderboard.records import (
    PRIVILEGED_TIER,
    ChunkTask,
    EpisodeTask,
    EvalOptions,
    EvaluationError,
    PreparedRun,
)
from leaderboard.results import truth, utc_now
from leaderboard.sandbox import TIERS, cover_conflict, detector_paths, strongest_tier
from leaderboard.specs import SubmissionSpec, resolve_spec
from leaderboard.store import COMPANION_SUFFIXES, DEFAULT_STORE_ENV, default_store_path

__all__ = [
    "STORE_ADVICE",
    "chunk_sizes",
    "hidden_paths",
    "hidden_reasons",
    "plan_env",
    "prepare",
    "resolve_submission",
]


def chunk_sizes(n_episodes: int, chunk_episodes: int) -> list[int]:
    """Sizes of the fewest chunks of at most ``chunk_episodes`` that hold ``n_episodes``, as
    equal as possible (larger first): balanced chunks keep parallel jobs equally busy."""
    n_chunks = -(-n_episodes // chunk_episodes)
    small, extra = divmod(n_episodes, n_chunks) if n_chunks else (0, 0)
    return [small + (i < extra) for i in range(n_chunks)]


def plan_env(
    env_id: str, options: EvalOptions
) -> tuple[Any, SplitPlan, int, BenchmarkZone, tuple[int, ...]]:
    """The env, its split's plan, the episode length, the scored zone and the class windows
    of a run of ``options`` on ``env_id`` (shorter episodes make the plan not official)."""
    env = make_env(env_id)
    catalogue = env.catalogue
    official_steps = fdi_gym.spec_of(env_id).episode_steps
    steps = official_steps if options.episode_steps is None else int(options.episode_steps)
    zone = env.benchmark_zone
    window = env.class_window_steps
    if steps != official_steps:
        first, last = catalogue.onset_range
        if not first < steps:
            raise EvaluationError(
                f"episode_steps={steps} is too short for {env_id}: onsets start at step {first}"
            )
        catalogue = dataclasses.replace(catalogue, onset_range=(first, min(last, steps - 1)))
        zone = BenchmarkZone(t_on=min(zone.t_on, first), t_hor=steps - 1)
    else:
        try:
            check_detection_window(catalogue.onset_range, zone, window, env_id)
        except ValueError as exc:
            raise EvaluationError(str(exc)) from None
    plan = plan_split(
        env_id,
        catalogue,
        options.split,
        suite=options.suite,
        n_episodes=options.n_episodes,
        public_test=options.public_test,
        paper_scenarios=env.plant_spec.paper_scenarios or None,
    )
    for episode in plan.episodes:
        scenario = episode.scenario
        if scenario.fault_class and not zone.t_on <= scenario.onset_step <= zone.t_hor:
            raise EvaluationError(
                f"scenario {scenario.name!r} has its onset outside the scored zone "
                f"[{zone.t_on}, {zone.t_hor}] of {steps}-step episodes"
            )
    if steps != official_steps or int(options.chunk_episodes) != CHUNK_EPISODES:
        plan = dataclasses.replace(plan, official=False)
    if plan.official:
        # The promise "no observation-ignoring policy scores above 0" on this very split.
        bound = blind_policy_bound(*truth(plan), zone, window)
        if bound.isolation_score > 0:
            raise EvaluationError(
                f"{env_id}/{plan.split}: an observation-ignoring policy would score "
                f"{bound.isolation_score:.6f} > 0 on this split (its onsets cluster); choose "
                "another secret"
            )
    return env, plan, steps, zone, window


def hidden_paths(store_path: str | os.PathLike[str] | None) -> tuple[list[str], list[str]]:
    """``(files, directories)`` no detector may see: the test secret file, and every store
    location (the given one, ``$FDI_LEADERBOARD_STORE``, the default under the home
    directory) with its companion files (journal, WAL) and its directory -- covering the
    directory also hides a journal created after the detector started."""
    stores = {
        str(default_store_path()),
        str(Path.home() / ".local" / "share" / "fdi-gym" / "leaderboard.sqlite"),
    }
    if store_path:
        stores.add(str(store_path))
    files = [os.path.realpath(p) for p in secret_paths()]
    directories = []
    for store in sorted(stores):
        real = os.path.realpath(store)
        files += [real + suffix for suffix in ("", *COMPANION_SUFFIXES)]
        directories.append(os.path.dirname(real))
    return files, directories


#: What to do about a store whose folder holds detector code (every refusal of that says it).
STORE_ADVICE = (
    "put the store in a folder of its own, e.g. ~/.local/share/fdi-gym/ (the "
    "default, ~/.local/share/fdi-gym/leaderboard.sqlite) or a new empty folder "
    "({option}NEW_FOLDER/runs.sqlite)"
)


def hidden_reasons(store_path: str | os.PathLike[str] | None) -> dict[str, str]:
    """:func:`hidden_paths`, each mapped to why it is hidden and what to do: what a refused
    spec's message says (a store's folder is hidden whole, so a detector file or a package
    in it cannot be read; the usual cause is ``--store NAME`` in the detector's own folder or
    ``$FDI_LEADERBOARD_STORE`` next to the checkout)."""
    given = os.path.realpath(store_path) if store_path else None
    from_env = os.environ.get(DEFAULT_STORE_ENV)
    reasons = {
        os.path.realpath(path): f"it is the test-split secret (${SECRET_FILE_ENV})"
        for path in secret_paths()
    }
    for store in sorted(
        {
            str(default_store_path()),
            str(store_path or ""),
            str(Path.home() / ".local" / "share" / "fdi-gym" / "leaderboard.sqlite"),
        }
        - {""}
    ):
        real = os.path.realpath(store)
        source = (
            "--store"
            if real == given
            else f"${DEFAULT_STORE_ENV}"
            if from_env and real == os.path.realpath(from_env)
            else "the default store"
        )
        for suffix in ("", *COMPANION_SUFFIXES):
            reasons.setdefault(
                real + suffix, f"it is the run store {store} ({source}) or one of its journal files"
            )
        reasons.setdefault(
            os.path.dirname(real),
            (
                f"it is in {os.path.dirname(real)}, the folder of the run store {store} "
                f"({source}); "
                "a store's whole folder is hidden from detectors (its journal appears there during "
                "a run), so no detector file or package may share it: "
                + STORE_ADVICE.format(
                    option=f"{DEFAULT_STORE_ENV}=" if source.startswith("$") else "--store "
                )
            ),
        )
    return reasons


def resolve_submission(spec: str, store_path: str | os.PathLike[str] | None) -> SubmissionSpec:
    """``spec`` resolved as the detector process will load it: no file in a hidden location
    (:func:`hidden_paths`, refused with :func:`hidden_reasons`), module specs looked up on the
    detector interpreter's sys.path."""
    files, directories = hidden_paths(store_path)
    reasons = hidden_reasons(store_path)
    hidden = {
        path: reasons.get(os.path.realpath(path), "a location hidden from detectors")
        for path in [*files, *directories]
    }
    return resolve_spec(spec, hidden=hidden, search_path=detector_paths()["sys_path"])


def prepare(spec: str | SubmissionSpec, env_id: str, options: EvalOptions) -> PreparedRun:
    """Resolve the spec, plan the split and cut it, in the plan's row order, into chunk tasks
    for :func:`leaderboard.chunk.run_task` (bad requests raise
    :class:`~leaderboard.records.EvaluationError`)."""
    submission = (
        spec if isinstance(spec, SubmissionSpec) else resolve_submission(spec, options.store_path)
    )
    env, plan, steps, zone, window = plan_env(env_id, options)
    if options.privileged:
        if submission.kind not in ("file", "module"):
            raise EvaluationError(
                f"a privileged reference must be a factory spec (file.py:factory or "
                f"module:factory), got a {submission.kind} spec: {submission.text}"
            )
        tier, tier_note = PRIVILEGED_TIER, "trusted reference, in process, given the true plant"
    elif options.tier is None:
        tier, tier_note = strongest_tier()
    elif options.tier in TIERS:
        tier, tier_note = options.tier, "requested"
    else:
        raise EvaluationError(f"unknown isolation tier {options.tier!r}; allowed: {TIERS}")
    hide_files, hide_dirs = hidden_paths(options.store_path)
    if options.store_path and tier == "namespaces":
        directory = os.path.dirname(os.path.realpath(options.store_path))
        conflict = cover_conflict(directory, detector_paths()["keep"])
        if conflict:
            raise EvaluationError(
                f"the store's directory {directory} cannot be hidden from the detector: "
                f"{conflict}; {STORE_ADVICE.format(option='--store ')}"
            )
    episodes: list[EpisodeTask] = [
        (e.index, e.seed, e.scenario) for e in (plan.episodes[index] for index in plan.row_order)
    ]
    size = int(options.chunk_episodes)
    if size < 1:
        raise EvaluationError(f"chunk_episodes must be >= 1, got {options.chunk_episodes!r}")
    if not episodes:
        raise EvaluationError(f"{env_id}/{plan.split}: no episodes to run")
    limits = options.limits.as_dict()
    tasks, first = [], 0
    for chunk in chunk_sizes(len(episodes), size):
        tasks.append(
            ChunkTask(
                env_id=env_id,
                episode_steps=steps,
                kind=submission.kind,
                spec_text=submission.text,
                module=submission.module,
                factory=submission.factory,
                source=submission.source,
                blob=submission.blob,
                submission_sha256=submission.sha256,
                tier=tier,
                hide_files=hide_files,
                hide_dirs=hide_dirs,
                limits=limits,
                episodes=episodes[first : first + chunk],
            )
        )
        first += chunk
    return PreparedRun(
        submission,
        env_id,
        env,
        plan,
        steps,
        zone,
        window,
        tier,
        tier_note,
        tasks,
        None if options.privileged else options.tier,
        size,
        utc_now(),
    )
