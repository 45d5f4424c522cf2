"""Where the chunks run: one schedule for a whole command, on local processes or on Ray.

A command (``evaluate``, ``submit``, ``references``, ``ceiling``) first prepares every run it
makes (:func:`leaderboard.prepare.prepare`: specs resolved, splits planned, episodes cut into
chunk tasks), then :func:`execute` hands the chunks of *all* its runs to one backend at once,
largest first (the local backend then starts them longest-measured first:
:class:`MeasuredOrder`), and yields each run, scored, in the order of the requests as soon as
its chunks and those of every earlier run are done. So one set of workers serves the whole
command (no pool per run, no core idle while a one-chunk dev split runs alone), and the caller
records the runs one transaction each, in a fixed order.

Backends (:data:`BACKENDS`):

``local``
    Chunks in worker processes of this machine (``--jobs``, default the CPU count; one job:
    in this process). A worker that dies (killed, out of memory) breaks the pool: the chunks
    it had not returned are rerun on a fresh pool, at most :data:`RETRIES` times.
``ray``
    Each chunk is a Ray task (``num_cpus=1``) that runs the same chunk runner
    (:func:`leaderboard.chunk.run_task`), which starts the same sandboxed detector process
    on its worker (``--ray-address``, default ``$RAY_ADDRESS`` or a local instance). A task
    whose worker is lost is retried by Ray, at most :data:`RETRIES` times.

Both: the driver (this process) alone holds the secret and the store; a task carries the
chunk's seeds and scenarios, the submission and the limits, never the secret (tested). A
chunk's result is plain data (``int16`` actions, the error text, timings). A chunk whose worker
is lost more often than allowed raises :class:`EngineError`: the runs it belongs to are not
scored, and nothing of them reaches the store. Results do not depend on the backend, the
number of workers or the schedule: a chunk computes the same actions wherever it runs, and
they are put back in episode order (the JSON records and aggregates are byte-identical across
backends, tested).

:func:`evaluate` is the programmatic entry point for one run (also
``leaderboard.evaluate.evaluate``): prepare, execute, the run record.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import multiprocessing
import os
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, replace
from typing import Any

from leaderboard.chunk import Report, run_task
from leaderboard.prepare import prepare, resolve_submission
from leaderboard.records import (
    PRIVILEGED_TIER,
    ChunkResult,
    ChunkTask,
    EvalOptions,
    EvaluationError,
    PreparedRun,
    RunRecord,
)
from leaderboard.results import finish_run
from leaderboard.sandbox import strongest_tier
from leaderboard.specs import SubmissionSpec
from leaderboard.untrusted import check_name

BACKENDS = ("local", "ray")
#: Times a chunk is rerun after its worker was lost (not after the detector failed: that is
#: the run's result, and deterministic).
RETRIES = 2


class EngineError(RuntimeError):
    """A chunk could not be run (its worker was lost too often, or a worker is set up
    differently from the driver): the affected runs are not recorded."""


@dataclass(frozen=True)
class Scheduled:
    """One chunk in the command's schedule: which run, which chunk of it, its task."""

    run: int
    chunk: int
    task: ChunkTask


# -- the order in which a pool starts its chunks ---------------------------------------------
def cost_group(task: ChunkTask) -> tuple[Any, ...]:
    """Chunks expected to cost about the same: one env, one submission, one batch shape."""
    return (task.env_id, task.submission_sha256, len(task.episodes), task.episode_steps)


class MeasuredOrder:
    """Which pending chunk a free worker starts next: longest first, with the costs measured
    as the command goes.

    A command's chunks can differ several-fold in cost (the three-tank CUSUM's are about twice
    the others'), and nothing tells beforehand: it is the submission's compute. Run in request
    order, the costliest chunks came last and the command ended on one busy worker while the
    others idled. So: first one chunk of every group (:func:`cost_group`) that has not started
    yet, in schedule order, to measure it; then the chunks of groups still unmeasured (their
    first chunk is running: assume the worst), then those of the group whose finished chunks
    took longest on average. The order moves only the wall time: each chunk computes the same
    actions whenever it runs, and results are put back by index."""

    def __init__(self, groups: Sequence[Any]) -> None:
        self.groups = list(groups)
        self._started: set[Any] = set()
        self._seconds: dict[Any, list[float]] = {}

    def next(self, pending: set[int]) -> int:
        """The index (one of ``pending``) to start now."""

        def key(index: int) -> tuple[int, float, int]:
            group = self.groups[index]
            if group not in self._started:
                return (0, 0.0, index)
            measured = self._seconds.get(group)
            if not measured:
                return (1, 0.0, index)
            return (2, -sum(measured) / len(measured), index)

        index = min(pending, key=key)
        self._started.add(self.groups[index])
        return index

    def finished(self, index: int, seconds: float) -> None:
        """Chunk ``index`` took ``seconds`` (wall, from its start)."""
        self._seconds.setdefault(self.groups[index], []).append(seconds)


