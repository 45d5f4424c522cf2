"""What the kernel-buffer attack (issue 21, attack 3) costs the machine: runs
``tests/hostile/kernel_buffers.py`` through the CLI and polls, every 10 ms, the memory cgroup
of this process (cgroup v1 ``memory.usage_in_bytes`` or v2 ``memory.current``) and
``MemAvailable``.

    python scripts/measure_kernel_buffers.py sockets --children 30 --pairs 125 --memory-mb 512
    python scripts/measure_kernel_buffers.py pipes --children 30 --pairs 120 --memory-mb 256

Prints one JSON object: the cgroup's usage before, at its peak and after (MiB), the least
``MemAvailable`` seen, the wall time and the run's message. Run from the checkout whose
sandbox is measured. The socket attack on a sandbox without the seccomp allowlist can take
several GiB of the machine (5.8 GiB measured for 30 x 125): mind what else runs there.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def _cgroup_file() -> Path | None:
    for line in Path("/proc/self/cgroup").read_text().splitlines():
        _, controllers, path = line.split(":", 2)
        if "memory" in controllers.split(","):
            return Path("/sys/fs/cgroup/memory") / path.lstrip("/") / "memory.usage_in_bytes"
        if controllers == "":
            candidate = Path("/sys/fs/cgroup") / path.lstrip("/") / "memory.current"
            if candidate.exists():
                return candidate
    return None


def _mib(path: Path | None) -> float | None:
    return int(path.read_text()) / 2**20 if path and path.exists() else None


def _available_mib() -> float:
    for line in Path("/proc/meminfo").read_text().splitlines():
        if line.startswith("MemAvailable:"):
            return int(line.split()[1]) / 1024
    raise RuntimeError("no MemAvailable in /proc/meminfo")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("factory", choices=("sockets", "pipes"))
    parser.add_argument("--children", type=int, default=30)
    parser.add_argument("--pairs", type=int, default=125)
    parser.add_argument("--memory-mb", type=int, default=512)
    parser.add_argument("--step-timeout", type=float, default=20.0)
    args = parser.parse_args(argv)
    source = (REPO / "tests" / "hostile" / "kernel_buffers.py").read_text()
    source = source.replace("__CHILDREN__", str(args.children)).replace(
        "__PAIRS__", str(args.pairs)
    )
    work = Path(tempfile.mkdtemp(prefix="fdi-kernel-buffers-", dir="/var/tmp"))
    (work / "kernel_buffers.py").write_text(source)
    (work / "store").mkdir()
    cgroup = _cgroup_file()
    before, available = _mib(cgroup), _available_mib()
    peak = [before, available]
    stop = threading.Event()

    def poll() -> None:
        while not stop.is_set():
            usage = _mib(cgroup)
            if usage is not None:
                peak[0] = max(peak[0], usage)
            peak[1] = min(peak[1], _available_mib())
            time.sleep(0.01)

    poller = threading.Thread(target=poll)
    poller.start()
    started = time.monotonic()
    subprocess.run(
        [
            sys.executable,
            "-m",
            "leaderboard",
            "evaluate",
            f"{work / 'kernel_buffers.py'}:{args.factory}",
            "--env",
            "TwoTanks-Fault-v1",
            "--episodes",
            "2",
            "--episode-steps",
            "650",
            "--jobs",
            "1",
            "--no-progress",
            "--memory-mb",
            str(args.memory_mb),
            "--step-timeout",
            str(args.step_timeout),
            "--store",
            str(work / "store" / "s.sqlite"),
            "--json",
            str(work / "run.json"),
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=False,
    )
    wall = time.monotonic() - started
    stop.set()
    poller.join()
    time.sleep(1.0)  # the killed tree's buffers are freed
    run_file = work / "run.json"
    run = json.loads(run_file.read_text()).get("run", {}) if run_file.exists() else {}
    print(
        json.dumps(
            {
                "factory": args.factory,
                "children": args.children,
                "pairs": args.pairs,
                "memory_mb": args.memory_mb,
                "cgroup": str(cgroup),
                "cgroup_mib_before": before and round(before),
                "cgroup_mib_peak": peak[0] and round(peak[0]),
                "cgroup_mib_after": cgroup and round(_mib(cgroup)),
                "memavailable_mib_before": round(available),
                "memavailable_mib_min": round(peak[1]),
                "wall_s": round(wall, 1),
                "message": run.get("message", ""),
            },
            indent=1,
        )
    )
    for path in sorted(work.rglob("*"), reverse=True):
        path.unlink() if path.is_file() else path.rmdir()
    work.rmdir()
    return 0


if __name__ == "__main__":
    sys.exit(main())
