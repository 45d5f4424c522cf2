"""The evaluator's public names in one module: :func:`evaluate` (one run, programmatically),
the options, the preparation, the chunk runners and the run records.

The evaluator owns the envs, seeds and ground truth, steps episodes in lockstep and asks a
sandboxed detector process for one decision per episode and step. Its parts, lowest first
(``docs/architecture.md``; ``tests/test_layering.py`` enforces the order):

- :mod:`leaderboard.records`: the typed records (options, chunk tasks and results, the
  prepared run, the run record), the privileged tier and the scoring version;
- :mod:`leaderboard.chunk`: the chunk runners, sandboxed (:func:`run_chunk`) and privileged
  in process (:func:`run_privileged_chunk`), behind :func:`leaderboard.chunk.run_task`;
- :mod:`leaderboard.results`: chunk results become the run record (:func:`finish_run`);
- :mod:`leaderboard.prepare`: a plan becomes tasks (:func:`prepare`);
- :mod:`leaderboard.engine`: where and in which order the chunks run; :func:`evaluate`.

This module re-exports them (it defines nothing) and sits on top, beside the command line
and the viewer: no leaderboard module imports it.

A *privileged* reference (trusted code from ``leaderboard/references.py``, never a submission)
runs in the evaluator's process instead, without a sandbox, and its factory also receives the
true plant parameters of every episode (:func:`run_privileged_chunk`); its runs are recorded
with the isolation tier ``privileged`` and shown as the board's ceiling, never ranked.
"""

from __future__ import annotations

from leaderboard.chunk import (
    LIMIT_EPISODES,
    child_command,
    episode_parameters,
    next_observations,
    official_env_ids,
    run_chunk,
    run_privileged_chunk,
    run_task,
    start_episodes,
    time_scale,
)
from leaderboard.engine import evaluate
from leaderboard.prepare import (
    STORE_ADVICE,
    chunk_sizes,
    hidden_paths,
    hidden_reasons,
    prepare,
    resolve_submission,
)
from leaderboard.records import (
    PRIVILEGED_TIER,
    SCORING_VERSION,
    ChunkResult,
    ChunkTask,
    ChunkTiming,
    EvalOptions,
    EvaluationError,
    PreparedRun,
    RunRecord,
)
from leaderboard.results import (
    REPO_ROOT,
    default_name,
    episode_records,
    failure_message,
    finish_run,
    git_commit,
    package_versions,
    record_keys,
    summary,
    to_json,
)

__all__ = [
    "LIMIT_EPISODES",
    "PRIVILEGED_TIER",
    "REPO_ROOT",
    "SCORING_VERSION",
    "STORE_ADVICE",
    "ChunkResult",
    "ChunkTask",
    "ChunkTiming",
    "EvalOptions",
    "EvaluationError",
    "PreparedRun",
    "RunRecord",
    "child_command",
    "chunk_sizes",
    "default_name",
    "episode_parameters",
    "episode_records",
    "evaluate",
    "failure_message",
    "finish_run",
    "git_commit",
    "hidden_paths",
    "hidden_reasons",
    "next_observations",
    "official_env_ids",
    "package_versions",
    "prepare",
    "record_keys",
    "resolve_submission",
    "run_chunk",
    "run_privileged_chunk",
    "run_task",
    "start_episodes",
    "summary",
    "time_scale",
    "to_json",
]