# -- local ------------------------------------------------------------------------------------
_REPORT_QUEUE: Any = None


def _init_worker(queue: Any) -> None:
    global _REPORT_QUEUE
    _REPORT_QUEUE = queue


def _local_chunk(task: ChunkTask) -> ChunkResult:
    """A chunk in a local worker process; progress goes through the pool's queue."""
    queue = _REPORT_QUEUE
    return run_task(task, queue.put if queue is not None else None)


class LocalBackend:
    """Chunks in ``jobs`` worker processes of this machine (one pool for the whole command);
    ``jobs == 1``: in this process."""

    name = "local"

    def __init__(self, jobs: int | None = None) -> None:
        jobs = (os.cpu_count() or 1) if jobs is None else int(jobs)
        if jobs < 1:
            raise EvaluationError(f"jobs must be >= 1, got {jobs}")
        self.jobs = jobs
        self._pool: concurrent.futures.ProcessPoolExecutor | None = None
        self._queue: Any = None
        self._pumper: threading.Thread | None = None
        self._stop = threading.Event()
        self._report: Report = None

    def workers(self, n_tasks: int) -> int:
        return max(1, min(self.jobs, n_tasks))

    def _start(self, workers: int) -> concurrent.futures.ProcessPoolExecutor:
        context = multiprocessing.get_context("spawn")
        if self._queue is None:
            self._queue = context.Queue()
            self._pumper = threading.Thread(target=self._pump, daemon=True)
            self._pumper.start()
        return concurrent.futures.ProcessPoolExecutor(
            workers, mp_context=context, initializer=_init_worker, initargs=(self._queue,)
        )

    def _pump(self) -> None:
        import queue as queue_module

        while not self._stop.is_set():
            try:
                steps = self._queue.get(timeout=0.2)
            except (queue_module.Empty, OSError, EOFError, ValueError):
                continue
            if self._report is not None:
                self._report(steps)

    def run(self, tasks: Sequence[ChunkTask], report: Report) -> Iterator[tuple[int, ChunkResult]]:
        """Yield ``(index, result)`` for every task, in completion order. At most one task per
        worker is handed out at a time, the next one chosen by :class:`MeasuredOrder`."""
        self._report = report
        workers = self.workers(len(tasks))
        if workers == 1:
            for index, task in enumerate(tasks):
                yield index, run_task(task, report)
            return
        order = MeasuredOrder([cost_group(task) for task in tasks])
        pending = set(range(len(tasks)))
        running: dict[concurrent.futures.Future, tuple[int, float]] = {}
        lost = 0
        while pending or running:
            try:
                if self._pool is None:
                    self._pool = self._start(workers)
                while pending and len(running) < workers:
                    index = order.next(pending)
                    pending.remove(index)
                    running[self._pool.submit(_local_chunk, tasks[index])] = (
                        index,
                        time.perf_counter(),
                    )
                done, _ = concurrent.futures.wait(
                    running, return_when=concurrent.futures.FIRST_COMPLETED
                )
                for future in done:
                    result = future.result()
                    index, started = running.pop(future)
                    order.finished(index, time.perf_counter() - started)
                    yield index, result
            except concurrent.futures.process.BrokenProcessPool as exc:
                pending.update(index for index, _ in running.values())
                running.clear()
                if self._pool is not None:
                    self._pool.shutdown(wait=False, cancel_futures=True)
                self._pool = None
                lost += 1
                if lost > RETRIES:
                    raise EngineError(
                        f"a local worker process was lost {lost} times ({exc}); "
                        f"{len(pending)} chunks not run, their runs not recorded"
                    ) from None
                print(
                    f"a local worker process was lost ({exc}); rerunning its "
                    f"{len(pending)} unfinished chunks",
                    file=sys.stderr,
                )

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        self._stop.set()
        if self._pumper is not None:
            self._pumper.join()
        if self._queue is not None:
            self._queue.close()
            self._queue.join_thread()


