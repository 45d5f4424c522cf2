"""A run's chunk results become its run record: the metadata, the per-episode records in
episode-index order, the aggregates (:func:`finish_run`), and the text forms of a record
(:func:`summary`, :func:`to_json`).

The chunks' actions are put back by episode index, so the records and scores do not depend on
the batch rows, the chunking's schedule or the backend.
"""

from __future__ import annotations

import contextlib
import datetime
import functools
import importlib.metadata
import json
import math
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, cast

import numpy as np

from fdi_gym.benchmark.splits import SplitPlan
from fdi_gym.metrics import METRICS, Decisions, episode_values, summarise_values
from leaderboard.records import (
    PRIVILEGED_TIER,
    SCORING_VERSION,
    ChunkResult,
    PreparedRun,
    RunRecord,
)
from leaderboard.sandbox import TIERS
from leaderboard.specs import SubmissionSpec
from leaderboard.untrusted import MESSAGE_LIMIT, check_name, one_line, terminal_text

__all__ = [
    "REPO_ROOT",
    "default_name",
    "episode_records",
    "failure_message",
    "finish_run",
    "git_commit",
    "package_versions",
    "record_keys",
    "summary",
    "to_json",
    "truth",
    "utc_now",
    "weakest_tier",
]

REPO_ROOT = Path(__file__).resolve().parent.parent


# -- metadata ---------------------------------------------------------------------------------
@functools.lru_cache(maxsize=1)
def _package_versions() -> tuple[tuple[str, str], ...]:
    versions = {"python": sys.version.split()[0]}
    for name in ("fdi-gym", "numpy", "gymnasium", "torch", "stable-baselines3"):
        with contextlib.suppress(importlib.metadata.PackageNotFoundError):
            versions[name] = importlib.metadata.version(name)
    return tuple(versions.items())


def package_versions() -> dict[str, str]:
    """Versions of Python and the packages a run's numbers depend on (read once per
    process: they cannot change under a running evaluator)."""
    return dict(_package_versions())


