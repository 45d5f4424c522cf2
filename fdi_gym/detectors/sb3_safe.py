"""Load a Stable-Baselines3 ``.zip`` as a detector without unpickling anything from it.

An SB3 zip holds ``data`` (JSON; some values are base64 pickles), ``policy.pth`` (the policy's
``state_dict``) and optimizer files. This loader

1. reads ``data`` as JSON and never unpickles its pickled fields; the two it needs -- the policy
   class and ``policy_kwargs`` (when SB3 had to pickle it) -- are *parsed* by
   :func:`parse_plain_pickle`, a small interpreter over :func:`pickletools.genops` that accepts
   only literals (str, int, float, bool, None, list, tuple, dict) and references to globals,
   which it returns as ``(module, name)`` pairs without importing or calling anything;
2. maps the policy class to a whitelist (:data:`POLICIES`) and the ``policy_kwargs`` to a
   whitelist of keys and activation functions;
3. builds the policy for the evaluator's observation and action spaces and loads
   ``policy.pth`` with ``torch.load(weights_only=True)`` and ``strict=True``.

``PPO.load`` / ``DQN.load`` are never called on a submitted file. Supported: PPO and A2C
``MlpPolicy`` (``ActorCriticPolicy``) and DQN ``MlpPolicy`` (``DQNPolicy``) on Box observations
with Discrete actions and the default ``FlattenExtractor``.

**Observation windows.** A policy trained on the env's ``history=H`` observations (the last
``H`` samples, what ``python -m baselines.sb3.train`` trains on) says so in a JSON member of
its zip, :data:`METADATA_MEMBER` (``{"format": "fdi-gym/sb3-observation", "version": 1,
"history": H, "env_id": ...}``; SB3's own ``load`` ignores the member). The leaderboard sends
one sample per step, so :func:`load_sb3_detector` then rebuilds the policy on the window and
keeps the window itself (:class:`fdi_gym.detectors.windowed.WindowedDetector`). The member is
parsed as JSON, size-bounded, and every field is checked (:func:`read_observation_metadata`);
:func:`add_observation_metadata` writes it into a zip trained elsewhere.
"""

from __future__ import annotations

import io
import json
import os
import pickletools
import re
import zipfile
import zlib
from typing import Any

import numpy as np

#: Largest uncompressed member the loader reads, bytes.
MAX_MEMBER_BYTES = 256 * 1024 * 1024
#: The loader inflates a member this many bytes at a time.
_READ_CHUNK_BYTES = 1 << 20

POLICIES: dict[tuple[str, ...], str] = {
    ("stable_baselines3.common.policies", "ActorCriticPolicy"): "actor_critic",
    ("stable_baselines3.dqn.policies", "DQNPolicy"): "dqn",
}
ACTIVATIONS = ("ReLU", "Tanh", "ELU", "LeakyReLU", "GELU", "SiLU", "Sigmoid", "Identity")
_ACTIVATION_MODULES = ("torch.nn.modules.activation", "torch.nn.modules.linear", "torch.nn")
ALLOWED_POLICY_KWARGS = {
    "actor_critic": {"net_arch", "activation_fn", "ortho_init", "share_features_extractor"},
    "dqn": {"net_arch", "activation_fn"},
}

#: The zip member that says how the policy's observation is built from the env's samples.
METADATA_MEMBER = "fdi_gym.json"
METADATA_FORMAT = "fdi-gym/sb3-observation"
METADATA_VERSION = 1
#: Largest metadata member, bytes (it holds four short fields).
MAX_METADATA_BYTES = 64 * 1024
#: Longest window a metadata member may ask for, samples (the committed models use 128-200).
MAX_HISTORY = 4096
_ENV_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.:/-]{0,127}$")

#: Training-only settings: parsed (so no code can hide there) but not needed for inference.
IGNORED_POLICY_KWARGS = {"optimizer_class", "optimizer_kwargs", "normalize_images"}


class UnsafeModelError(ValueError):
    """The zip needs something outside the whitelist (or is not an SB3 model)."""


