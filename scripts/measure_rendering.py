#!/usr/bin/env python3
"""What rendering costs: the step of an env without a render mode, the step of one recording
for ``rgb_array``, one ``render()`` frame, and a ``RecordVideo`` episode.

    python scripts/measure_rendering.py [--steps 4000] [--repeats 5]

Each figure is the best of ``--repeats`` timings (the least disturbed by other load). Run it
for two checkouts back to back to compare ``render_mode=None`` steps (e.g. with
``PYTHONPATH=/path/to/other/checkout``): a checkout without rendering prints its None-step
figure only.
"""

from __future__ import annotations

import argparse
import tempfile
import time

import gymnasium as gym
import numpy as np

import fdi_gym


def best_of(repeats: int, run) -> float:
    best = float("inf")
    for _ in range(repeats):
        started = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - started)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=4000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--frames", type=int, default=50)
    args = parser.parse_args()
    print(f"fdi_gym from {fdi_gym.__file__}")
    for env_id in fdi_gym.SPECS:
        plain = gym.make(env_id).unwrapped  # the env's own step, no wrappers

        def steps(env=plain):
            env.reset(seed=0)
            for _ in range(args.steps):
                env.step(0)

        none_us = best_of(args.repeats, steps) / args.steps * 1e6
        line = f"{env_id}: step, render_mode=None {none_us:.2f} us"
        try:
            rendered = gym.make(env_id, render_mode="rgb_array").unwrapped
        except ValueError:
            print(line + " (no rendering in this checkout)")
            continue
        line += (
            f"; step, rgb_array (recording only) "
            f"{best_of(args.repeats, lambda e=rendered: steps(e)) / args.steps * 1e6:.2f} us"
        )
        rendered.reset(seed=0)
        for _ in range(2 * rendered.render_window_steps):
            rendered.step(0)
        frame_s = best_of(args.repeats, lambda e=rendered: [e.render() for _ in range(args.frames)])
        line += f"; render() {frame_s / args.frames * 1e3:.2f} ms per frame"
        with tempfile.TemporaryDirectory() as folder:
            video = gym.wrappers.RecordVideo(
                gym.make(env_id, render_mode="rgb_array", max_episode_steps=500),
                f"{folder}/videos",
                disable_logger=True,
            )
            started = time.perf_counter()
            video.reset(seed=0)
            for _ in range(500):
                video.step(np.int64(0))
            video.close()
            line += f"; RecordVideo of 500 steps {time.perf_counter() - started:.1f} s"
        print(line)


if __name__ == "__main__":
    main()
