"""The official submission's wall time as the CLI gives it (issue 12's constraint).

    python -m benchmarks.cli                        # this checkout, 3 runs
    python -m benchmarks.cli --runs 5 --json out.json
    python -m benchmarks.cli --checkout OLD --checkout . --runs 3   # alternating, back to back
    python -m benchmarks.cli --backend local --backend ray   # Ray's overhead, alternating

Each run is ``python -m leaderboard submit baselines.reference.cusum:cusum --name x --store S
--public-test --no-progress`` as a subprocess of this one, in the checkout's directory (so
``python -m leaderboard`` imports that checkout's code), with a fresh store: interpreter
start, imports, every env's dev and test split, the store writes. The per-run figures come
from the store that run wrote (the run records' ``timing``: summed over chunks). With several
checkouts the runs alternate (A, B, A, B, ...), so load from other processes hits both alike.
The CPU time is the CLI's process tree: with ``--backend ray`` the chunks run in Ray's worker
processes, which are not its children, so that figure leaves them out.
"""

from __future__ import annotations

import argparse
import json
import os
import sqlite3
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
SPEC = "baselines.reference.cusum:cusum"
#: Issue 12's target for the official CUSUM submission from the CLI (set when it was 580
#: episodes on two envs).
TARGET_S = 20.0


#: Runs a command as its child and reports the peak RSS of its descendants (the leaderboard
#: evaluator, its workers and detector processes). A small wrapper, because the timing
#: process's own RUSAGE_CHILDREN would count the forked copy of itself before the exec.
PEAK_RSS_WRAPPER = (
    "import resource, subprocess, sys; code = subprocess.call(sys.argv[1:]); "
    "print('peak_rss_kib', resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, "
    "file=sys.stderr); sys.exit(code)"
)


def submit_command(backend: str = "local", extra: tuple[str, ...] = ()) -> list[str]:
    """The timed command, without the store (added per run)."""
    command = [
        "-m",
        "leaderboard",
        "submit",
        SPEC,
        "--name",
        "x",
        "--public-test",
        "--no-progress",
        *extra,
    ]
    return command + (["--backend", backend] if backend != "local" else [])


def time_submit(
    checkout: Path,
    backend: str = "local",
    python: str = sys.executable,
    extra: tuple[str, ...] = (),
) -> dict[str, Any]:
    """One timed run of :func:`submit_command` in ``checkout``: wall and CPU time of the
    process tree, and per run (env, split) the records' timing sums."""
    with tempfile.TemporaryDirectory(prefix="fdi-cli-") as tmp:
        store = Path(tmp) / "store" / "runs.sqlite"
        command = [python, *submit_command(backend, extra), "--store", str(store)]
        before = os.times()
        start = time.perf_counter()
        done = subprocess.run(
            [python, "-c", PEAK_RSS_WRAPPER, *command], cwd=checkout, capture_output=True, text=True
        )
        wall = time.perf_counter() - start
        after = os.times()
        peak_kib = max(
            [
                int(line.split()[1])
                for line in done.stderr.splitlines()
                if line.startswith("peak_rss_kib ")
            ]
            or [0]
        )
        if done.returncode != 0:
            raise RuntimeError(
                f"{' '.join(command)} failed ({done.returncode}): "
                f"{(done.stderr or done.stdout)[-600:]}"
            )
        runs = []
        with sqlite3.connect(store) as connection:
            for (run_json,) in connection.execute("SELECT run_json FROM runs ORDER BY id"):
                run = json.loads(run_json)
                runs.append(
                    {
                        "env_id": run["env_id"],
                        "split": run["split"],
                        "episodes": run["n_episodes"],
                        "timing": run["timing"],
                        "chunks": -(-run["n_episodes"] // run["chunk_episodes"]),
                        "isolation_score": run["aggregate"]["macro"]["isolation_score"],
                    }
                )
    cpu = (
        after.children_user - before.children_user + after.children_system - before.children_system
    )
    return {
        "checkout": str(checkout),
        "backend": backend,
        "wall_s": wall,
        "cpu_s": cpu,
        "peak_rss_mib": peak_kib / 1024,
        "episodes": sum(r["episodes"] for r in runs),
        "chunks": sum(r["chunks"] for r in runs),
        "envs": len({r["env_id"] for r in runs}),
        "runs": runs,
        "command": "python " + " ".join(submit_command(backend, extra)) + " --store S",
    }


def describe(result: dict[str, Any]) -> str:
    parts = []
    for key in ("load_s", "detector_s", "simulation_s"):
        parts.append(f"{key[:-2]} {sum(r['timing'][key] for r in result['runs']):.1f} s")
    return (
        f"{result['wall_s']:.1f} s wall, {result['cpu_s']:.1f} s CPU, {result['episodes']} "
        f"episodes in {result['chunks']} chunks on {result['envs']} envs; summed over "
        f"chunks: " + ", ".join(parts)
    )


def target_line(wall_s: float, episodes: int, envs: int) -> str:
    """The issue's target, said plainly for this submission."""
    met = "met" if wall_s <= TARGET_S else "NOT met"
    return (
        f"target <= {TARGET_S:g} s from the CLI (issue 12, set for 580 episodes on 2 envs): "
        f"{met} for the current official submission ({episodes} episodes on {envs} envs): "
        f"{wall_s:.1f} s; {wall_s / episodes * 1000:.1f} s per 1000 episodes"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.cli", description=__doc__.split("\n")[0]
    )
    parser.add_argument(
        "--checkout",
        type=Path,
        action="append",
        default=None,
        help="a checkout to time (repeatable: runs alternate); default: this",
    )
    parser.add_argument("--runs", type=int, default=3, help="runs per checkout")
    parser.add_argument(
        "--backend",
        action="append",
        choices=("local", "ray"),
        default=None,
        help="backend (repeatable: runs alternate); default: local",
    )
    parser.add_argument("--json", type=Path, default=None, help="write every run as JSON")
    args = parser.parse_args(argv)
    checkouts = [c.resolve() for c in args.checkout or [REPO]]
    backends = args.backend or ["local"]
    setups = [(checkout, backend) for checkout in checkouts for backend in backends]
    results: dict[str, list[dict[str, Any]]] = {f"{c} {b}": [] for c, b in setups}
    print(
        f"timed: python {' '.join(submit_command())} --store S (fresh S per run)"
        + ("; --backend ray appended for ray" if "ray" in backends else ""),
        flush=True,
    )
    for n in range(args.runs):
        for checkout, backend in setups:
            result = time_submit(checkout, backend)
            results[f"{checkout} {backend}"].append(result)
            print(f"run {n + 1} {checkout} {backend}: {describe(result)}", flush=True)
    for setup, runs in results.items():
        walls = [r["wall_s"] for r in runs]
        print(
            f"{setup}: median {statistics.median(walls):.1f} s, min {min(walls):.1f} s, "
            f"max {max(walls):.1f} s over {len(walls)} runs"
        )
    # The target is the CLI's default: the last checkout (the one under test), first backend.
    timed = results[f"{checkouts[-1]} {backends[0]}"]
    print(
        target_line(
            statistics.median(r["wall_s"] for r in timed), timed[0]["episodes"], timed[0]["envs"]
        )
        + f" (median of {len(timed)}, backend {backends[0]})"
    )
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