@functools.lru_cache(maxsize=1)
def git_commit() -> str:
    """The repository's commit (``+dirty`` with uncommitted changes), asked once per process:
    the code of a running evaluator is the code it imported."""
    try:
        head = subprocess.run(
            ["git", "-C", str(REPO_ROOT), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        )
        dirty = subprocess.run(
            ["git", "-C", str(REPO_ROOT), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


def utc_now() -> str:
    """Now, UTC, ISO 8601 to the second (a run's ``started_at`` and ``finished_at``)."""
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def default_name(submission: SubmissionSpec) -> str:
    """Row name when none is given: the factory name, or the model file's stem."""
    return submission.factory or Path(submission.source).stem


def weakest_tier(tiers: set[str]) -> str:
    """The weakest of ``tiers`` (privileged counts as the strongest: it is trusted code)."""
    order = [PRIVILEGED_TIER, *TIERS]
    return max(tiers, key=order.index)


# -- the records --------------------------------------------------------------------------------
def _finite(value: float | None) -> float | None:
    return (
        None if value is None or (isinstance(value, float) and math.isnan(value)) else float(value)
    )


def _record_value(key: str, value: float) -> Any:
    if key == "detected":  # a flag for faulty episodes, undefined for fault-free ones
        return None if math.isnan(value) else bool(value)
    return _finite(value)


def episode_records(
    plan: SplitPlan,
    actions: np.ndarray,
    values: dict[str, np.ndarray],
    class_names: tuple[str, ...],
) -> list[dict[str, Any]]:
    """One JSON record per episode, in episode-index order (``actions`` and ``values`` are
    indexed by episode): ground truth, the first alarm, and every metric's per-episode value
    under its ``record_key`` (steps count decisions from 0; None where undefined)."""
    records = []
    alarm = actions != 0
    for episode in plan.episodes:
        row = episode.index
        fault = int(episode.scenario.fault_class)
        record = {
            "index": episode.index,
            "seed": episode.seed if plan.public else None,
            "scenario": episode.scenario.name,
            "fault_class": fault,
            "fault_name": class_names[fault],
            "onset_step": int(episode.scenario.onset_step) if fault else None,
            "magnitude": float(episode.scenario.magnitude),
            "first_alarm_step": int(np.argmax(alarm[row])) if alarm[row].any() else None,
        }
        for key, column in values.items():
            record[key] = _record_value(key, float(column[row]))
        records.append(record)
    return records


def record_keys() -> list[str]:
    """The per-episode metric fields of a record, in registry order (no duplicates)."""
    return list(dict.fromkeys(m.record_key for m in METRICS))


def truth(plan: SplitPlan) -> tuple[np.ndarray, np.ndarray]:
    """``(fault_class, onset_step)`` per episode, in index order (onset -1 if fault-free)."""
    fault_class = np.array([e.scenario.fault_class for e in plan.episodes], dtype=np.int64)
    onset = np.array([e.scenario.truth_onset_step for e in plan.episodes], dtype=np.int64)
    return fault_class, onset


def failure_message(where: str, result: ChunkResult) -> str:
    """The stored message of a failed chunk (``where``: which chunk): one sanitised line (the
    detector wrote part of it), what failed first, then the end of the detector's stderr, at
    most :data:`leaderboard.untrusted.MESSAGE_LIMIT` characters."""
    head = one_line(f"{where}: {result.error}", MESSAGE_LIMIT * 2 // 3)
    room = MESSAGE_LIMIT - len(head) - len(" -- detector stderr: ...")
    tail = result.stderr
    if tail and room > 0:
        head += " -- detector stderr: " + (tail if len(tail) <= room else "..." + tail[-room:])
    return head


# -- the run record -----------------------------------------------------------------------------
def _run_tier(prepared: PreparedRun, results: Sequence[ChunkResult]) -> tuple[str, str]:
    """The recorded tier and its note: the prepared one, or, when each worker chose (a
    backend of other machines), the weakest the chunks ran in."""
    chunk_tiers = {r.tier for r in results if r.tier is not None and r.tier}
    if not chunk_tiers:
        return prepared.tier, prepared.tier_note
    note = (
        "chosen per worker"
        if len(chunk_tiers) == 1
        else f"chosen per worker; chunks ran in {sorted(chunk_tiers)}, the weakest is recorded"
    )
    return weakest_tier(chunk_tiers), note


def _metadata(
    prepared: PreparedRun,
    name: str,
    results: Sequence[ChunkResult],
    wall_s: float,
    jobs: int,
    backend: str,
) -> dict[str, Any]:
    """The record's keys up to ``timing``, in their stored order."""
    submission, plan, zone = prepared.submission, prepared.plan, prepared.zone
    tier, tier_note = _run_tier(prepared, results)
    return {
        "env_id": prepared.env_id,
        "env_version": prepared.env_id.rsplit("-", 1)[-1],
        "split": plan.split,
        "suite": plan.suite,
        "detector": submission.text,
        "name": name,
        "submission_kind": submission.kind,
        "submission_sha256": submission.sha256,
        "n_episodes": len(plan.episodes),
        "episode_steps": prepared.steps,
        "benchmark_zone": [zone.t_on, zone.t_hor],
        "official": plan.official,
        "public": plan.public,
        "seed_commitment": plan.commitment,
        "isolation_tier": tier,
        "isolation_note": tier_note,
        "privileged": tier == PRIVILEGED_TIER,
        "scoring": {
            "version": SCORING_VERSION,
            "detection_window_steps": prepared.detection_window_steps[0],
            "class_window_steps": list(prepared.detection_window_steps),
            "ranking_metric": METRICS[0].name,
        },
        "limits": dict(prepared.tasks[0].limits),
        "versions": package_versions(),
        "git_commit": git_commit(),
        "started_at": prepared.started_at,
        "finished_at": utc_now(),
        "backend": backend,
        "jobs": jobs,
        "chunk_episodes": prepared.chunk_episodes,
        "timing": {
            "wall_s": wall_s,
            "detector_s": sum(r.timing.detector_s for r in results),
            "simulation_s": sum(r.timing.simulation_s for r in results),
            "load_s": sum(r.timing.load_s for r in results),
            "batch_steps": sum(r.timing.steps for r in results),
        },
    }


def _episode_actions(prepared: PreparedRun, results: Sequence[ChunkResult]) -> np.ndarray:
    """The chunks' actions, rows back to episode indices: ``int16 (n_episodes, steps)``."""
    actions = np.zeros((len(prepared.plan.episodes), prepared.steps), dtype=np.int16)
    for task, result in zip(prepared.tasks, results, strict=True):
        assert result.actions is not None  # (only called when no chunk failed)
        actions[[index for index, _, _ in task.episodes]] = result.actions
    return actions


def finish_run(
    prepared: PreparedRun,
    name: str | None,
    results: Sequence[ChunkResult],
    wall_s: float,
    jobs: int,
    backend: str = "local",
) -> RunRecord:
    """The run record of ``prepared`` from its chunks' ``results`` (in chunk order): the
    metadata, then either the first failed chunk's message or the records and aggregates
    (episodes in index order). ``wall_s``: from the start of the command's schedule to the
    run's last chunk; ``jobs``: the workers that served the schedule."""
    row_name = check_name(default_name(prepared.submission) if name is None else name)
    run = _metadata(prepared, row_name, results, wall_s, jobs, backend)
    errors = [i for i, r in enumerate(results) if r.error is not None]
    if errors:
        i = errors[0]
        where = (
            f"chunk {i + 1} of {len(prepared.tasks)} ({len(prepared.tasks[i].episodes)} episodes)"
        )
        run.update(
            status="failed", episodes=[], aggregate=None, message=failure_message(where, results[i])
        )
        return cast(RunRecord, run)
    actions = _episode_actions(prepared, results)
    plan = prepared.plan
    fault_class, onset = truth(plan)
    values = episode_values(
        Decisions(actions, fault_class, onset, prepared.zone, prepared.detection_window_steps)
    )
    run.update(
        status="ok",
        message="",
        episodes=episode_records(plan, actions, values, prepared.env.catalogue.class_names),
        aggregate=summarise_values(values, fault_class),
    )
    return cast(RunRecord, run)


# -- text -------------------------------------------------------------------------------------
def _fmt(value: Any, spec: str = ".3f") -> str:
    return "-" if value is None else format(value, spec)


def summary(run: RunRecord | dict[str, Any]) -> str:
    """A one-screen text summary of a run."""
    lines = [
        f"{run['name']} ({run['detector']}) on {run['env_id']} / {run['split']}"
        f" [{run['suite']}], {run['n_episodes']} episodes x {run['episode_steps']} steps,"
        f" isolation tier: {run['isolation_tier']}"
        + ("" if run["official"] else "  (NOT OFFICIAL)")
        + ("  (public seeds)" if run["split"] == "test" and run["public"] else "")
    ]
    if run["status"] != "ok":
        lines.append(f"FAILED: {run['message']}")
        return terminal_text("\n".join(lines))  # names, spec and message are untrusted
    aggregate = run["aggregate"]
    assert aggregate is not None
    macro = aggregate["macro"]
    fmt = _fmt
    lines.append(
        f"isolation score {fmt(macro['isolation_score'])} (ranking)   detection score "
        f"{fmt(macro['detection_score'])}   fault-free episodes alarmed "
        f"{fmt(macro['fault_free_alarm_share'], '.2f')}   false alarms/1000 fault-free steps "
        f"{fmt(macro['false_alarms_per_1000_steps'], '.2f')}"
    )
    lines.append(
        f"r_fd {fmt(macro['r_fd'])}   r_td {fmt(macro['r_td'])}   detected "
        f"{fmt(macro['detected_share'], '.2f')}   median t_dt {fmt(macro['t_dt_median'], '.0f')}"
        f" steps   window W = {run['scoring']['detection_window_steps']} steps   wall "
        f"{run['timing']['wall_s']:.1f} s"
    )
    lines.append(
        f"{'class':<22}{'n':>4}{'term':>8}{'I':>6}{'r_fd':>7}{'r_td':>7}{'det':>6}"
        f"{'t_dt':>7}{'iso_acc':>8}"
    )
    names = {r["fault_class"]: r["fault_name"] for r in run["episodes"]}
    for key, entry in aggregate["per_class"].items():
        lines.append(
            f"{key + ' ' + names.get(int(key), ''):<22.22}{entry['n_episodes']:>4}"
            f"{fmt(entry['isolation_score']):>8}{fmt(entry['isolation_credit'], '.2f'):>6}"
            f"{fmt(entry['r_fd'], '.2f'):>7}{fmt(entry['r_td'], '.2f'):>7}"
            f"{fmt(entry['detected_share'], '.2f'):>6}{fmt(entry['t_dt_median'], '.0f'):>7}"
            f"{fmt(entry['isolation_accuracy'], '.2f'):>8}"
        )
    return terminal_text("\n".join(lines))


def to_json(run: RunRecord | dict[str, Any]) -> str:
    """The run record as JSON (no NaN: undefined values are null)."""
    return json.dumps(run, indent=1, sort_keys=False, allow_nan=False)
