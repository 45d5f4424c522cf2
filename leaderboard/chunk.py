"""The chunk runners: one batch of episodes against one detector, in a worker.

:func:`run_task` runs a :class:`~leaderboard.records.ChunkTask` with the runner its tier asks
for: :func:`run_chunk` (a fresh sandboxed detector process, spoken to over pipes with the
protocol of :mod:`leaderboard.protocol`) or, for a *privileged* reference (trusted code from
``leaderboard/references.py``, never a submission), :func:`run_privileged_chunk` (in this
process, without a sandbox, its factory given the true plant parameters of every episode).
Both step the episodes in lockstep on one :class:`~fdi_gym.simulation.BatchSimulation` and
return a :class:`~leaderboard.records.ChunkResult`.

The time limits are stated per :data:`LIMIT_EPISODES` episodes of a batch and scale with
bigger batches (see :func:`time_scale`).
"""

from __future__ import annotations

import contextlib
import importlib
import os
import shutil
import struct
import subprocess
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils.seeding import np_random

import fdi_gym
from fdi_gym.benchmark.privileged import episode_parameters as privileged_parameters
from fdi_gym.simulation import BatchSimulation
from leaderboard import protocol
from leaderboard.process_tree import TreeWatchdog, kill_tree
from leaderboard.records import (
    PRIVILEGED_TIER,
    ChunkResult,
    ChunkTask,
    ChunkTiming,
    EpisodeTask,
    EvaluationError,
)
from leaderboard.sandbox import (
    Limits,
    child_environment,
    detector_paths,
    detector_uid,
    harness_command,
    paths_to_cover,
    tier_command,
)
from leaderboard.untrusted import one_line

__all__ = [
    "LIMIT_EPISODES",
    "child_command",
    "episode_parameters",
    "make_env",
    "next_observations",
    "official_env_ids",
    "paper_env_ids",
    "run_chunk",
    "run_privileged_chunk",
    "run_task",
    "start_episodes",
    "time_scale",
]

#: The time limits (``Limits.step_timeout_s``, ``run_timeout_s``) are per this many episodes of
#: a batch: a batch of ``n > LIMIT_EPISODES`` episodes gets ``n / LIMIT_EPISODES`` times them, so
#: a detector that met the limits in batches of 32 meets them in any chunking.
LIMIT_EPISODES = 32
#: A chunk reports its progress every this many batch steps.
REPORT_STEPS = 250

#: Called with a number of episode steps done (a progress bar's ``update``), or None.
Report = Callable[[int], Any] | None


def official_env_ids() -> list[str]:
    """Every env of the suite (``fdi_gym.SPECS``)."""
    return list(fdi_gym.SPECS)


def paper_env_ids() -> list[str]:
    """The paper-faithful variants of the suite's envs (``fdi_gym.PAPER_SPECS``): evaluated
    like the others, and never ranked (the board labels them the paper's setting)."""
    return list(fdi_gym.PAPER_SPECS)


def make_env(env_id: str) -> Any:
    """The unwrapped env ``env_id`` (:class:`~leaderboard.records.EvaluationError` if it is
    neither one of the suite's nor a paper variant)."""
    if env_id not in fdi_gym.SPECS and env_id not in fdi_gym.PAPER_SPECS:
        raise EvaluationError(
            f"unknown env {env_id!r}; official envs: {official_env_ids()}, "
            f"and, unranked, the papers' settings: {paper_env_ids()}"
        )
    return gym.make(env_id).unwrapped


def time_scale(batch: int) -> float:
    """Factor on the time limits for a batch of ``batch`` episodes: ``batch / LIMIT_EPISODES``,
    at least 1."""
    return max(1.0, batch / LIMIT_EPISODES)


# -- the one place where the evaluator advances episodes ------------------------------------------
def start_episodes(sim: BatchSimulation, episodes: list[EpisodeTask]) -> None:
    """Reset every row of ``sim`` to its episode: noise from ``np_random(seed)``, exactly as
    ``env.reset(seed=seed, options={"scenario": scenario})``."""
    rows = np.arange(len(episodes))
    sim.reset_rows(
        rows,
        [np_random(seed)[0] for _, seed, _ in episodes],
        [scenario for _, _, scenario in episodes],
    )


