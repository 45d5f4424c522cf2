"""The leaderboard's typed records: what a command asks for, what a chunk of episodes carries
to a worker and brings back, and the run record the store keeps.

This module is the bottom of the evaluator's layers (``docs/architecture.md``): the chunk
runners (:mod:`leaderboard.chunk`), the planning (:mod:`leaderboard.prepare`), the scoring of a
run (:mod:`leaderboard.results`), the schedule (:mod:`leaderboard.engine`), the store and the
board all import their records from here, and it imports none of them.

A :class:`ChunkTask` and a :class:`ChunkResult` cross process boundaries (local worker
processes, Ray tasks): both are frozen dataclasses of plain data, pickled whole. The run record
is the JSON document the store keeps and the board reads back; it stays a ``dict``
(:class:`RunRecord` names its keys for type checkers), so its bytes are what ``json.dumps``
makes of it, key order included.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, TypedDict

from fdi_gym.benchmark.splits import CHUNK_EPISODES
from fdi_gym.metrics.score import SCORING_VERSION
from leaderboard.sandbox import Limits

if TYPE_CHECKING:
    import numpy as np

    from fdi_gym.benchmark.splits import SplitPlan
    from fdi_gym.faults.catalogue import Scenario
    from fdi_gym.metrics import BenchmarkZone
    from leaderboard.specs import SubmissionSpec

__all__ = [
    "CHUNK_EPISODES",
    "PRIVILEGED_TIER",
    "SCORING_VERSION",
    "ChunkResult",
    "ChunkTask",
    "ChunkTiming",
    "EpisodeTask",
    "EvalOptions",
    "EvaluationError",
    "PreparedRun",
    "RunRecord",
]

#: Isolation tier recorded for privileged references (trusted, in-process).
PRIVILEGED_TIER = "privileged"

#: One episode of a chunk, as the evaluator runs it: ``(index, seed, scenario)`` (the index in
#: the split, the seed of its noise, the fault scenario).
EpisodeTask = tuple[int, int, "Scenario"]


class EvaluationError(ValueError):
    """Bad evaluation request (unknown env, episodes too short, ...)."""


@dataclass(frozen=True)
class EvalOptions:
    """How to evaluate.

    Attributes:
        split: ``"dev"`` or ``"test"``.
        suite: ``"drawn"`` (official), ``"named"`` or ``"paper"``.
        n_episodes: episodes to run (``None``: the split's official count).
        episode_steps: NOT OFFICIAL, for tests and quick looks: shorter episodes (onsets are
            then drawn in ``[first onset, episode_steps - 1]``). ``None``: the env's length.
        jobs: parallel chunks (``None``: the number of CPU cores).
        limits: resource limits of each detector process.
        tier: isolation tier (``None``: the strongest available).
        public_test: allow the test split without a secret (rows marked public).
        progress: show a progress bar on stderr.
        store_path: the store, hidden from the detector process.
        chunk_episodes: most episodes per batch (and per detector process); a split is cut
            into ``ceil(n / chunk_episodes)`` chunks of equal sizes (up to one episode).
            Results do not depend on ``jobs``; they depend on this only for detectors whose
            decision for one episode depends on the other episodes of the batch (the
            protocol forbids that). A run with another value than ``CHUNK_EPISODES`` is not
            official.
        privileged: TRUSTED CODE ONLY (the references marked privileged): run the factory in
            this process, without a sandbox, giving it the true plant parameters
            (:func:`leaderboard.chunk.run_privileged_chunk`); recorded with tier
            ``privileged``, never ranked.
    """

    split: str = "dev"
    suite: str = "drawn"
    n_episodes: int | None = None
    episode_steps: int | None = None
    jobs: int | None = None
    limits: Limits = field(default_factory=Limits)
    tier: str | None = None
    public_test: bool = False
    progress: bool = True
    store_path: str | None = None
    chunk_episodes: int = CHUNK_EPISODES
    privileged: bool = False


@dataclass(frozen=True)
class ChunkTask:
    """One chunk of a run: the episodes of one batch and everything a worker needs to run them
    against one detector process (:func:`leaderboard.chunk.run_task`).

    It carries the episodes' seeds and scenarios, never the test secret; a worker of another
    machine gets it pickled (:mod:`leaderboard.engine`).

    Attributes:
        env_id: the registered env.
        episode_steps: steps of every episode.
        kind: the submission's kind (``"file"``, ``"module"``, ``"sb3"``: see
            :class:`leaderboard.specs.SubmissionSpec`).
        spec_text: the spec as given.
        module: the module of a module spec (``""`` otherwise).
        factory: the factory's name (``""`` for a model file).
        source: the file the submission was read from (a worker of another machine looks a
            module spec up again: :func:`leaderboard.engine.worker_task`).
        blob: the submission's bytes (what the detector process executes or loads).
        submission_sha256: their SHA-256 (the submission's identity).
        tier: the isolation tier (``None``: the worker chooses, Ray only).
        hide_files: files no detector may see (:func:`leaderboard.prepare.hidden_paths`).
        hide_dirs: directories no detector may see.
        limits: :meth:`leaderboard.sandbox.Limits.as_dict` of the detector process's limits.
        episodes: the chunk's episodes in batch-row order.
    """

    env_id: str
    episode_steps: int
    kind: str
    spec_text: str
    module: str
    factory: str
    source: str
    blob: bytes
    submission_sha256: str
    tier: str | None
    hide_files: list[str]
    hide_dirs: list[str]
    limits: dict[str, Any]
    episodes: list[EpisodeTask]


@dataclass
class ChunkTiming:
    """Where a chunk's time went (seconds; filled in as the chunk runs).

    Attributes:
        detector_s: in the detector's ``predict`` (sandboxed: from sending a step to its
            reply).
        simulation_s: advancing the batch.
        load_s: starting and building the detector.
        steps: batch steps done.
    """

    detector_s: float = 0.0
    simulation_s: float = 0.0
    load_s: float = 0.0
    steps: int = 0


@dataclass(frozen=True)
class ChunkResult:
    """What a chunk brings back: plain data.

    Attributes:
        actions: ``int16 (n, steps)``, one row per episode of the task in its row order, or
            ``None`` if the detector failed.
        error: why it failed (one sanitised line), ``None`` if it did not.
        timing: where the time went.
        stderr: the tail of the detector's stderr (one sanitised line, ``""`` if none).
        tier: the isolation tier the chunk ran in when a worker chose it (Ray), else ``None``.
    """

    actions: np.ndarray | None
    error: str | None
    timing: ChunkTiming
    stderr: str = ""
    tier: str | None = None


@dataclass(frozen=True)
class PreparedRun:
    """Everything a run needs, before any detector process starts
    (:func:`leaderboard.prepare.prepare`).

    Attributes:
        submission: the resolved spec.
        env_id: the env.
        env: the unwrapped env (its catalogue names the classes of the records).
        plan: the split's episodes.
        steps: steps per episode.
        zone: the scored zone.
        detection_window_steps: the window of every class id, ``(W, W_1, ..., W_n)``
            (``env.class_window_steps``).
        tier: the isolation tier.
        tier_note: why that tier.
        tasks: the chunk tasks, in chunk order.
        tier_requested: the tier asked for (``EvalOptions.tier``; None: the strongest
            available). A backend whose workers are other machines lets each worker choose
            then (see :mod:`leaderboard.engine`).
        chunk_episodes: ``EvalOptions.chunk_episodes`` (recorded with the run).
        started_at: when the run was prepared (UTC, ISO 8601).
    """

    submission: SubmissionSpec
    env_id: str
    env: Any
    plan: SplitPlan
    steps: int
    zone: BenchmarkZone
    detection_window_steps: tuple[int, ...]
    tier: str
    tier_note: str
    tasks: list[ChunkTask]
    tier_requested: str | None = None
    chunk_episodes: int = CHUNK_EPISODES
    started_at: str = ""


class RunRecord(TypedDict, total=False):
    """A run record (:func:`leaderboard.results.finish_run`), the JSON document the store
    keeps: its keys, in the order they are written.

    ``status`` is ``"ok"`` or ``"failed"``; a failed run has a ``message``, no ``episodes``
    and ``aggregate`` ``None``. Records read back from the store or a ``--json`` file are the
    same dicts (plus ``id`` and the name bookkeeping of :meth:`leaderboard.store.Store.record`).
    """

    env_id: str
    env_version: str
    split: str
    suite: str
    detector: str
    name: str
    submission_kind: str
    submission_sha256: str
    n_episodes: int
    episode_steps: int
    benchmark_zone: list[int]
    official: bool
    public: bool
    seed_commitment: str
    isolation_tier: str
    isolation_note: str
    privileged: bool
    scoring: dict[str, Any]
    limits: dict[str, Any]
    versions: dict[str, str]
    git_commit: str
    started_at: str
    finished_at: str
    backend: str
    jobs: int
    chunk_episodes: int
    timing: dict[str, float]
    status: str
    message: str
    episodes: list[dict[str, Any]]
    aggregate: dict[str, Any] | None
