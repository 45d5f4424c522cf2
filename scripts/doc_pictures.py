#!/usr/bin/env python3
"""The pictures in docs/: a rendered frame, a viewer PNG of a missed fault, a board screenshot.

    python scripts/doc_pictures.py --store STORE [--out docs]

* ``render-frame.png``: ``TwoTanks-Fault-v1`` with ``render_mode="rgb_array"``, scenario
  ``P1_stuck_at_0_t500`` seed 0, acting with the CUSUM reference (trusted reference code, run
  in this process), the frame at step 1400.
* ``viewer-missed-fault.png``: ``python -m leaderboard view`` of the CUSUM reference on
  ``level1_bias_3sigma_t1000`` seed 0 -- a constant bias it cannot see (its docstring says
  why): the decision lane shows the miss.
* ``board.png``: ``python -m leaderboard show --html`` of STORE, screenshot by the browser
  test's headless Chromium (``tests/browser.py``) at 1400 px, the top of the page.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import gymnasium as gym
import numpy as np
from PIL import Image

ROOT = Path(__file__).resolve().parent.parent


def frame(out: Path) -> None:
    import fdi_gym  # noqa: F401
    from baselines.reference.cusum import cusum

    env = gym.make("TwoTanks-Fault-v1", render_mode="rgb_array")
    detector = cusum(
        env_id="TwoTanks-Fault-v1",
        observation_space=env.observation_space,
        action_space=env.action_space,
    )
    observation, _ = env.reset(seed=0, options={"scenario": "P1_stuck_at_0_t500"})
    state, start = None, np.ones(1, dtype=bool)
    for _ in range(1400):
        action, state = detector.predict(observation[None, :], state, start, True)
        start = np.zeros(1, dtype=bool)
        observation, *_ = env.step(int(action[0]))
    Image.fromarray(env.render()).save(out, optimize=True)


def viewer(out: Path) -> None:
    subprocess.run(
        [
            sys.executable,
            "-m",
            "leaderboard",
            "view",
            "--env",
            "TwoTanks-Fault-v1",
            "--scenario",
            "level1_bias_3sigma_t1000",
            "--seed",
            "0",
            "--detector",
            "baselines.reference.cusum:cusum",
            "--out",
            str(out),
        ],
        check=True,
        cwd=ROOT,
    )


def board(store: Path, out: Path, height: int) -> None:
    with tempfile.TemporaryDirectory() as folder:
        page = Path(folder) / "board.html"
        subprocess.run(
            [
                sys.executable,
                "-m",
                "leaderboard",
                "show",
                "--store",
                str(store),
                "--html",
                str(page),
            ],
            check=True,
            cwd=ROOT,
        )
        subprocess.run(
            [
                sys.executable,
                str(ROOT / "tests" / "browser.py"),
                str(page),
                str(out),
                "--width",
                "1400",
                "--height",
                str(height),
            ],
            check=True,
        )
    Image.open(out).save(out, optimize=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--store", type=Path, required=True, help="the run store to show")
    parser.add_argument("--out", type=Path, default=ROOT / "docs")
    parser.add_argument("--board-height", type=int, default=1700)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    frame(args.out / "render-frame.png")
    viewer(args.out / "viewer-missed-fault.png")
    board(args.store, args.out / "board.png", args.board_height)
    for name in ("render-frame.png", "viewer-missed-fault.png", "board.png"):
        print(f"wrote {args.out / name}")


if __name__ == "__main__":
    main()