class GlobalRef(tuple):
    """A reference to ``module.name`` found in a pickle (never imported)."""


_MARK = object()


def _memo_index(opcode: str, arg: Any) -> int:
    """The memo index of a ``*PUT``/``*GET`` opcode (pickletools gives an int for them)."""
    if not isinstance(arg, int):
        raise UnsafeModelError(f"{opcode} without a memo index")
    return arg


def parse_plain_pickle(data: bytes) -> Any:
    """Evaluate a pickle made only of literals and global references, without unpickling.

    Raises :class:`UnsafeModelError` on any other opcode (object construction, calls, ...).
    """
    stack: list[Any] = []
    memo: dict[int, Any] = {}

    def pop_mark() -> list[Any]:
        items: list[Any] = []
        while True:
            item = stack.pop()
            if item is _MARK:
                return items[::-1]
            items.append(item)

    for opcode, arg, _ in pickletools.genops(data):
        name = opcode.name
        if name in ("PROTO", "FRAME"):
            continue
        if name == "STOP":
            if len(stack) != 1:
                raise UnsafeModelError("malformed pickle")
            return stack[0]
        if name in (
            "SHORT_BINUNICODE",
            "BINUNICODE",
            "BINUNICODE8",
            "UNICODE",
            "BININT",
            "BININT1",
            "BININT2",
            "LONG1",
            "BINFLOAT",
            "SHORT_BINSTRING",
        ):
            stack.append(arg)
        elif name in ("NEWTRUE", "NEWFALSE", "NONE"):
            stack.append({"NEWTRUE": True, "NEWFALSE": False, "NONE": None}[name])
        elif name == "EMPTY_DICT":
            stack.append({})
        elif name == "EMPTY_LIST":
            stack.append([])
        elif name == "EMPTY_TUPLE":
            stack.append(())
        elif name == "MARK":
            stack.append(_MARK)
        elif name in ("TUPLE1", "TUPLE2", "TUPLE3"):
            n = int(name[-1])
            items = stack[-n:]
            del stack[-n:]
            stack.append(tuple(items))
        elif name == "TUPLE":
            stack.append(tuple(pop_mark()))
        elif name == "APPEND":
            item = stack.pop()
            stack[-1].append(item)
        elif name == "APPENDS":
            items = pop_mark()
            stack[-1].extend(items)
        elif name == "SETITEM":
            value, key = stack.pop(), stack.pop()
            stack[-1][key] = value
        elif name == "SETITEMS":
            items = pop_mark()
            for key, value in zip(items[::2], items[1::2], strict=True):
                stack[-1][key] = value
        elif name == "MEMOIZE":
            memo[len(memo)] = stack[-1]
        elif name in ("BINPUT", "LONG_BINPUT"):
            memo[_memo_index(name, arg)] = stack[-1]
        elif name in ("BINGET", "LONG_BINGET"):
            stack.append(memo[_memo_index(name, arg)])
        elif name == "STACK_GLOBAL":
            attribute, module = stack.pop(), stack.pop()
            stack.append(GlobalRef((str(module), str(attribute))))
        elif name == "GLOBAL":
            module, attribute = str(arg).split(" ", 1)
            stack.append(GlobalRef((module, attribute)))
        else:
            raise UnsafeModelError(
                f"the pickle needs opcode {name}, which builds or calls "
                "objects; only literals and class references are accepted"
            )
    raise UnsafeModelError("pickle without STOP")


def _field(value: Any, what: str) -> Any:
    """A ``data`` value: plain JSON as is, an SB3-serialized value parsed statically."""
    if isinstance(value, dict) and ":serialized:" in value:
        import base64

        try:
            return parse_plain_pickle(base64.b64decode(value[":serialized:"]))
        except UnsafeModelError as exc:
            raise UnsafeModelError(f"{what}: {exc}") from None
    return value


