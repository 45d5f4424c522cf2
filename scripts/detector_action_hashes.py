"""SHA-256 of every reference detector's actions, for refactors that must not change a decision.

    python scripts/detector_action_hashes.py                  # every numpy reference, its envs
    python scripts/detector_action_hashes.py --sb3            # and the SB3 rows (torch)
    python scripts/detector_action_hashes.py --only cusum-residual --episodes 8

Two paths per (reference row, env), each printed as one hash:

* ``evaluator``: the dev split's first ``--episodes`` episodes run exactly as the leaderboard
  runs them (:func:`leaderboard.evaluate.prepare`, then each chunk task through the evaluator's
  chunk runner: a sandboxed detector process, or in process for a privileged reference); the
  hash is over the int16 actions ``(episodes, steps)``.
* ``staggered`` (not for privileged references, which run their rows in lockstep): the same
  episodes' observations fed in process with rows that start a new episode at different steps
  and a change of batch size half-way, the cases the evaluator never sends but the
  ``episode_start`` contract covers. The hash is over the actions of every call.

Run it before and after a change and compare the output (``diff``).
"""

from __future__ import annotations

import argparse
import hashlib
import importlib
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

evaluate = importlib.import_module("leaderboard.evaluate")  # the module, not the function
from leaderboard.chunk import run_task  # noqa: E402
from leaderboard.references import REFERENCES, Reference  # noqa: E402

SB3_ROWS = ("sb3-dqn", "sb3-ppo")


def evaluator_actions(
    ref: Reference,
    env_id: str,
    episodes: int,
    steps: int | None,
) -> np.ndarray:
    options = evaluate.EvalOptions(
        split="dev",
        n_episodes=episodes,
        episode_steps=steps,
        jobs=1,
        progress=False,
        privileged=ref.privileged,
    )
    prepared = evaluate.prepare(ref.spec, env_id, options)
    parts = []
    for task in prepared.tasks:
        result = run_task(task)
        if result.error:
            raise RuntimeError(f"{ref.name} on {env_id}: {result.error}")
        parts.append(result.actions)
    return np.concatenate(parts)


def observations(ref: Reference, env_id: str, episodes: int, steps: int | None) -> np.ndarray:
    """``(steps, episodes, obs_dim)`` float32 observations of the dev split's first episodes,
    as the evaluator sends them."""
    from fdi_gym.simulation import BatchSimulation

    options = evaluate.EvalOptions(
        split="dev", n_episodes=episodes, episode_steps=steps, jobs=1, progress=False
    )
    prepared = evaluate.prepare(ref.spec, env_id, options)
    rows = [tuple(e) for task in prepared.tasks for e in task.episodes]
    env = prepared.env
    sim = BatchSimulation(env.plant_spec, len(rows), env.plant, env.catalogue)
    evaluate.start_episodes(sim, rows)
    return np.stack([evaluate.next_observations(sim) for _ in range(prepared.steps)])


def staggered_actions(ref: Reference, env_id: str, obs: np.ndarray) -> bytes:
    """Actions of a batch whose rows restart at different steps, then of a smaller batch."""
    import gymnasium as gym

    module, factory = ref.spec.split(":")
    env = gym.make(env_id).unwrapped
    detector = getattr(importlib.import_module(module), factory)(
        env_id=env_id, observation_space=env.observation_space, action_space=env.action_space
    )
    steps, n, _ = obs.shape
    half = n // 2
    # Row r runs episode r, and from step restart[r] on episode r + half from its start.
    restart = [steps] + [(r * steps) // (half + 1) for r in range(1, half)]
    digest = hashlib.sha256()
    state = None
    for k in range(steps):
        batch = np.stack(
            [obs[k, r] if k < restart[r] else obs[k - restart[r], r + half] for r in range(half)]
        )
        start = np.array([k == 0 or k == restart[r] for r in range(half)])
        actions, state = detector.predict(batch, state=state, episode_start=start)
        digest.update(np.ascontiguousarray(actions, dtype=np.int64).tobytes())
    # A new batch size: every row is new, whatever episode_start says (state None, as the
    # evaluator would pass to a fresh process).
    state = None
    for k in range(steps // 2):
        actions, state = detector.predict(obs[k, :2], state=state, episode_start=np.full(2, k == 0))
        digest.update(np.ascontiguousarray(actions, dtype=np.int64).tobytes())
    return digest.digest()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=32)
    parser.add_argument("--steps", type=int, default=None, help="episode steps (default: env)")
    parser.add_argument("--only", nargs="*", default=None, help="reference row names")
    parser.add_argument("--sb3", action="store_true", help="include the SB3 rows (torch)")
    parser.add_argument("--no-staggered", action="store_true")
    args = parser.parse_args()
    for ref in REFERENCES:
        if args.only is not None and ref.name not in args.only:
            continue
        if ref.name in SB3_ROWS and not args.sb3 and args.only is None:
            continue
        for env_id in ref.envs or evaluate.official_env_ids():
            actions = evaluator_actions(ref, env_id, args.episodes, args.steps)
            line = (
                f"{ref.name:22} {env_id:20} evaluator "
                f"{hashlib.sha256(actions.astype('<i2').tobytes()).hexdigest()[:16]} "
                f"alarms={int((actions != 0).sum())}"
            )
            print(line, flush=True)
            if not ref.privileged and not args.no_staggered:
                obs = observations(ref, env_id, args.episodes, args.steps)
                print(
                    f"{ref.name:22} {env_id:20} staggered "
                    f"{staggered_actions(ref, env_id, obs).hex()[:16]}",
                    flush=True,
                )


if __name__ == "__main__":
    main()
