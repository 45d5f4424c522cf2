"""The evaluator: it owns the envs, seeds and ground truth, steps episodes in lockstep and asks a
sandboxed detector process for one decision per episode and step.

Episodes run in chunks of at most ``CHUNK_EPISODES`` (one batch per chunk, one detector
process per chunk; a split is cut into the fewest such chunks, of equal sizes up to one
episode; every official split is a multiple of it, so all its batches have exactly that
shape). Episodes enter batch rows in the plan's keyed ``row_order`` and results are mapped
back to episode indices, so records and scores are in index order and do not depend on the
rows. The chunking depends on the episode count only, never on the number of parallel jobs,
so a parallel run computes exactly what a serial run computes (each chunk is the same batch
either way). The time limits are stated per :data:`LIMIT_EPISODES` episodes of a batch and
scale with bigger batches (see :func:`time_scale`).

A *privileged* reference (trusted code from ``leaderboard/references.py``, never a submission)
runs in this process instead, without a sandbox, and its factory also receives the true plant
parameters of every episode (:func:`run_privileged_chunk`); its runs are recorded with the
isolation tier ``privileged`` and shown as the board's ceiling, never ranked.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime
import functools
import importlib
import importlib.metadata
import json
import math
import os
import shutil
import struct
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils.seeding import np_random

import fdi_gym
from fdi_gym.benchmark.privileged import episode_parameters as privileged_parameters
from fdi_gym.benchmark.splits import (
    CHUNK_EPISODES,
    SECRET_FILE_ENV,
    SplitPlan,
    plan_split,
    secret_paths,
)
from fdi_gym.metrics import METRICS, BenchmarkZone, Decisions, episode_values, summarise_values
from fdi_gym.metrics.score import (
    SCORING_VERSION,  # re-exported: the board and store use it
    blind_policy_bound,
    check_detection_window,
)
from fdi_gym.simulation import BatchSimulation
from leaderboard import protocol
from leaderboard.process_tree import TreeWatchdog, kill_tree
from leaderboard.sandbox import (
    TIERS,
    Limits,
    child_environment,
    cover_conflict,
    detector_paths,
    detector_uid,
    harness_command,
    paths_to_cover,
    strongest_tier,
    tier_command,
)
from leaderboard.specs import SubmissionSpec, resolve_spec
from leaderboard.store import COMPANION_SUFFIXES, DEFAULT_STORE_ENV, default_store_path
from leaderboard.untrusted import MESSAGE_LIMIT, check_name, one_line, terminal_text

#: Isolation tier recorded for privileged references (trusted, in-process).
PRIVILEGED_TIER = "privileged"
#: The time limits (``Limits.step_timeout_s``, ``run_timeout_s``) are per this many episodes of
#: a batch: a batch of ``n > LIMIT_EPISODES`` episodes gets ``n / LIMIT_EPISODES`` times them, so
#: a detector that met the limits in batches of 32 meets them in any chunking.
LIMIT_EPISODES = 32
REPO_ROOT = Path(__file__).resolve().parent.parent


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
            (:func:`run_privileged_chunk`); recorded with tier ``privileged``, never ranked.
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


def official_env_ids() -> list[str]:
    """Every env of the suite (``fdi_gym.SPECS``)."""
    return list(fdi_gym.SPECS)


def time_scale(batch: int) -> float:
    """Factor on the time limits for a batch of ``batch`` episodes: ``batch / LIMIT_EPISODES``,
    at least 1."""
    return max(1.0, batch / LIMIT_EPISODES)


def chunk_sizes(n_episodes: int, chunk_episodes: int) -> list[int]:
    """Sizes of the fewest chunks of at most ``chunk_episodes`` that hold ``n_episodes``, as
    equal as possible (larger first): balanced chunks keep parallel jobs equally busy."""
    n_chunks = -(-n_episodes // chunk_episodes)
    small, extra = divmod(n_episodes, n_chunks) if n_chunks else (0, 0)
    return [small + (i < extra) for i in range(n_chunks)]


def _make_env(env_id: str) -> Any:
    if env_id not in fdi_gym.SPECS:
        raise EvaluationError(f"unknown env {env_id!r}; official envs: {official_env_ids()}")
    return gym.make(env_id).unwrapped


# -- the one place where the evaluator advances episodes ------------------------------------------
def start_episodes(sim: BatchSimulation, episodes: list[tuple[int, int, Any]]) -> None:
    """Reset every row of ``sim`` to its episode: noise from ``np_random(seed)``, exactly as
    ``env.reset(seed=seed, options={"scenario": scenario})``."""
    rows = np.arange(len(episodes))
    sim.reset_rows(rows, [np_random(seed)[0] for _, seed, _ in episodes],
                   [scenario for _, _, scenario in episodes])


def next_observations(sim: BatchSimulation) -> np.ndarray:
    """Observations of the current step of every episode, ``(B, obs_dim)`` float32, as the env
    returns them. The native vector env (``fdi_gym.envs.vector``) gives the same (tested), but
    its rewards and infos made a run 15-25 % slower: see leaderboard/README.md, section 7."""
    return sim.tick().astype(np.float32)


# -- one chunk, in a worker -------------------------------------------------------------------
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
        return one_line(os.pread(fd, limit, max(0, size - limit)).decode("utf-8", "replace"),
                        limit)
    except OSError:
        return ""


def run_chunk(task: dict[str, Any], report: Callable[[int], None] | Any = None) -> dict[str, Any]:
    """Run one chunk of episodes against a fresh detector process.

    Returns ``{"actions": int16 (n, steps) or None, "error": str or None, "stderr": the tail
    of the detector's stderr (one sanitised line, "" if none), "timing": {...}}``. Every
    read and write on the detector's pipes has a deadline; a watchdog, looked at between
    steps and while waiting, bounds the memory and the tasks of the detector's whole process
    tree (:mod:`leaderboard.process_tree`).
    """
    env = _make_env(task["env_id"])
    steps = task["episode_steps"]
    episodes = task["episodes"]
    batch = len(episodes)
    sim = BatchSimulation(env.plant_spec, batch, env.plant, env.catalogue)
    # Here, in the trusted worker, before the detector process copies the tree's numba cache:
    # a detector that calls the plant equations then loads them instead of compiling them in
    # every chunk, and the compile is not charged to its load time limit.
    env.plant.compile_kernels()
    n_actions = int(env.action_space.n)
    obs_dim = int(np.prod(env.observation_space.shape))
    limits = Limits(**task["limits"])
    config = {
        "env_id": task["env_id"], "kind": task["kind"], "spec": task["spec_text"],
        "module": task["module"], "factory": task["factory"], "source_name": "submission.py",
        # (A file spec's path is the submitter's host path: its bytes are sent instead.)
        "source": task["source"] if task["kind"] == "module" else "",
        "observation_space": {"low": env.observation_space.low.tolist(),
                              "high": env.observation_space.high.tolist()},
        "action_space": {"n": n_actions}, "batch": batch, "obs_dim": obs_dim,
        "tier": task["tier"], **_covered(task),
        "limits": limits.as_dict(),
    }
    workdir = Path(tempfile.mkdtemp(prefix="fdi-detector-"))
    # The detector's stderr is a memfd: a file under the work dir would name its host path in
    # the detector's /proc/self/fd/2 (and the memfd's size counts towards the tree's memory).
    stderr_fd = os.memfd_create("detector-stderr", os.MFD_CLOEXEC)
    actions = np.zeros((batch, steps), dtype=np.int16)
    timing = {"detector_s": 0.0, "simulation_s": 0.0, "load_s": 0.0, "steps": 0}
    process = None
    watchdog = None
    step = -1
    try:
        command = [*tier_command(task["tier"]), *child_command()]
        # Under "namespaces" HOME and TMPDIR name the detector's own /tmp from the start: the
        # work dir's host path would stay in its interpreter (site's USER_BASE, from HOME).
        home = "/tmp" if task["tier"] == "namespaces" else str(workdir)
        process = subprocess.Popen(
            command, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=stderr_fd,
            cwd=workdir, env=child_environment(home), start_new_session=True,
            close_fds=True,
        )
        to_child, from_child = process.stdin.fileno(), process.stdout.fileno()
        # Non-blocking: a detector that stops reading costs a timeout, not a hung evaluator.
        os.set_blocking(to_child, False)
        watchdog = TreeWatchdog(process.pid, limits.memory_mb, limits.processes,
                                private_mounts=task["tier"] == "namespaces")
        tick = watchdog.tick
        config["uid"] = detector_uid(task["tier"], process.pid)
        started = time.monotonic()
        load_deadline = started + limits.load_timeout_s
        blob = task["blob"]
        try:
            protocol.write_all(to_child, protocol.encode_init(config)
                               + struct.pack("<Q", len(blob)) + blob, load_deadline, tick)
            status = protocol.read_exact(from_child, 1, load_deadline, tick)[0]
            if status != protocol.STATUS_OK:
                (length,) = struct.unpack("<I", protocol.read_exact(from_child, 4,
                                                                    load_deadline))
                text = protocol.read_exact(from_child, min(length, protocol.MAX_ERROR_BYTES),
                                           load_deadline)
                raise protocol.DetectorError(text.decode("utf-8", "replace"))
        except protocol.DetectorTimeoutError:
            raise protocol.DetectorTimeoutError(
                f"the detector did not load within load_timeout_s={limits.load_timeout_s}"
            ) from None
        timing["load_s"] = time.monotonic() - started

        # Limits per LIMIT_EPISODES episodes: a bigger batch gets proportionally more time.
        scale = time_scale(batch)
        step_timeout_s = limits.step_timeout_s * scale
        run_timeout_s = limits.run_timeout_s * scale
        episode_start = np.ones(batch, dtype=np.uint8)
        not_start = np.zeros(batch, dtype=np.uint8)
        t0 = time.perf_counter()
        start_episodes(sim, [tuple(e) for e in episodes])
        for step in range(steps):
            observation = next_observations(sim)
            t1 = time.perf_counter()
            timing["simulation_s"] += t1 - t0
            run_left = run_timeout_s - timing["detector_s"]
            budget = min(step_timeout_s, run_left)
            deadline = time.monotonic() + budget
            try:
                protocol.write_all(to_child, protocol.encode_step(
                    observation, episode_start if step == 0 else not_start), deadline, tick)
                decision = protocol.read_reply(from_child, batch, deadline, tick)
            except protocol.DetectorTimeoutError:
                which = "step_timeout_s" if budget == step_timeout_s else "run_timeout_s"
                scaled = (f" (x{scale:g} for {batch} episodes per batch: "
                          f"{getattr(limits, which) * scale:g} s)" if scale > 1 else "")
                raise protocol.DetectorTimeoutError(
                    f"the detector exceeded {which}={getattr(limits, which)}{scaled} at step "
                    f"{step}") from None
            t0 = time.perf_counter()
            timing["detector_s"] += t0 - t1
            bad = (decision < 0) | (decision >= n_actions)
            if bad.any():
                raise protocol.ProtocolError(
                    f"action {decision[bad][0]} out of range at step {step}: allowed are "
                    f"0..{n_actions - 1}")
            actions[:, step] = decision
            timing["steps"] = step + 1
            tick()  # (children may grow while the detector answers every step at once)
            if watchdog.violation is not None:
                raise protocol.ProtocolError(watchdog.violation)
            if report is not None and (step + 1) % 250 == 0:
                report(250 * batch)
        protocol.write_all(to_child, protocol.STOP_MAGIC,
                           time.monotonic() + limits.step_timeout_s)
        return {"actions": actions, "error": None, "stderr": "", "timing": timing}
    except (protocol.ProtocolError, protocol.DetectorError, OSError) as exc:
        if watchdog is not None and watchdog.violation is None:
            watchdog.check()  # the tree may have just gone over: name that, not the symptom
        if watchdog is not None and watchdog.violation is not None:
            message = f"{watchdog.violation} at step {max(step, 0)}"
        elif isinstance(exc, protocol.DetectorError):
            message = str(exc)
        elif isinstance(exc, BrokenPipeError) or (
            isinstance(exc, protocol.ProtocolError) and "pipe closed" in str(exc)
        ):
            code = process.poll() if process is not None else None
            if code is None and process is not None:
                try:
                    code = process.wait(timeout=2)
                except subprocess.TimeoutExpired:
                    code = None
            if code is None:
                message = f"the detector process closed its pipes at step {max(step, 0)}"
            else:
                how = f"killed by signal {-code}" if code < 0 else f"exit code {code}"
                message = f"the detector process died at step {max(step, 0)} ({how})"
        else:
            message = str(exc)
        stderr_tail = _stderr_tail(stderr_fd) if process is not None else ""
        return {"actions": None, "error": one_line(message), "stderr": stderr_tail,
                "timing": timing}
    finally:
        if process is not None:
            if process.poll() is None:
                with contextlib.suppress(subprocess.TimeoutExpired):
                    process.wait(timeout=2)
            _kill(process)
            for pipe in (process.stdin, process.stdout):
                with contextlib.suppress(OSError):
                    pipe.close()
        os.close(stderr_fd)
        shutil.rmtree(workdir, ignore_errors=True)


def _covered(task: dict[str, Any]) -> dict[str, list[str]]:
    """The hidden paths the detector's lockdown must cover (``hide_files``, ``hide_dirs``):
    only those inside a directory it keeps, and only in the tier that covers anything."""
    if task["tier"] != "namespaces":
        return {"hide_files": [], "hide_dirs": []}
    keep = detector_paths()["keep"]
    return {"hide_files": paths_to_cover(task["hide_files"], keep),
            "hide_dirs": paths_to_cover(task["hide_dirs"], keep)}


def child_command() -> list[str]:
    """The detector process: the harness (:mod:`leaderboard.child`) in the detector
    interpreter (:func:`leaderboard.sandbox.harness_command`)."""
    return harness_command("from leaderboard.child import main; main()")


def _trusted_factory(task: dict[str, Any]) -> Callable[..., Any]:
    """The factory of a privileged reference, imported in this process (trusted code)."""
    if task["kind"] == "module":
        module = importlib.import_module(task["module"])
        return getattr(module, task["factory"])
    if task["kind"] == "file":
        namespace: dict[str, Any] = {"__name__": "privileged_reference"}
        # The hashed bytes, exactly as a sandboxed run would execute them.
        exec(compile(task["blob"], task["spec_text"], "exec"), namespace)
        return namespace[task["factory"]]
    raise EvaluationError(f"a privileged reference must be a factory spec, got {task['kind']}")


def episode_parameters(env: Any, sim: BatchSimulation) -> list[dict[str, Any]]:
    """The true plant parameters of every row of ``sim`` (after :func:`start_episodes`):
    :func:`fdi_gym.benchmark.privileged.episode_parameters` of the env's plant and the rows'
    drawn parameters."""
    return privileged_parameters(env.plant, sim.parameters)


def run_privileged_chunk(task: dict[str, Any],
                         report: Callable[[int], None] | Any = None) -> dict[str, Any]:
    """Run one chunk of a *privileged* reference in this process (trusted code, no sandbox).

    Its factory is called as::

        factory(env_id=..., observation_space=..., action_space=...,
                plant_parameters=[{parameter name: value, ...} for each batch row])

    ``plant_parameters[r]`` holds the true plant parameters of the episode in batch row ``r``
    (:func:`episode_parameters`: the fields of the env's plant parameter dataclass, with the
    episode's own values of the physical parameters the simulation draws per episode, and the
    dataclass as configured under ``"env_parameters"``). The
    detector is then driven exactly like a sandboxed one (``predict`` per step on the batch),
    and may use only these parameters and its observations. Returns what :func:`run_chunk` returns.
    """
    env = _make_env(task["env_id"])
    steps, episodes = task["episode_steps"], task["episodes"]
    batch = len(episodes)
    n_actions = int(env.action_space.n)
    sim = BatchSimulation(env.plant_spec, batch, env.plant, env.catalogue)
    actions = np.zeros((batch, steps), dtype=np.int16)
    timing = {"detector_s": 0.0, "simulation_s": 0.0, "load_s": 0.0, "steps": 0}
    step = -1
    try:
        start_episodes(sim, [tuple(e) for e in episodes])
        started = time.perf_counter()
        detector = _trusted_factory(task)(
            env_id=task["env_id"], observation_space=env.observation_space,
            action_space=env.action_space, plant_parameters=episode_parameters(env, sim))
        timing["load_s"] = time.perf_counter() - started
        state = None
        for step in range(steps):
            t0 = time.perf_counter()
            observation = next_observations(sim)
            t1 = time.perf_counter()
            decision, state = detector.predict(observation, state=state,
                                               episode_start=np.full(batch, step == 0),
                                               deterministic=True)
            timing["simulation_s"] += t1 - t0
            timing["detector_s"] += time.perf_counter() - t1
            decision = np.asarray(decision)
            if decision.shape != (batch,) or decision.dtype.kind not in "iu":
                raise protocol.ProtocolError(
                    f"predict returned {decision.dtype} {decision.shape} at step {step}; "
                    f"expected integers of shape ({batch},)")
            bad = (decision < 0) | (decision >= n_actions)
            if bad.any():
                raise protocol.ProtocolError(f"action {decision[bad][0]} out of range at step "
                                             f"{step}: allowed are 0..{n_actions - 1}")
            actions[:, step] = decision
            timing["steps"] = step + 1
            if report is not None and (step + 1) % 250 == 0:
                report(250 * batch)
    except Exception as exc:  # a failing reference is a failed run, recorded like any other
        return {"actions": None, "timing": timing,
                "error": f"the privileged reference failed at step {max(step, 0)}: "
                         f"{type(exc).__name__}: {exc}"}
    return {"actions": actions, "error": None, "timing": timing}


def _run_one(task: dict[str, Any], report: Callable[[int], None] | Any = None) -> dict[str, Any]:
    runner = run_privileged_chunk if task["tier"] == PRIVILEGED_TIER else run_chunk
    return runner(task, report)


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
        head = subprocess.run(["git", "-C", str(REPO_ROOT), "rev-parse", "HEAD"],
                              capture_output=True, text=True, timeout=10, check=True)
        dirty = subprocess.run(["git", "-C", str(REPO_ROOT), "status", "--porcelain",
                                "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=True)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def _finite(value: float) -> float | None:
    return None if value is None or (isinstance(value, float) and math.isnan(value)) \
        else float(value)


# -- the run ----------------------------------------------------------------------------------
def _record_value(key: str, value: float) -> Any:
    if key == "detected":  # a flag for faulty episodes, undefined for fault-free ones
        return None if math.isnan(value) else bool(value)
    return _finite(value)


def episode_records(plan: SplitPlan, actions: np.ndarray, values: dict[str, np.ndarray],
                    class_names: tuple[str, ...]) -> list[dict[str, Any]]:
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


def default_name(submission: SubmissionSpec) -> str:
    """Row name when none is given: the factory name, or the model file's stem."""
    return submission.factory or Path(submission.source).stem


def _truth(plan: SplitPlan) -> tuple[np.ndarray, np.ndarray]:
    """``(fault_class, onset_step)`` per episode, in index order (onset -1 if fault-free)."""
    fault_class = np.array([e.scenario.fault_class for e in plan.episodes], dtype=np.int64)
    onset = np.array([e.scenario.truth_onset_step for e in plan.episodes], dtype=np.int64)
    return fault_class, onset


def _env_and_plan(env_id: str, options: EvalOptions
                  ) -> tuple[Any, SplitPlan, int, BenchmarkZone, tuple[int, ...]]:
    env = _make_env(env_id)
    catalogue = env.catalogue
    official_steps = fdi_gym.SPECS[env_id].episode_steps
    steps = official_steps if options.episode_steps is None else int(options.episode_steps)
    zone = env.benchmark_zone
    window = env.class_window_steps
    if steps != official_steps:
        first, last = catalogue.onset_range
        if not first < steps:
            raise EvaluationError(
                f"episode_steps={steps} is too short for {env_id}: onsets start at step {first}")
        catalogue = dataclasses.replace(catalogue, onset_range=(first, min(last, steps - 1)))
        zone = BenchmarkZone(t_on=min(zone.t_on, first), t_hor=steps - 1)
    else:
        try:
            check_detection_window(catalogue.onset_range, zone, window, env_id)
        except ValueError as exc:
            raise EvaluationError(str(exc)) from None
    plan = plan_split(env_id, catalogue, options.split, suite=options.suite,
                      n_episodes=options.n_episodes, public_test=options.public_test,
                      paper_scenarios=env.plant_spec.paper_scenarios or None)
    for episode in plan.episodes:
        scenario = episode.scenario
        if scenario.fault_class and not zone.t_on <= scenario.onset_step <= zone.t_hor:
            raise EvaluationError(
                f"scenario {scenario.name!r} has its onset outside the scored zone "
                f"[{zone.t_on}, {zone.t_hor}] of {steps}-step episodes")
    if steps != official_steps or int(options.chunk_episodes) != CHUNK_EPISODES:
        plan = dataclasses.replace(plan, official=False)
    if plan.official:
        # The promise "no observation-ignoring policy scores above 0" on this very split.
        bound = blind_policy_bound(*_truth(plan), zone, window)
        if bound.isolation_score > 0:
            raise EvaluationError(
                f"{env_id}/{plan.split}: an observation-ignoring policy would score "
                f"{bound.isolation_score:.6f} > 0 on this split (its onsets cluster); choose "
                "another secret")
    return env, plan, steps, zone, window


@dataclass(frozen=True)
class PreparedRun:
    """Everything a run needs, before any detector process starts."""

    submission: SubmissionSpec
    env_id: str
    env: Any
    plan: SplitPlan
    steps: int
    zone: BenchmarkZone
    #: The window of every class id, ``(W, W_1, ..., W_n)`` (``env.class_window_steps``).
    detection_window_steps: tuple[int, ...]
    tier: str
    tier_note: str
    tasks: list[dict[str, Any]]
    #: The tier asked for (``EvalOptions.tier``; None: the strongest available). A backend
    #: whose workers are other machines lets each worker choose then (see
    #: :mod:`leaderboard.engine`).
    tier_requested: str | None = None
    #: ``EvalOptions.chunk_episodes`` (recorded with the run).
    chunk_episodes: int = CHUNK_EPISODES
    #: When the run was prepared (UTC, ISO 8601).
    started_at: str = ""


def hidden_paths(store_path: str | os.PathLike[str] | None) -> tuple[list[str], list[str]]:
    """``(files, directories)`` no detector may see: the test secret file, and every store
    location (the given one, ``$FDI_LEADERBOARD_STORE``, the default under the home
    directory) with its companion files (journal, WAL) and its directory -- covering the
    directory also hides a journal created after the detector started."""
    stores = {str(default_store_path()),
              str(Path.home() / ".local" / "share" / "fdi-gym" / "leaderboard.sqlite")}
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
STORE_ADVICE = ("put the store in a folder of its own, e.g. ~/.local/share/fdi-gym/ (the "
                "default, ~/.local/share/fdi-gym/leaderboard.sqlite) or a new empty folder "
                "({option}NEW_FOLDER/runs.sqlite)")


def hidden_reasons(store_path: str | os.PathLike[str] | None) -> dict[str, str]:
    """:func:`hidden_paths`, each mapped to why it is hidden and what to do: what a refused
    spec's message says (a store's folder is hidden whole, so a detector file or a package
    in it cannot be read; the usual cause is ``--store NAME`` in the detector's own folder or
    ``$FDI_LEADERBOARD_STORE`` next to the checkout)."""
    given = os.path.realpath(store_path) if store_path else None
    from_env = os.environ.get(DEFAULT_STORE_ENV)
    reasons = {os.path.realpath(path): f"it is the test-split secret (${SECRET_FILE_ENV})"
               for path in secret_paths()}
    for store in sorted({str(default_store_path()), str(store_path or ""),
                         str(Path.home() / ".local" / "share" / "fdi-gym" / "leaderboard.sqlite")}
                        - {""}):
        real = os.path.realpath(store)
        source = ("--store" if real == given
                  else f"${DEFAULT_STORE_ENV}" if from_env and real == os.path.realpath(from_env)
                  else "the default store")
        for suffix in ("", *COMPANION_SUFFIXES):
            reasons.setdefault(real + suffix, f"it is the run store {store} ({source}) or "
                                              "one of its journal files")
        reasons.setdefault(os.path.dirname(real), (
            f"it is in {os.path.dirname(real)}, the folder of the run store {store} ({source}); "
            "a store's whole folder is hidden from detectors (its journal appears there during "
            "a run), so no detector file or package may share it: " + STORE_ADVICE.format(
                option=f"{DEFAULT_STORE_ENV}=" if source.startswith("$") else "--store ")))
    return reasons


def resolve_submission(spec: str, store_path: str | os.PathLike[str] | None) -> SubmissionSpec:
    """``spec`` resolved as the detector process will load it: no file in a hidden location
    (:func:`hidden_paths`, refused with :func:`hidden_reasons`), module specs looked up on the
    detector interpreter's sys.path."""
    files, directories = hidden_paths(store_path)
    reasons = hidden_reasons(store_path)
    hidden = {path: reasons.get(os.path.realpath(path), "a location hidden from detectors")
              for path in [*files, *directories]}
    return resolve_spec(spec, hidden=hidden, search_path=detector_paths()["sys_path"])


def prepare(spec: str | SubmissionSpec, env_id: str, options: EvalOptions) -> PreparedRun:
    """Resolve the spec, plan the split and cut it, in the plan's row order, into chunk tasks
    for :func:`run_chunk` (or :func:`run_privileged_chunk`)."""
    submission = (spec if isinstance(spec, SubmissionSpec)
                  else resolve_submission(spec, options.store_path))
    env, plan, steps, zone, window = _env_and_plan(env_id, options)
    if options.privileged:
        if submission.kind not in ("file", "module"):
            raise EvaluationError(
                f"a privileged reference must be a factory spec (file.py:factory or "
                f"module:factory), got a {submission.kind} spec: {submission.text}")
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
                f"{conflict}; {STORE_ADVICE.format(option='--store ')}")
    base_task = {
        "env_id": env_id, "episode_steps": steps, "kind": submission.kind,
        "spec_text": submission.text, "module": submission.module,
        "factory": submission.factory, "source": submission.source, "blob": submission.blob,
        "submission_sha256": submission.sha256,
        "tier": tier, "hide_files": hide_files, "hide_dirs": hide_dirs,
        "limits": options.limits.as_dict(),
    }
    episodes = [(e.index, e.seed, e.scenario)
                for e in (plan.episodes[index] for index in plan.row_order)]
    size = int(options.chunk_episodes)
    if size < 1:
        raise EvaluationError(f"chunk_episodes must be >= 1, got {options.chunk_episodes!r}")
    if not episodes:
        raise EvaluationError(f"{env_id}/{plan.split}: no episodes to run")
    tasks, first = [], 0
    for chunk in chunk_sizes(len(episodes), size):
        tasks.append(dict(base_task, episodes=episodes[first:first + chunk]))
        first += chunk
    return PreparedRun(submission, env_id, env, plan, steps, zone, window, tier, tier_note,
                       tasks, None if options.privileged else options.tier, size, _now())