def _read_member(archive: zipfile.ZipFile, name: str, limit: int = MAX_MEMBER_BYTES) -> bytes:
    """The member's bytes, read in bounded pieces: the sizes in a zip's headers are the
    submitter's claims (a deflate stream can inflate far past them), so neither the size
    check nor the buffers trust them; ``zipfile`` stops at the declared size and checks the
    CRC there."""
    try:
        info = archive.getinfo(name)
    except KeyError:
        raise UnsafeModelError(f"not an SB3 model: the zip has no {name!r}") from None
    if info.file_size > limit:
        raise UnsafeModelError(f"{name!r} is {info.file_size} bytes, over {limit}")
    chunks, total = [], 0
    try:
        with archive.open(info) as member:
            while chunk := member.read(_READ_CHUNK_BYTES):
                total += len(chunk)
                if total > info.file_size:
                    raise UnsafeModelError(
                        f"{name!r} holds more than the {info.file_size} bytes its header declares"
                    )
                chunks.append(chunk)
    except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError) as exc:
        raise UnsafeModelError(
            f"{name!r} cannot be read as its header declares it: {exc}"
        ) from None
    if total != info.file_size:
        raise UnsafeModelError(
            f"{name!r} holds {total} bytes, its header declares {info.file_size}"
        )
    return b"".join(chunks)


def _activation(value: Any) -> Any:
    import torch.nn

    if isinstance(value, GlobalRef) and value[0] in _ACTIVATION_MODULES and value[1] in ACTIVATIONS:
        return getattr(torch.nn, value[1])
    raise UnsafeModelError(f"activation_fn {value!r} is not whitelisted; allowed: {ACTIVATIONS}")


def read_model(blob: bytes) -> tuple[str, dict[str, Any], dict[str, Any], bytes]:
    """``(policy kind, policy kwargs, data, policy.pth bytes)`` of an SB3 zip (no torch)."""
    try:
        archive = zipfile.ZipFile(io.BytesIO(blob))
    except zipfile.BadZipFile as exc:
        raise UnsafeModelError(f"not a zip file: {exc}") from None
    with archive:
        try:
            data = json.loads(_read_member(archive, "data"))
        except json.JSONDecodeError as exc:
            raise UnsafeModelError(f"'data' is not JSON: {exc}") from None
        weights = _read_member(archive, "policy.pth")
    policy_class = _field(data.get("policy_class"), "policy_class")
    kind = POLICIES.get(tuple(policy_class)) if isinstance(policy_class, GlobalRef) else None
    if kind is None:
        raise UnsafeModelError(
            f"policy class {policy_class!r} is not whitelisted; allowed: "
            f"{['.'.join(k) for k in POLICIES]} (PPO/A2C/DQN MlpPolicy)"
        )
    kwargs = _field(data.get("policy_kwargs") or {}, "policy_kwargs")
    if not isinstance(kwargs, dict):
        raise UnsafeModelError(f"policy_kwargs must be a dict, got {type(kwargs).__name__}")
    unknown = set(kwargs) - ALLOWED_POLICY_KWARGS[kind] - IGNORED_POLICY_KWARGS
    if unknown:
        raise UnsafeModelError(
            f"policy_kwargs {sorted(unknown)} are not supported; allowed: "
            f"{sorted(ALLOWED_POLICY_KWARGS[kind])}"
        )
    kept = {k: v for k, v in kwargs.items() if k not in IGNORED_POLICY_KWARGS}
    return kind, kept, data, weights