# -- ray --------------------------------------------------------------------------------------
_WORKER_TIER: dict[str, tuple[str, str]] = {}


def worker_task(task: ChunkTask) -> ChunkTask:
    """A chunk task as a worker of another machine must see it: the isolation tier chosen
    here (``task.tier is None``: the strongest this machine offers, probed once per
    process), and a module spec found in this machine's installation, with the same bytes
    as the driver hashed (else :class:`EngineError`)."""
    if task.tier is None:
        if "tier" not in _WORKER_TIER:
            _WORKER_TIER["tier"] = strongest_tier()
        task = replace(task, tier=_WORKER_TIER["tier"][0])
    if task.kind == "module" and task.tier != PRIVILEGED_TIER:
        local = resolve_submission(task.spec_text, None)
        if local.sha256 != task.submission_sha256:
            raise EngineError(
                f"this worker's copy of {task.spec_text} ({local.source}, sha256 "
                f"{local.sha256[:12]}...) differs from the driver's (sha256 "
                f"{task.submission_sha256[:12]}...): install the same code on every worker"
            )
        task = replace(task, source=local.source)
    return task


def ray_chunk(task: ChunkTask, blob: bytes) -> ChunkResult:
    """The body of a Ray chunk task (on a worker): :func:`worker_task`, then the chunk
    runner. The result says which tier the chunk ran in."""
    task = worker_task(replace(task, blob=blob))
    return replace(run_task(task), tier=task.tier)


class RayBackend:
    """Chunks as Ray tasks on the cluster at ``address`` (None: ``$RAY_ADDRESS``, else a local
    instance started here with ``num_cpus`` CPUs and no dashboard, shut down by
    :meth:`close`)."""

    name = "ray"

    def __init__(self, address: str | None = None, num_cpus: int | None = None) -> None:
        from fdi_gym.distributed import connect

        self.ray, self.started_here = connect(address, num_cpus=num_cpus)
        self._remote = self.ray.remote(num_cpus=1, max_retries=RETRIES, retry_exceptions=False)(
            ray_chunk
        )

    def workers(self, n_tasks: int) -> int:
        cpus = int(self.ray.cluster_resources().get("CPU", 1))
        return max(1, min(cpus, n_tasks))

    def run(self, tasks: Sequence[ChunkTask], report: Report) -> Iterator[tuple[int, ChunkResult]]:
        ray = self.ray
        blobs: dict[int, Any] = {}
        refs = {}
        for index, task in enumerate(tasks):
            blob = task.blob
            if id(blob) not in blobs:  # one copy in the object store per submission
                blobs[id(blob)] = ray.put(blob)
            refs[self._remote.remote(replace(task, blob=b""), blobs[id(blob)])] = index
        waiting = list(refs)
        while waiting:
            done, waiting = ray.wait(waiting, num_returns=1)
            index = refs[done[0]]
            try:
                result = ray.get(done[0])
            except ray.exceptions.RayTaskError as exc:
                cause = exc.as_instanceof_cause()
                if isinstance(cause, EngineError):
                    raise EngineError(str(cause).splitlines()[-1]) from None
                raise cause from None
            except (
                ray.exceptions.WorkerCrashedError,
                ray.exceptions.NodeDiedError,
                ray.exceptions.ObjectLostError,
                ray.exceptions.TaskUnschedulableError,
                ray.exceptions.OutOfMemoryError,
            ) as exc:
                for ref in waiting:
                    ray.cancel(ref, force=True)
                first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
                raise EngineError(
                    f"chunk task {index + 1} of {len(tasks)} lost its Ray worker "
                    f"{RETRIES + 1} times ({type(exc).__name__}: {first}); its run is not "
                    "recorded"
                ) from None
            if report is not None:
                report(tasks[index].episode_steps * len(tasks[index].episodes))
            yield index, result

    def close(self) -> None:
        if self.started_here:
            self.ray.shutdown()


Backend = LocalBackend | RayBackend


def make_backend(
    name: str = "local", jobs: int | None = None, ray_address: str | None = None
) -> Backend:
    """The backend called ``name`` (:data:`BACKENDS`)."""
    if name == "local":
        return LocalBackend(jobs)
    if name == "ray":
        return RayBackend(ray_address, num_cpus=jobs)
    raise EvaluationError(f"unknown backend {name!r}; allowed: {BACKENDS}")