def evaluate(spec: str | SubmissionSpec, env_id: str, options: EvalOptions | None = None,
             name: str | None = None, backend: Any = None) -> dict[str, Any]:
    """Evaluate ``spec`` on ``env_id``; returns the run record (JSON-serialisable).

    A failing detector gives ``status == "failed"`` and a ``message``; the metrics are then
    absent. Bad requests (unknown env, bad spec, test split without secret) raise.
    ``backend``: a :mod:`leaderboard.engine` backend to run the chunks on (None: local
    processes, ``options.jobs`` of them, for this run alone).
    """
    from leaderboard import engine

    options = options or EvalOptions()
    if name is not None:
        check_name(name)
    prepared = prepare(spec, env_id, options)
    if backend is not None:
        return next(engine.execute([prepared], [name], backend, options.progress))
    with engine.opened("local", options.jobs) as local:
        return next(engine.execute([prepared], [name], local, options.progress))


def _weakest_tier(tiers: set[str]) -> str:
    order = [PRIVILEGED_TIER, *TIERS]
    return max(tiers, key=order.index)


def finish_run(prepared: PreparedRun, name: str | None, results: list[dict[str, Any]],
               wall_s: float, jobs: int, backend: str = "local") -> dict[str, Any]:
    """The run record of ``prepared`` from its chunks' ``results`` (in chunk order): the
    metadata, then either the first failed chunk's message or the records and aggregates
    (episodes in index order). ``wall_s``: from the start of the command's schedule to the
    run's last chunk; ``jobs``: the workers that served the schedule."""
    row_name = check_name(default_name(prepared.submission) if name is None else name)
    submission, env, plan, steps, zone = (prepared.submission, prepared.env, prepared.plan,
                                          prepared.steps, prepared.zone)
    tasks = prepared.tasks
    chunk_tiers = {r["tier"] for r in results if r.get("tier")}
    tier, tier_note = prepared.tier, prepared.tier_note
    if chunk_tiers:  # chosen by each worker (a backend of other machines)
        tier = _weakest_tier(chunk_tiers)
        tier_note = ("chosen per worker" if len(chunk_tiers) == 1 else
                     f"chosen per worker; chunks ran in {sorted(chunk_tiers)}, the weakest "
                     "is recorded")
    run: dict[str, Any] = {
        "env_id": prepared.env_id,
        "env_version": prepared.env_id.rsplit("-", 1)[-1],
        "split": plan.split,
        "suite": plan.suite,
        "detector": submission.text,
        "name": row_name,
        "submission_kind": submission.kind,
        "submission_sha256": submission.sha256,
        "n_episodes": len(plan.episodes),
        "episode_steps": steps,
        "benchmark_zone": [zone.t_on, zone.t_hor],
        "official": plan.official,
        "public": plan.public,
        "seed_commitment": plan.commitment,
        "isolation_tier": tier,
        "isolation_note": tier_note,
        "privileged": tier == PRIVILEGED_TIER,
        "scoring": {"version": SCORING_VERSION,
                    "detection_window_steps": prepared.detection_window_steps[0],
                    "class_window_steps": list(prepared.detection_window_steps),
                    "ranking_metric": METRICS[0].name},
        "limits": dict(tasks[0]["limits"]),
        "versions": package_versions(),
        "git_commit": git_commit(),
        "started_at": prepared.started_at,
        "finished_at": _now(),
        "backend": backend,
        "jobs": jobs,
        "chunk_episodes": prepared.chunk_episodes,
        "timing": {
            "wall_s": wall_s,
            "detector_s": sum(r["timing"]["detector_s"] for r in results),
            "simulation_s": sum(r["timing"]["simulation_s"] for r in results),
            "load_s": sum(r["timing"]["load_s"] for r in results),
            "batch_steps": sum(r["timing"]["steps"] for r in results),
        },
    }
    errors = [i for i, r in enumerate(results) if r["error"] is not None]
    if errors:
        i = errors[0]
        run.update(status="failed", episodes=[], aggregate=None,
                   message=failure_message(f"chunk {i + 1} of {len(tasks)} "
                                           f"({len(tasks[i]['episodes'])} episodes)", results[i]))
        return run
    # Rows back to episode indices: everything below is in index order.
    actions = np.zeros((len(plan.episodes), steps), dtype=np.int16)
    for task, result in zip(tasks, results, strict=True):
        actions[[index for index, _, _ in task["episodes"]]] = result["actions"]
    fault_class, onset = _truth(plan)
    values = episode_values(Decisions(actions, fault_class, onset, zone,
                                      prepared.detection_window_steps))
    run.update(status="ok", message="",
               episodes=episode_records(plan, actions, values, env.catalogue.class_names),
               aggregate=summarise_values(values, fault_class))
    return run