def _check_metadata(data: Any) -> dict[str, Any]:
    """``data`` if it is a valid :data:`METADATA_MEMBER` (JSON already parsed), else
    :class:`UnsafeModelError` naming the field and what is allowed."""
    where = f"{METADATA_MEMBER}:"
    if not isinstance(data, dict):
        raise UnsafeModelError(f"{where} must be a JSON object, got {type(data).__name__}")
    allowed = {"format", "version", "history", "env_id"}
    unknown = sorted(str(k)[:40] for k in set(data) - allowed)
    if unknown:
        raise UnsafeModelError(f"{where} unknown fields {unknown}; allowed: {sorted(allowed)}")
    if data.get("format") != METADATA_FORMAT:
        raise UnsafeModelError(f"{where} 'format' must be {METADATA_FORMAT!r}")
    version = data.get("version")
    if type(version) is not int or version != METADATA_VERSION:
        raise UnsafeModelError(
            f"{where} 'version' must be {METADATA_VERSION} (the only one this loader reads)"
        )
    history = data.get("history")
    if type(history) is not int or not 1 <= history <= MAX_HISTORY:
        raise UnsafeModelError(
            f"{where} 'history' must be an int in 1..{MAX_HISTORY} (samples per window)"
        )
    env_id = data.get("env_id")
    if env_id is not None and not (isinstance(env_id, str) and _ENV_ID.match(env_id)):
        raise UnsafeModelError(
            f"{where} 'env_id' must be an env id (letters, digits, "
            "'_.:/-', at most 128 characters) or absent"
        )
    return data


def read_observation_metadata(blob: bytes) -> dict[str, Any] | None:
    """The zip's :data:`METADATA_MEMBER`, checked field by field, or None if it has none.

    Returns ``{"format", "version", "history"[, "env_id"]}``. Raises :class:`UnsafeModelError`
    for a member that is not small JSON of exactly that shape (it is the submitter's: parsed,
    never executed; unknown fields are refused so that a future field cannot be ignored
    silently).
    """
    try:
        archive = zipfile.ZipFile(io.BytesIO(blob))
    except zipfile.BadZipFile as exc:
        raise UnsafeModelError(f"not a zip file: {exc}") from None
    with archive:
        if METADATA_MEMBER not in archive.namelist():
            return None
        raw = _read_member(archive, METADATA_MEMBER, MAX_METADATA_BYTES)
    try:
        data = json.loads(raw.decode("utf-8"))
    except (ValueError, RecursionError) as exc:  # bad UTF-8 or JSON, an int of 5000 digits
        raise UnsafeModelError(f"{METADATA_MEMBER} is not JSON: {str(exc)[:200]}") from None
    return _check_metadata(data)


def add_observation_metadata(
    path: str | os.PathLike[str], history: int, env_id: str | None = None
) -> None:
    """Write :data:`METADATA_MEMBER` into the SB3 zip at ``path``: its policy reads windows of
    the last ``history`` samples, stacked as the env's ``history`` kwarg stacks them.

    ``python -m baselines.sb3.train`` calls it; call it on a zip trained another way on
    ``gym.make(env_id, history=history)`` observations. Refuses a zip that already has one.
    """
    data = {"format": METADATA_FORMAT, "version": METADATA_VERSION, "history": history}
    if env_id is not None:
        data["env_id"] = env_id
    _check_metadata(data)
    with zipfile.ZipFile(path, "a", compression=zipfile.ZIP_DEFLATED) as archive:
        if METADATA_MEMBER in archive.namelist():
            raise ValueError(f"{path} already has {METADATA_MEMBER}")
        archive.writestr(METADATA_MEMBER, json.dumps(data, indent=1) + "\n")


def _window_hint(saved: Any, given: tuple[int, ...]) -> str:
    """What to do when a zip without metadata looks like a window of the env's samples."""
    if (
        isinstance(saved, list)
        and len(saved) == 1
        and isinstance(saved[0], int)
        and len(given) == 1
        and given[0]
        and saved[0] % given[0] == 0
        and saved[0] > given[0]
    ):
        history = saved[0] // given[0]
        return (
            f"; if it was trained on windows of {history} samples (the env's history="
            f"{history}), its zip must say so in {METADATA_MEMBER}: python -m "
            "baselines.sb3.train writes it, and fdi_gym.detectors.sb3_safe."
            f"add_observation_metadata(path, history={history}) adds it to a zip of "
            "your own"
        )
    return ""


class SB3Detector:
    """A rebuilt SB3 policy behind the detector protocol (its ``predict`` is SB3's)."""

    def __init__(self, policy: Any) -> None:
        self.policy = policy

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[Any, Any]:
        return self.policy.predict(observation, state, episode_start, deterministic)