def next_observations(sim: BatchSimulation) -> np.ndarray:
    """Observations of the current step of every episode, ``(B, obs_dim)`` float32, as the env
    returns them. The native vector env (``fdi_gym.envs.vector``) gives the same (tested), but
    its rewards and infos made a run 15-25 % slower: see leaderboard/README.md, section 7."""
    return sim.tick().astype(np.float32)


def _episode_rows(task: ChunkTask) -> list[EpisodeTask]:
    return [(index, seed, scenario) for index, seed, scenario in task.episodes]


def _check_actions(decision: np.ndarray, n_actions: int, step: int) -> None:
    bad = (decision < 0) | (decision >= n_actions)
    if bad.any():
        raise protocol.ProtocolError(
            f"action {decision[bad][0]} out of range at step {step}: allowed are 0..{n_actions - 1}"
        )


# -- one chunk against a sandboxed detector process ----------------------------------------------
def child_command() -> list[str]:
    """The detector process: the harness (:mod:`leaderboard.child`) in the detector
    interpreter (:func:`leaderboard.sandbox.harness_command`)."""
    return harness_command("from leaderboard.child import main; main()")


def _covered(task: ChunkTask) -> dict[str, list[str]]:
    """The hidden paths the detector's lockdown must cover (``hide_files``, ``hide_dirs``):
    only those inside a directory it keeps, and only in the tier that covers anything."""
    if task.tier != "namespaces":
        return {"hide_files": [], "hide_dirs": []}
    keep = detector_paths()["keep"]
    return {
        "hide_files": paths_to_cover(task.hide_files, keep),
        "hide_dirs": paths_to_cover(task.hide_dirs, keep),
    }


def _detector_config(task: ChunkTask, env: Any, limits: Limits) -> dict[str, Any]:
    """The init message of the detector process (its ``uid`` is added once it runs)."""
    return {
        "env_id": task.env_id,
        "kind": task.kind,
        "spec": task.spec_text,
        "module": task.module,
        "factory": task.factory,
        "source_name": "submission.py",
        # (A file spec's path is the submitter's host path: its bytes are sent instead.)
        "source": task.source if task.kind == "module" else "",
        "observation_space": {
            "low": env.observation_space.low.tolist(),
            "high": env.observation_space.high.tolist(),
        },
        "action_space": {"n": int(env.action_space.n)},
        "batch": len(task.episodes),
        "obs_dim": int(np.prod(env.observation_space.shape)),
        "tier": task.tier,
        **_covered(task),
        "limits": limits.as_dict(),
    }


def _kill(process: subprocess.Popen) -> None:
    if process.returncode is None:  # not reaped yet: its pid still names it, not a reuse
        kill_tree(process.pid)  # its own session, and every process it started
        with contextlib.suppress(ProcessLookupError):
            process.kill()
    process.wait()


def _stderr_tail(fd: int, limit: int = 1500) -> str:
    """The last ``limit`` bytes of the detector's stderr (the file ``fd``) as one sanitised
    line (untrusted)."""
    try:
        size = os.fstat(fd).st_size
        return one_line(os.pread(fd, limit, max(0, size - limit)).decode("utf-8", "replace"), limit)
    except OSError:
        return ""


@dataclass
class _Detector:
    """A detector process of one chunk: its work dir, its stderr (a memfd: a file under the
    work dir would name its host path in the detector's /proc/self/fd/2, and the memfd's size
    counts towards the tree's memory), and, once started, the process, its pipes and the
    watchdog of its process tree. ``step``: the step being exchanged (-1 before the first)."""

    workdir: Path
    stderr_fd: int
    process: subprocess.Popen | None = None
    watchdog: TreeWatchdog | None = None
    to_child: int = -1
    from_child: int = -1
    step: int = -1

    def tick(self) -> None:
        """Look at the process tree (between steps and while waiting on a pipe)."""
        assert self.watchdog is not None
        self.watchdog.tick()


