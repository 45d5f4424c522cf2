"""Where the CLI's evaluation time goes, part by part, from one run of this script.

    python -m benchmarks.breakdown [--repeats 3] [--json out.json]

Each part is timed on its own, the median of ``repeats`` (fresh processes where a part is a
process start):

* ``interpreter``: ``python -I -c pass``;
* ``CLI imports``: ``python -c "import leaderboard.__main__"`` minus the interpreter;
* ``numba cache load``: a fresh process's first reset and step of every env (its compiled
  step from the in-tree cache) after ``import fdi_gym``;
* ``worker start``: a spawned worker process of the local backend, until it has imported
  the chunk runner (what each ``--jobs`` worker costs once per command);
* ``tier probe`` and ``detector paths``: the two sandbox probes, once per command;
* ``detector start-up``: a chunk of one step (``load_s`` of the run record: the sandboxed
  detector process until its factory returned), for never-alarm (sandbox set-up and the
  harness) and the CUSUM reference (plus its imports, numba's cache loads and the factory),
  per env, in the strongest tier and in the ``process`` tier (no sandbox set-up);
* ``round trip``: per step of a 5000-step, 128-episode chunk of never-alarm (the evaluator's
  wait for a detector that does nothing), and the protocol alone against an echo process
  (evaluator side: encode, write, poll, read; child side: decode, copy, check, encode);
* ``simulation``: per step of that chunk (the evaluator's ``BatchSimulation`` at 128 rows);
* ``CUSUM per step``: the detector's compute plus the round trip, per env;
* ``store write``: one ``Store.add`` of a 512-episode run record;
* ``scoring``: the driver's work on a 512-episode run once its chunks are back (records,
  metrics, aggregates: ``finish_run``).

Then the floor of the official CUSUM submission on this machine: the sum over its chunks of
the parts no schedule removes (the CUSUM's steps, the simulation, the detector start-up),
spread over the cores, plus what the driver does (interpreter, imports, probes, one worker
start, scoring, the store writes).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import fdi_gym
from fdi_gym.benchmark.splits import CHUNK_EPISODES, OFFICIAL_EPISODES, official_episodes
from leaderboard.evaluate import EvalOptions, prepare, run_chunk

REPO = Path(__file__).resolve().parent.parent
NEVER = "baselines.reference.trivial:never_alarm"
CUSUM = "baselines.reference.cusum:cusum"
STEPS = 5000

ECHO_CHILD = r"""
import os, sys
import numpy as np
sys.path.insert(0, {repo!r})
from leaderboard import protocol
batch, obs_dim = {batch}, {obs_dim}
obs_bytes = 4 * batch * obs_dim
actions = np.zeros(batch, dtype=np.int64)
while True:
    if protocol.read_exact(0, 4) == protocol.STOP_MAGIC:
        break
    payload = protocol.read_exact(0, obs_bytes + batch)
    if {full}:
        observation = np.frombuffer(payload[:obs_bytes], dtype="<f4").reshape(batch, obs_dim)
        start = np.frombuffer(payload[obs_bytes:], dtype=np.uint8).astype(bool)
        observation = observation.copy()
        decision = actions.astype(np.int64)
        bad = (decision < 0) | (decision >= 16)
        bad.any()
        protocol.write_all(1, protocol.encode_ok(decision))
    else:
        os.write(1, b"\x00" + bytes(8 * batch))
"""


def median_of(repeats: int, measure: Callable[[], float]) -> float:
    return statistics.median(measure() for _ in range(repeats))


def wall_of(command: list[str], cwd: Path = REPO) -> float:
    start = time.perf_counter()
    subprocess.run(command, cwd=cwd, check=True, capture_output=True)
    return time.perf_counter() - start


def python_stamp(code: str) -> float:
    """Seconds a fresh interpreter reports for ``code`` (which prints one float)."""
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, check=True, capture_output=True, text=True
    )
    return float(done.stdout.strip().splitlines()[-1])


FIRST_STEPS = """
import time
import gymnasium as gym, fdi_gym
start = time.perf_counter()
for env_id in fdi_gym.SPECS:
    env = gym.make(env_id)
    env.reset(seed=0)
    env.step(0)
