"""The detector process (started by the evaluator only, see ``leaderboard.chunk.child_command``).

It reads the init message, locks itself down (:func:`leaderboard.sandbox.lockdown`), applies the
resource limits, builds the detector, and then answers one ``predict`` per step. Everything the
detector can reach is this process: no env, no seeds, no ground truth, no store.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import struct
import sys
import traceback
import types
from pathlib import Path
from typing import Any

import numpy as np

from leaderboard import protocol
from leaderboard.sandbox import Limits, apply_limits, lockdown


def seed_numba_cache(tier: str) -> None:
    """Give numba (if the plants use it) a writable cache seeded with the repository's compiled
    kernels, so a detector that calls the plant equations does not recompile them in every
    detector process. The repository itself is read-only here, which numba's in-tree cache
    cannot use; copies in the private temp dir it can."""
    # Under "namespaces" the lockdown points TMPDIR at the process's private writable tmpfs.
    cache_dir = Path(
        os.path.join(os.environ["TMPDIR"], "numba-cache")
        if tier == "namespaces"
        else os.environ.get("NUMBA_CACHE_DIR", "numba-cache")
    ).resolve()
    os.environ["NUMBA_CACHE_DIR"] = str(cache_dir)
    root = Path(__file__).resolve().parent.parent
    for package in ("fdi_gym", "baselines"):
        for pycache in (root / package).rglob("__pycache__"):
            files = [f for f in pycache.iterdir() if f.suffix in (".nbi", ".nbc")]
            if not files:
                continue
            source_dir = str(pycache.parent.resolve())
            # numba's UserProvidedCacheLocator layout: <parent dir name>_<sha1 of its path>.
            digest = hashlib.sha1(source_dir.encode()).hexdigest()
            target = cache_dir / f"{pycache.parent.name}_{digest}"
            target.mkdir(parents=True, exist_ok=True)
            for file in files:
                shutil.copyfile(file, target / file.name)


def _spaces(config: dict[str, Any]) -> tuple[Any, Any]:
    from gymnasium import spaces

    box = config["observation_space"]
    observation_space = spaces.Box(
        np.asarray(box["low"], dtype=np.float32),
        np.asarray(box["high"], dtype=np.float32),
        dtype=np.float32,
    )
    return observation_space, spaces.Discrete(int(config["action_space"]["n"]))


def _build(config: dict[str, Any], blob: bytes) -> Any:
    observation_space, action_space = _spaces(config)
    kind = config["kind"]
    if kind == "sb3":
        from fdi_gym.detectors.sb3_safe import load_sb3_detector

        return load_sb3_detector(blob, observation_space, action_space)
    if kind == "file":
        module = types.ModuleType("submission")
        module.__file__ = "submission.py"
        sys.modules["submission"] = module
        exec(compile(blob, config["source_name"], "exec"), module.__dict__)
    elif kind == "module":
        import importlib

        module = importlib.import_module(config["module"])
        # The evaluator hashed the file the path finder locates; a meta-path finder here
        # (e.g. setuptools' distutils shim) could load another one: refuse that.
        loaded = os.path.realpath(getattr(module, "__file__", None) or "")
        if loaded != config["source"]:
            raise ImportError(
                f"module {config['module']!r} loaded from {loaded!r}, not from "
                f"{config['source']!r}, the file the evaluator hashed"
            )
    else:
        raise ValueError(f"unknown submission kind {kind!r}")
    factory = getattr(module, config["factory"], None)
    if not callable(factory):
        raise TypeError(f"{config['spec']!r}: {config['factory']!r} is not a callable factory")
    detector = factory(
        env_id=config["env_id"], observation_space=observation_space, action_space=action_space
    )
    if not callable(getattr(detector, "predict", None)):
        raise TypeError(
            f"the factory of {config['spec']!r} returned {type(detector).__name__}, "
            "which has no predict(observation, state, episode_start, deterministic)"
        )
    return detector


def _check_actions(result: Any, batch: int, n_actions: int) -> np.ndarray:
    if not (isinstance(result, tuple) and len(result) == 2):
        raise TypeError(f"predict must return (actions, state), got {type(result).__name__}")
    actions = result[0]
    if not isinstance(actions, np.ndarray):
        raise TypeError(f"actions must be a numpy array, got {type(actions).__name__}")
    if actions.dtype.kind not in "iu":
        raise TypeError(f"actions must have an integer dtype, got {actions.dtype}")
    if actions.shape != (batch,):
        raise ValueError(
            f"actions must have shape ({batch},) (one per episode), got {actions.shape}"
        )
    bad = (actions < 0) | (actions >= n_actions)
    if bad.any():
        raise ValueError(
            f"action {actions[bad][0]} out of range: allowed are 0..{n_actions - 1}"
            " (0 = no fault, k = alarm with fault class k)"
        )
    return actions.astype(np.int64)


def _describe(exc: BaseException) -> str:
    """``Type: message (file:line in function)``, the innermost frame only: the evaluator
    keeps one sanitised line of it."""
    frames = traceback.extract_tb(exc.__traceback__)
    where = f" ({frames[-1].filename}:{frames[-1].lineno} in {frames[-1].name})" if frames else ""
    return f"{type(exc).__name__}: {exc}{where}"


def main() -> None:
    # The protocol gets private copies of stdin/stdout; fd 1 then points at stderr, so a
    # detector's print() cannot corrupt the message stream.
    proto_in, proto_out = os.dup(0), os.dup(1)
    devnull = os.open(os.devnull, os.O_RDONLY)
    os.dup2(devnull, 0)
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    try:
        config = protocol.read_init(proto_in)
        (blob_length,) = struct.unpack("<Q", protocol.read_exact(proto_in, 8))
        blob = protocol.read_exact(proto_in, blob_length)
        lockdown(config["tier"], config["hide_files"], config["hide_dirs"], config["uid"])
        seed_numba_cache(config["tier"])
        apply_limits(Limits(**config["limits"]), own_uid=config["uid"] is not None)
        detector = _build(config, blob)
    except BaseException as exc:
        protocol.write_all(proto_out, protocol.encode_error(f"loading failed: {_describe(exc)}"))
        os._exit(1)
    protocol.write_all(proto_out, protocol.encode_ok())

    batch, obs_dim = int(config["batch"]), int(config["obs_dim"])
    n_actions = int(config["action_space"]["n"])
    obs_bytes = 4 * batch * obs_dim
    state = None
    step = 0
    while True:
        magic = protocol.read_exact(proto_in, 4)
        if magic == protocol.STOP_MAGIC:
            os._exit(0)
        payload = protocol.read_exact(proto_in, obs_bytes + batch)
        observation = np.frombuffer(payload[:obs_bytes], dtype="<f4").reshape(batch, obs_dim)
        episode_start = np.frombuffer(payload[obs_bytes:], dtype=np.uint8).astype(bool)
        try:
            result = detector.predict(
                observation.copy(), state=state, episode_start=episode_start, deterministic=True
            )
            actions = _check_actions(result, batch, n_actions)
            state = result[1]
        except BaseException as exc:
            message = f"detector failed at step {step}: {_describe(exc)}"
            protocol.write_all(proto_out, protocol.encode_error(message))
            os._exit(1)
        protocol.write_all(proto_out, protocol.encode_ok(actions))
        step += 1


if __name__ == "__main__":
    main()