def _start_detector(task: ChunkTask, limits: Limits, detector: _Detector) -> None:
    """Start the detector process of ``task`` in its tier, with its watchdog."""
    assert task.tier is not None  # (a worker has chosen it: leaderboard.engine.worker_task)
    command = [*tier_command(task.tier), *child_command()]
    # Under "namespaces" HOME and TMPDIR name the detector's own /tmp from the start: the
    # work dir's host path would stay in its interpreter (site's USER_BASE, from HOME).
    home = "/tmp" if task.tier == "namespaces" else str(detector.workdir)
    process = subprocess.Popen(
        command,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=detector.stderr_fd,
        cwd=detector.workdir,
        env=child_environment(home),
        start_new_session=True,
        close_fds=True,
    )
    detector.process = process
    assert process.stdin is not None and process.stdout is not None
    detector.to_child, detector.from_child = process.stdin.fileno(), process.stdout.fileno()
    # Non-blocking: a detector that stops reading costs a timeout, not a hung evaluator.
    os.set_blocking(detector.to_child, False)
    detector.watchdog = TreeWatchdog(
        process.pid, limits.memory_mb, limits.processes, private_mounts=task.tier == "namespaces"
    )


def _load_detector(
    detector: _Detector, config: dict[str, Any], blob: bytes, limits: Limits
) -> float:
    """Send the init message and the submission's bytes, wait for the detector to be built;
    the seconds it took."""
    started = time.monotonic()
    load_deadline = started + limits.load_timeout_s
    to_child, from_child, tick = detector.to_child, detector.from_child, detector.tick
    try:
        protocol.write_all(
            to_child,
            protocol.encode_init(config) + struct.pack("<Q", len(blob)) + blob,
            load_deadline,
            tick,
        )
        status = protocol.read_exact(from_child, 1, load_deadline, tick)[0]
        if status != protocol.STATUS_OK:
            (length,) = struct.unpack("<I", protocol.read_exact(from_child, 4, load_deadline))
            text = protocol.read_exact(
                from_child, min(length, protocol.MAX_ERROR_BYTES), load_deadline
            )
            raise protocol.DetectorError(text.decode("utf-8", "replace"))
    except protocol.DetectorTimeoutError:
        raise protocol.DetectorTimeoutError(
            f"the detector did not load within load_timeout_s={limits.load_timeout_s}"
        ) from None
    return time.monotonic() - started


def _step_timeout_message(limits: Limits, which: str, scale: float, batch: int, step: int) -> str:
    scaled = (
        f" (x{scale:g} for {batch} episodes per batch: {getattr(limits, which) * scale:g} s)"
        if scale > 1
        else ""
    )
    return f"the detector exceeded {which}={getattr(limits, which)}{scaled} at step {step}"


def _drive_detector(
    detector: _Detector,
    sim: BatchSimulation,
    task: ChunkTask,
    limits: Limits,
    n_actions: int,
    actions: np.ndarray,
    timing: ChunkTiming,
    report: Report,
) -> None:
    """Every step of the chunk: the batch's observations to the detector, its decisions into
    ``actions``, each exchange within its deadline (limits per :data:`LIMIT_EPISODES`
    episodes: a bigger batch gets proportionally more time)."""
    batch = len(task.episodes)
    scale = time_scale(batch)
    step_timeout_s = limits.step_timeout_s * scale
    run_timeout_s = limits.run_timeout_s * scale
    episode_start = np.ones(batch, dtype=np.uint8)
    not_start = np.zeros(batch, dtype=np.uint8)
    to_child, from_child, tick = detector.to_child, detector.from_child, detector.tick
    assert detector.watchdog is not None
    t0 = time.perf_counter()
    start_episodes(sim, _episode_rows(task))
    for step in range(task.episode_steps):
        detector.step = step
        observation = next_observations(sim)
        t1 = time.perf_counter()
        timing.simulation_s += t1 - t0
        run_left = run_timeout_s - timing.detector_s
        budget = min(step_timeout_s, run_left)
        deadline = time.monotonic() + budget
        try:
            protocol.write_all(
                to_child,
                protocol.encode_step(observation, episode_start if step == 0 else not_start),
                deadline,
                tick,
            )
            decision = protocol.read_reply(from_child, batch, deadline, tick)
        except protocol.DetectorTimeoutError:
            which = "step_timeout_s" if budget == step_timeout_s else "run_timeout_s"
            raise protocol.DetectorTimeoutError(
                _step_timeout_message(limits, which, scale, batch, step)
            ) from None
        t0 = time.perf_counter()
        timing.detector_s += t0 - t1
        _check_actions(decision, n_actions, step)
        actions[:, step] = decision
        timing.steps = step + 1
        tick()  # (children may grow while the detector answers every step at once)
        if detector.watchdog.violation is not None:
            raise protocol.ProtocolError(detector.watchdog.violation)
        if report is not None and (step + 1) % REPORT_STEPS == 0:
            report(REPORT_STEPS * batch)
    protocol.write_all(to_child, protocol.STOP_MAGIC, time.monotonic() + limits.step_timeout_s)