# -- the schedule -----------------------------------------------------------------------------
def schedule(prepared: Sequence[PreparedRun]) -> list[Scheduled]:
    """Every chunk of every run, largest first (ties: in request order, so earlier runs finish
    first)."""
    chunks = [
        Scheduled(run, chunk, task)
        for run, p in enumerate(prepared)
        for chunk, task in enumerate(p.tasks)
    ]
    return sorted(chunks, key=lambda c: -len(c.task.episodes))


def _progress_bar(total: int, label: str) -> Any:
    try:
        from tqdm import tqdm
    except ImportError:  # tqdm is optional: no bar then
        print(f"evaluating {label} (install tqdm for a progress bar)", file=sys.stderr)
        return None
    return tqdm(
        total=total, desc=label, unit="ep-step", unit_scale=True, leave=False, file=sys.stderr
    )


def execute(
    prepared: Sequence[PreparedRun],
    names: Sequence[str | None],
    backend: Backend,
    progress: bool = False,
) -> Iterator[RunRecord]:
    """Run every chunk of ``prepared`` on ``backend`` in one schedule; yield each run record
    (:func:`leaderboard.results.finish_run`, named ``names[i]``) in request order, as soon
    as it and every earlier run are done."""
    chunks = [
        replace(c, task=replace(c.task, tier=None))  # each worker chooses (worker_task)
        if backend.name == "ray"
        and prepared[c.run].tier != PRIVILEGED_TIER
        and prepared[c.run].tier_requested is None
        else c
        for c in schedule(prepared)
    ]
    results: list[list[Any]] = [[None] * len(p.tasks) for p in prepared]
    left = [len(p.tasks) for p in prepared]
    finished_at = [0.0] * len(prepared)
    total = sum(len(c.task.episodes) * c.task.episode_steps for c in chunks)
    label = (
        (
            f"{names[0] or prepared[0].submission.text} on {prepared[0].env_id}/"
            f"{prepared[0].plan.split}"
            if len(prepared) == 1
            else f"{len(prepared)} runs, {len(chunks)} chunks"
        )
        if prepared
        else ""
    )
    bar = _progress_bar(total, label) if progress and chunks else None
    workers = backend.workers(len(chunks))
    started = time.perf_counter()
    next_run = 0
    try:
        for index, result in backend.run(
            [c.task for c in chunks], bar.update if bar is not None else None
        ):
            chunk = chunks[index]
            results[chunk.run][chunk.chunk] = result
            left[chunk.run] -= 1
            if not left[chunk.run]:
                finished_at[chunk.run] = time.perf_counter()
            while next_run < len(prepared) and not left[next_run]:
                yield finish_run(
                    prepared[next_run],
                    names[next_run],
                    results[next_run],
                    wall_s=finished_at[next_run] - started,
                    jobs=workers,
                    backend=backend.name,
                )
                results[next_run] = []
                next_run += 1
    finally:
        if bar is not None:
            bar.close()


@contextlib.contextmanager
def opened(
    name: str = "local", jobs: int | None = None, ray_address: str | None = None
) -> Iterator[Backend]:
    """:func:`make_backend`, closed on exit."""
    backend = make_backend(name, jobs, ray_address)
    try:
        yield backend
    finally:
        backend.close()


def evaluate(
    spec: str | SubmissionSpec,
    env_id: str,
    options: EvalOptions | None = None,
    name: str | None = None,
    backend: Backend | None = None,
) -> RunRecord:
    """Evaluate ``spec`` on ``env_id``; returns the run record (JSON-serialisable).

    A failing detector gives ``status == "failed"`` and a ``message``; the metrics are then
    absent. Bad requests (unknown env, bad spec, test split without secret) raise.
    ``backend``: a backend to run the chunks on (None: local processes, ``options.jobs`` of
    them, for this run alone).
    """
    options = options or EvalOptions()
    if name is not None:
        check_name(name)
    prepared = prepare(spec, env_id, options)
    if backend is not None:
        return next(execute([prepared], [name], backend, options.progress))
    with opened("local", options.jobs) as local:
        return next(execute([prepared], [name], local, options.progress))


__all__ = [
    "BACKENDS",
    "RETRIES",
    "EngineError",
    "LocalBackend",
    "RayBackend",
    "evaluate",
    "execute",
    "make_backend",
    "opened",
    "schedule",
]