def failure_message(where: str, result: dict[str, Any]) -> str:
    """The stored message of a failed chunk (``where``: which chunk): one sanitised line (the
    detector wrote part of it), what failed first, then the end of the detector's stderr, at
    most :data:`leaderboard.untrusted.MESSAGE_LIMIT` characters."""
    head = one_line(f"{where}: {result['error']}", MESSAGE_LIMIT * 2 // 3)
    room = MESSAGE_LIMIT - len(head) - len(" -- detector stderr: ...")
    tail = result.get("stderr", "")
    if tail and room > 0:
        head += " -- detector stderr: " + (tail if len(tail) <= room else "..." + tail[-room:])
    return head


def summary(run: dict[str, Any]) -> str:
    """A one-screen text summary of a run."""
    lines = [f"{run['name']} ({run['detector']}) on {run['env_id']} / {run['split']}"
             f" [{run['suite']}], {run['n_episodes']} episodes x {run['episode_steps']} steps,"
             f" isolation tier: {run['isolation_tier']}"
             + ("" if run["official"] else "  (NOT OFFICIAL)")
             + ("  (public seeds)" if run["split"] == "test" and run["public"] else "")]
    if run["status"] != "ok":
        lines.append(f"FAILED: {run['message']}")
        return terminal_text("\n".join(lines))  # names, spec and message are untrusted
    macro = run["aggregate"]["macro"]

    def fmt(value: Any, spec: str = ".3f") -> str:
        return "-" if value is None else format(value, spec)

    lines.append(
        f"isolation score {fmt(macro['isolation_score'])} (ranking)   detection score "
        f"{fmt(macro['detection_score'])}   fault-free episodes alarmed "
        f"{fmt(macro['fault_free_alarm_share'], '.2f')}   false alarms/1000 fault-free steps "
        f"{fmt(macro['false_alarms_per_1000_steps'], '.2f')}")
    lines.append(
        f"r_fd {fmt(macro['r_fd'])}   r_td {fmt(macro['r_td'])}   detected "
        f"{fmt(macro['detected_share'], '.2f')}   median t_dt {fmt(macro['t_dt_median'], '.0f')}"
        f" steps   window W = {run['scoring']['detection_window_steps']} steps   wall "
        f"{run['timing']['wall_s']:.1f} s")
    lines.append(f"{'class':<22}{'n':>4}{'term':>8}{'I':>6}{'r_fd':>7}{'r_td':>7}{'det':>6}"
                 f"{'t_dt':>7}{'iso_acc':>8}")
    names = {r["fault_class"]: r["fault_name"] for r in run["episodes"]}
    for key, entry in run["aggregate"]["per_class"].items():
        lines.append(
            f"{key + ' ' + names.get(int(key), ''):<22.22}{entry['n_episodes']:>4}"
            f"{fmt(entry['isolation_score']):>8}{fmt(entry['isolation_credit'], '.2f'):>6}"
            f"{fmt(entry['r_fd'], '.2f'):>7}{fmt(entry['r_td'], '.2f'):>7}"
            f"{fmt(entry['detected_share'], '.2f'):>6}{fmt(entry['t_dt_median'], '.0f'):>7}"
            f"{fmt(entry['isolation_accuracy'], '.2f'):>8}")
    return terminal_text("\n".join(lines))


def to_json(run: dict[str, Any]) -> str:
    return json.dumps(run, indent=1, sort_keys=False, allow_nan=False)