def _exit_message(process: subprocess.Popen | None, step: int) -> str:
    """The detector closed its pipes at ``step``: whether it died, and how."""
    code = process.poll() if process is not None else None
    if code is None and process is not None:
        try:
            code = process.wait(timeout=2)
        except subprocess.TimeoutExpired:
            code = None
    if code is None:
        return f"the detector process closed its pipes at step {step}"
    how = f"killed by signal {-code}" if code < 0 else f"exit code {code}"
    return f"the detector process died at step {step} ({how})"


def _failure_message(exc: Exception, detector: _Detector) -> str:
    """What failed first: a limit of the watchdog, the detector's own error, its death, or the
    protocol."""
    watchdog, step = detector.watchdog, max(detector.step, 0)
    if watchdog is not None and watchdog.violation is None:
        watchdog.check()  # the tree may have just gone over: name that, not the symptom
    if watchdog is not None and watchdog.violation is not None:
        return f"{watchdog.violation} at step {step}"
    if isinstance(exc, protocol.DetectorError):
        return str(exc)
    if isinstance(exc, BrokenPipeError) or (
        isinstance(exc, protocol.ProtocolError) and "pipe closed" in str(exc)
    ):
        return _exit_message(detector.process, step)
    return str(exc)


def _stop_detector(detector: _Detector) -> None:
    """Let the process end (2 s), kill its tree, close its pipes, its stderr and its dir."""
    process = detector.process
    if process is not None:
        if process.poll() is None:
            with contextlib.suppress(subprocess.TimeoutExpired):
                process.wait(timeout=2)
        _kill(process)
        for pipe in (process.stdin, process.stdout):
            with contextlib.suppress(OSError):
                if pipe is not None:
                    pipe.close()
    os.close(detector.stderr_fd)
    shutil.rmtree(detector.workdir, ignore_errors=True)


def run_chunk(task: ChunkTask, report: Report = None) -> ChunkResult:
    """Run one chunk of episodes against a fresh detector process.

    Every read and write on the detector's pipes has a deadline; a watchdog, looked at between
    steps and while waiting, bounds the memory and the tasks of the detector's whole process
    tree (:mod:`leaderboard.process_tree`). A failing detector gives ``actions is None``, the
    ``error`` and the tail of its ``stderr``.
    """
    env = make_env(task.env_id)
    batch = len(task.episodes)
    sim = BatchSimulation(env.plant_spec, batch, env.plant, env.catalogue)
    # Here, in the trusted worker, before the detector process copies the tree's numba cache:
    # a detector that calls the plant equations then loads them instead of compiling them in
    # every chunk, and the compile is not charged to its load time limit.
    env.plant.compile_kernels()
    limits = Limits(**task.limits)
    config = _detector_config(task, env, limits)
    actions = np.zeros((batch, task.episode_steps), dtype=np.int16)
    timing = ChunkTiming()
    detector = _Detector(
        Path(tempfile.mkdtemp(prefix="fdi-detector-")),
        os.memfd_create("detector-stderr", os.MFD_CLOEXEC),
    )
    try:
        _start_detector(task, limits, detector)
        assert detector.process is not None and task.tier is not None
        config["uid"] = detector_uid(task.tier, detector.process.pid)
        timing.load_s = _load_detector(detector, config, task.blob, limits)
        _drive_detector(
            detector, sim, task, limits, int(env.action_space.n), actions, timing, report
        )
        return ChunkResult(actions=actions, error=None, timing=timing)
    except (protocol.ProtocolError, protocol.DetectorError, OSError) as exc:
        message = _failure_message(exc, detector)
        stderr_tail = _stderr_tail(detector.stderr_fd) if detector.process is not None else ""
        return ChunkResult(actions=None, error=one_line(message), timing=timing, stderr=stderr_tail)
    finally:
        _stop_detector(detector)