def load_sb3_detector(blob: bytes, observation_space: Any, action_space: Any) -> Any:
    """The detector of the SB3 zip ``blob`` for the env's spaces (see the module doc): the
    rebuilt policy (:class:`SB3Detector`), or, when the zip's :data:`METADATA_MEMBER` names a
    window of ``history`` samples, the policy rebuilt on that window behind a
    :class:`~fdi_gym.detectors.windowed.WindowedDetector` fed one sample per step."""
    metadata = read_observation_metadata(blob)
    if metadata is None:
        return load_sb3_policy(blob, observation_space, action_space)
    from gymnasium import spaces

    from fdi_gym.detectors.windowed import WindowedDetector

    history = metadata["history"]
    if not isinstance(observation_space, spaces.Box) or len(observation_space.shape) != 1:
        raise UnsafeModelError(
            f"{METADATA_MEMBER} asks for a window of samples; this env's "
            f"observation space {observation_space} is not a 1-D Box"
        )
    n_signals = int(observation_space.shape[0])
    window_space = spaces.Box(
        np.tile(observation_space.low, history),
        np.tile(observation_space.high, history),
        dtype=np.float32,
    )
    trained_for = f" (it was trained on {metadata['env_id']})" if "env_id" in metadata else ""
    try:
        policy = load_sb3_policy(blob, window_space, action_space)
    except UnsafeModelError as exc:
        raise UnsafeModelError(
            f"{exc} (a window of {history} samples of this env's "
            f"{n_signals} signals, as {METADATA_MEMBER} says){trained_for}"
        ) from None
    return WindowedDetector(policy, history, n_signals)


def load_sb3_policy(blob: bytes, observation_space: Any, action_space: Any) -> SB3Detector:
    """Rebuild the policy of the SB3 zip ``blob`` for exactly the given spaces (its metadata
    member, if any, is not read: see :func:`load_sb3_detector`)."""
    import torch

    kind, kwargs, data, weights = read_model(blob)
    if "activation_fn" in kwargs:
        kwargs["activation_fn"] = _activation(kwargs["activation_fn"])
    net_arch = kwargs.get("net_arch")
    if net_arch is not None and not (
        (isinstance(net_arch, list) and all(isinstance(n, int) for n in net_arch))
        or (
            isinstance(net_arch, dict)
            and set(net_arch) <= {"pi", "vf", "qf"}
            and all(isinstance(n, int) for v in net_arch.values() for n in v)
        )
    ):
        raise UnsafeModelError(
            f"net_arch must be a list of ints or a dict of them, got {net_arch!r}"
        )
    saved_shape = (
        data.get("observation_space", {}).get("_shape")
        if isinstance(data.get("observation_space"), dict)
        else None
    )
    if saved_shape is not None and tuple(saved_shape) != tuple(observation_space.shape):
        raise UnsafeModelError(
            f"the model was trained on observations of shape "
            f"{tuple(saved_shape)}; this env gives {observation_space.shape}"
            + _window_hint(saved_shape, observation_space.shape)
        )
    torch.set_num_threads(1)

    def schedule(_: float) -> float:
        return 0.0

    from stable_baselines3.common.policies import BasePolicy

    policy: BasePolicy
    if kind == "actor_critic":
        from stable_baselines3.common.policies import ActorCriticPolicy

        policy = ActorCriticPolicy(observation_space, action_space, schedule, **kwargs)
    else:
        from stable_baselines3.dqn.policies import DQNPolicy

        policy = DQNPolicy(observation_space, action_space, schedule, **kwargs)
    state_dict = torch.load(io.BytesIO(weights), map_location="cpu", weights_only=True)
    try:
        policy.load_state_dict(state_dict, strict=True)
    except RuntimeError as exc:
        raise UnsafeModelError(f"policy.pth does not fit the rebuilt policy: {exc}") from None
    policy.set_training_mode(False)
    return SB3Detector(policy)