print(time.perf_counter() - start)
"""

WORKER_START = """
import concurrent.futures, multiprocessing, time
import leaderboard.engine
start = time.perf_counter()
with concurrent.futures.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) \
        as pool:
    # Unpickling the call imports the chunk runner's module in the worker.
    pool.submit(leaderboard.engine._init_worker, None).result()
    print(time.perf_counter() - start)
"""

PROBES = """
import time
from leaderboard.sandbox import detector_paths, strongest_tier
start = time.perf_counter(); strongest_tier(); probe = time.perf_counter() - start
start = time.perf_counter(); detector_paths(); paths = time.perf_counter() - start
print(probe, paths)
"""


def chunk(spec: str, env_id: str, steps: int, tier: str | None = None) -> dict[str, float]:
    """One chunk of ``CHUNK_EPISODES`` dev episodes, ``steps`` steps: its timing."""
    prepared = prepare(spec, env_id, EvalOptions(progress=False, tier=tier))
    result = run_chunk(dataclasses.replace(prepared.tasks[0], episode_steps=steps))
    if result.error is not None:
        raise RuntimeError(f"{spec} on {env_id}: {result.error}")
    return dataclasses.asdict(result.timing)


def protocol_round_trip(full: bool, obs_dim: int, steps: int = STEPS) -> float:
    """Seconds per round trip of the protocol functions against an echo process (``full``:
    the child decodes, copies, checks and encodes as the harness does)."""
    import numpy as np

    from leaderboard import protocol

    code = ECHO_CHILD.format(repo=str(REPO), batch=CHUNK_EPISODES, obs_dim=obs_dim, full=full)
    child = subprocess.Popen(
        [sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE
    )
    to_child, from_child = child.stdin.fileno(), child.stdout.fileno()
    os.set_blocking(to_child, False)
    observation = np.random.default_rng(0).random((CHUNK_EPISODES, obs_dim), np.float32)
    start_flags = np.zeros(CHUNK_EPISODES, dtype=np.uint8)
    try:
        for rounds in (200, steps):  # the first loop waits for the child's imports
            start = time.perf_counter()
            for _ in range(rounds):
                deadline = time.monotonic() + 5.0
                protocol.write_all(
                    to_child, protocol.encode_step(observation, start_flags), deadline, lambda: None
                )
                protocol.read_reply(from_child, CHUNK_EPISODES, deadline, lambda: None)
            elapsed = time.perf_counter() - start
        protocol.write_all(to_child, protocol.STOP_MAGIC, time.monotonic() + 5.0)
    finally:
        child.wait(timeout=10)
    return elapsed / steps


def store_write(episodes: int = OFFICIAL_EPISODES["test"]) -> float:
    """Seconds of one ``Store.add`` of a run record with ``episodes`` episode records."""
    from leaderboard.store import Store

    run = {
        "name": "timing",
        "detector": NEVER,
        "submission_kind": "module",
        "submission_sha256": "0" * 64,
        "env_id": "X-v0",
        "env_version": "v0",
        "split": "test",
        "suite": "drawn",
        "n_episodes": episodes,
        "episode_steps": STEPS,
        "official": True,
        "public": True,
        "seed_commitment": "0" * 64,
        "isolation_tier": "namespaces",
        "started_at": "",
        "finished_at": "",
        "status": "ok",
        "message": "",
        "git_commit": "",
        "limits": {},
        "versions": {},
        "aggregate": {
            "macro": {"isolation_score": 0.5, "detection_score": 0.5},
            "per_class": {str(c): {"r_fd": 0.1} for c in range(16)},
        },
        "episodes": [
            {
                "index": i,
                "seed": i,
                "scenario": "nominal",
                "fault_class": 0,
                "r_fd": 0.001 * i,
                "r_td": None,
                "t_dt": None,
                "isolation_term": -0.001 * i,
            }
            for i in range(episodes)
        ],
    }
    with tempfile.TemporaryDirectory() as tmp:
        store = Store(Path(tmp) / "runs.sqlite")
        store.add(dict(run, name="warm"))
        start = time.perf_counter()
        store.add(run)
        return time.perf_counter() - start


def scoring(env_id: str) -> float:
    """Seconds the driver spends on one official test run once its chunks are back
    (:func:`leaderboard.results.finish_run`: records, metrics, aggregates)."""
    import numpy as np

    from leaderboard.records import ChunkResult, ChunkTiming
    from leaderboard.results import finish_run

    prepared = prepare(NEVER, env_id, EvalOptions(split="test", public_test=True, progress=False))
    timing = ChunkTiming(steps=STEPS)
    results = [
        ChunkResult(
            actions=np.zeros((len(task.episodes), STEPS), dtype=np.int16), error=None, timing=timing
        )
        for task in prepared.tasks
    ]
    start = time.perf_counter()
    finish_run(prepared, "timing", results, wall_s=0.0, jobs=1)
    return time.perf_counter() - start


def measure(repeats: int) -> dict[str, Any]:
    from leaderboard.sandbox import strongest_tier

    out: dict[str, Any] = {
        "envs": list(fdi_gym.SPECS),
        "cores": os.cpu_count(),
        "tier": strongest_tier()[0],
    }
    interpreter = median_of(repeats, lambda: wall_of([sys.executable, "-I", "-c", "pass"]))
    out["interpreter_s"] = interpreter
    out["cli_imports_s"] = (
        median_of(repeats, lambda: wall_of([sys.executable, "-c", "import leaderboard.__main__"]))
        - interpreter
    )
    out["numba_cache_load_s"] = median_of(repeats, lambda: python_stamp(FIRST_STEPS))
    out["worker_start_s"] = median_of(repeats, lambda: python_stamp(WORKER_START))
    probes = [
        subprocess.run(
            [sys.executable, "-c", PROBES], cwd=REPO, check=True, capture_output=True, text=True
        ).stdout.split()
        for _ in range(repeats)
    ]
    out["tier_probe_s"] = statistics.median(float(p[0]) for p in probes)
    out["detector_paths_s"] = statistics.median(float(p[1]) for p in probes)
    per_env: dict[str, Any] = {}
    for env_id in fdi_gym.SPECS:
        env = {}
        for label, spec in (("never_alarm", NEVER), ("cusum", CUSUM)):
            for tier in (None, "process"):
                key = f"{label}_load_s" + ("_process_tier" if tier else "")
                env[key] = median_of(
                    repeats, lambda s=spec, e=env_id, t=tier: chunk(s, e, 1, t)["load_s"]
                )
        never = chunk(NEVER, env_id, STEPS)
        env["round_trip_s_per_step"] = never["detector_s"] / STEPS
        env["simulation_s_per_step"] = never["simulation_s"] / STEPS
        cusum = chunk(CUSUM, env_id, STEPS)
        env["cusum_s_per_step"] = cusum["detector_s"] / STEPS
        env["cusum_simulation_s_per_step"] = cusum["simulation_s"] / STEPS
        obs_dim = len(fdi_gym.SPECS[env_id].make_plant().observation_names)
        env["protocol_evaluator_side_s"] = protocol_round_trip(False, obs_dim)
        env["protocol_with_child_side_s"] = protocol_round_trip(True, obs_dim)
        per_env[env_id] = env
    out["per_env"] = per_env
    out["store_write_s"] = median_of(repeats, store_write)
    out["scoring_s"] = {
        env_id: median_of(repeats, lambda e=env_id: scoring(e)) for env_id in fdi_gym.SPECS
    }
    chunks = {
        env_id: (official_episodes(env_id, "dev") + official_episodes(env_id, "test"))
        // CHUNK_EPISODES
        for env_id in fdi_gym.SPECS
    }
    chunk_s = {
        env_id: STEPS * (e["cusum_s_per_step"] + e["cusum_simulation_s_per_step"])
        + e["cusum_load_s"]
        for env_id, e in per_env.items()
    }
    out["cusum_chunk_s"] = chunk_s
    driver = (
        out["interpreter_s"]
        + out["cli_imports_s"]
        + out["tier_probe_s"]
        + out["detector_paths_s"]
        + out["worker_start_s"]
        + 2 * len(per_env) * out["store_write_s"]
        + sum(out["scoring_s"].values())
    )
    out["driver_once_s"] = driver
    out["floor_s"] = driver + sum(chunk_s[e] * n for e, n in chunks.items()) / (os.cpu_count() or 1)
    out["chunks"] = chunks
    return out


def report(result: dict[str, Any]) -> str:
    ms = 1000.0
    lines = [
        f"fdi-gym evaluation breakdown: {result['cores']} cores, tier {result['tier']}, "
        f"envs {', '.join(result['envs'])}",
        "",
        "| part | time |",
        "|---|---|",
        f"| interpreter start (`python -I -c pass`) | {result['interpreter_s'] * ms:.0f} ms |",
        f"| CLI imports (`import leaderboard.__main__`) | {result['cli_imports_s'] * ms:.0f} ms |",
        f"| numba cache load (first reset + step of every env, fresh process) | "
        f"{result['numba_cache_load_s'] * ms:.0f} ms |",
        f"| local worker start (spawn + imports), once per worker and command | "
        f"{result['worker_start_s'] * ms:.0f} ms |",
        f"| tier probe, once per command | {result['tier_probe_s'] * ms:.0f} ms |",
        f"| detector paths probe, once per command | {result['detector_paths_s'] * ms:.0f} ms |",
        f"| store write of a 512-episode run | {result['store_write_s'] * ms:.0f} ms |",
    ]
    lines += [
        f"| {env_id}: scoring a 512-episode run (driver, `finish_run`) | {seconds * ms:.0f} ms |"
        for env_id, seconds in result["scoring_s"].items()
    ]
    for env_id, env in result["per_env"].items():
        lines += [
            f"| {env_id}: detector start-up, never-alarm ({result['tier']} / process tier) | "
            f"{env['never_alarm_load_s'] * ms:.0f} / "
            f"{env['never_alarm_load_s_process_tier'] * ms:.0f} ms |",
            f"| {env_id}: detector start-up, CUSUM ({result['tier']} / process tier) | "
            f"{env['cusum_load_s'] * ms:.0f} / {env['cusum_load_s_process_tier'] * ms:.0f} ms |",
            f"| {env_id}: round trip per step, never-alarm, 128 episodes | "
            f"{env['round_trip_s_per_step'] * 1e6:.0f} us |",
            f"| {env_id}: protocol alone per round trip (echo child: raw / as the harness) | "
            f"{env['protocol_evaluator_side_s'] * 1e6:.0f} / "
            f"{env['protocol_with_child_side_s'] * 1e6:.0f} us |",
            f"| {env_id}: simulation per step, 128 rows | "
            f"{env['simulation_s_per_step'] * 1e6:.0f} us |",
            f"| {env_id}: CUSUM per step (its compute + round trip) | "
            f"{env['cusum_s_per_step'] * 1e6:.0f} us |",
            f"| {env_id}: one CUSUM chunk (start-up + 5000 x (CUSUM + simulation)) | "
            f"{result['cusum_chunk_s'][env_id]:.2f} s |",
        ]
    n_chunks = sum(result["chunks"].values())
    lines += [
        "",
        f"Floor of the official CUSUM submission ({n_chunks} chunks): "
        f"{result['driver_once_s']:.1f} s once (interpreter, imports, probes, one "
        f"worker start, scoring and the store writes) + the chunks spread over "
        f"{result['cores']} cores = {result['floor_s']:.1f} s",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.breakdown", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    result = measure(args.repeats)
    print(report(result))
    if args.json:
        args.json.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