# -- one chunk of a privileged reference, in this process ---------------------------------------
def _trusted_factory(task: ChunkTask) -> Callable[..., Any]:
    """The factory of a privileged reference, imported in this process (trusted code)."""
    if task.kind == "module":
        module = importlib.import_module(task.module)
        return getattr(module, task.factory)
    if task.kind == "file":
        namespace: dict[str, Any] = {"__name__": "privileged_reference"}
        # The hashed bytes, exactly as a sandboxed run would execute them.
        exec(compile(task.blob, task.spec_text, "exec"), namespace)
        return namespace[task.factory]
    raise EvaluationError(f"a privileged reference must be a factory spec, got {task.kind}")


def episode_parameters(env: Any, sim: BatchSimulation) -> list[dict[str, Any]]:
    """The true plant parameters of every row of ``sim`` (after :func:`start_episodes`):
    :func:`fdi_gym.benchmark.privileged.episode_parameters` of the env's plant and the rows'
    drawn parameters."""
    return privileged_parameters(env.plant, sim.parameters)


def _checked_decision(decision: Any, batch: int, n_actions: int, step: int) -> np.ndarray:
    decision = np.asarray(decision)
    if decision.shape != (batch,) or decision.dtype.kind not in "iu":
        raise protocol.ProtocolError(
            f"predict returned {decision.dtype} {decision.shape} at step {step}; "
            f"expected integers of shape ({batch},)"
        )
    _check_actions(decision, n_actions, step)
    return decision


def run_privileged_chunk(task: ChunkTask, report: Report = None) -> ChunkResult:
    """Run one chunk of a *privileged* reference in this process (trusted code, no sandbox).

    Its factory is called as::

        factory(env_id=..., observation_space=..., action_space=...,
                plant_parameters=[{parameter name: value, ...} for each batch row])

    ``plant_parameters[r]`` holds the true plant parameters of the episode in batch row ``r``
    (:func:`episode_parameters`: the fields of the env's plant parameter dataclass, with the
    episode's own values of the physical parameters the simulation draws per episode, and the
    dataclass as configured under ``"env_parameters"``). The
    detector is then driven exactly like a sandboxed one (``predict`` per step on the batch),
    and may use only these parameters and its observations. Returns what :func:`run_chunk`
    returns.
    """
    env = make_env(task.env_id)
    steps, batch = task.episode_steps, len(task.episodes)
    n_actions = int(env.action_space.n)
    sim = BatchSimulation(env.plant_spec, batch, env.plant, env.catalogue)
    actions = np.zeros((batch, steps), dtype=np.int16)
    timing = ChunkTiming()
    step = -1
    try:
        start_episodes(sim, _episode_rows(task))
        started = time.perf_counter()
        detector = _trusted_factory(task)(
            env_id=task.env_id,
            observation_space=env.observation_space,
            action_space=env.action_space,
            plant_parameters=episode_parameters(env, sim),
        )
        timing.load_s = time.perf_counter() - started
        state = None
        for step in range(steps):
            t0 = time.perf_counter()
            observation = next_observations(sim)
            t1 = time.perf_counter()
            decision, state = detector.predict(
                observation,
                state=state,
                episode_start=np.full(batch, step == 0),
                deterministic=True,
            )
            timing.simulation_s += t1 - t0
            timing.detector_s += time.perf_counter() - t1
            actions[:, step] = _checked_decision(decision, batch, n_actions, step)
            timing.steps = step + 1
            if report is not None and (step + 1) % REPORT_STEPS == 0:
                report(REPORT_STEPS * batch)
    except Exception as exc:  # a failing reference is a failed run, recorded like any other
        return ChunkResult(
            actions=None,
            timing=timing,
            error=f"the privileged reference failed at step {max(step, 0)}: "
            f"{type(exc).__name__}: {exc}",
        )
    return ChunkResult(actions=actions, error=None, timing=timing)


def run_task(task: ChunkTask, report: Report = None) -> ChunkResult:
    """Run ``task`` with the runner of its tier: :func:`run_privileged_chunk` for
    :data:`~leaderboard.records.PRIVILEGED_TIER`, else :func:`run_chunk` (sandboxed).
    ``report``: called with the episode steps done, every :data:`REPORT_STEPS` batch steps."""
    runner = run_privileged_chunk if task.tier == PRIVILEGED_TIER else run_chunk
    return runner(task, report)
