"""The wire format between the evaluator and the detector process: raw bytes, fixed layout.

Nothing that comes from the detector side is unpickled or parsed as code: the evaluator reads a
fixed number of bytes, checks a one-byte status and interprets the payload as little-endian int64
actions (or as a UTF-8 error text of bounded length).

Evaluator -> detector::

    init   b"FDI1" | u32 n | n bytes of JSON (env id, spaces, batch size, spec)
    step   b"STEP" | float32[batch * obs_dim] observations | uint8[batch] episode_start
    stop   b"STOP"

Detector -> evaluator::

    ok     b"\\x00" | int64[batch] actions        (reply to a step; after init: no payload)
    error  b"\\x01" | u32 n | n bytes of UTF-8 text (n <= MAX_ERROR_BYTES)
"""

from __future__ import annotations

import json
import math
import os
import select
import struct
import time
from collections.abc import Callable
from typing import Any

import numpy as np

INIT_MAGIC = b"FDI1"
STEP_MAGIC = b"STEP"
STOP_MAGIC = b"STOP"
STATUS_OK = 0
STATUS_ERROR = 1
#: Longest error text the evaluator accepts from a detector process.
MAX_ERROR_BYTES = 8192
#: Longest init message (JSON) the detector process accepts.
MAX_INIT_BYTES = 1 << 20


class ProtocolError(RuntimeError):
    """The other side broke the wire format, closed the pipe, or missed a deadline."""


class DetectorTimeoutError(ProtocolError):
    """The detector did not answer within its time limit."""


#: While it waits, the evaluator calls its ``tick`` (the process-tree watchdog) this often, s.
TICK_S = 0.02


def _wait(
    fd: int, events: int, deadline: float | None, tick: Callable[[], object] | None = None
) -> None:
    """Block until ``fd`` is ready for ``events`` (``select.POLLIN`` / ``POLLOUT``), or raise
    :class:`DetectorTimeoutError` at ``deadline`` (a ``time.monotonic()`` value); call
    ``tick`` every :data:`TICK_S` meanwhile."""
    poller = select.poll()
    poller.register(fd, events)
    while True:
        if deadline is None:
            timeout_s = None
        else:
            timeout_s = deadline - time.monotonic()
            if timeout_s <= 0:
                raise DetectorTimeoutError("time limit exceeded")
        if tick is not None:
            timeout_s = TICK_S if timeout_s is None else min(timeout_s, TICK_S)
        if poller.poll(None if timeout_s is None else max(1, math.ceil(timeout_s * 1000))):
            return  # ready, or an error/hang-up the next read or write reports
        if tick is not None:
            tick()


def read_exact(
    fd: int, n: int, deadline: float | None = None, tick: Callable[[], object] | None = None
) -> bytes:
    """Read exactly ``n`` bytes from ``fd``; ``deadline`` is a ``time.monotonic()`` value,
    ``tick`` is called every :data:`TICK_S` while waiting."""
    chunks: list[bytes] = []
    remaining = n
    while remaining:
        if deadline is not None or tick is not None:
            _wait(fd, select.POLLIN, deadline, tick)
        try:
            chunk = os.read(fd, min(remaining, 1 << 20))
        except BlockingIOError:
            continue
        if not chunk:
            raise ProtocolError(f"pipe closed after {n - remaining} of {n} bytes")
        chunks.append(chunk)
        remaining -= len(chunk)
    return b"".join(chunks)


def write_all(
    fd: int, data: bytes, deadline: float | None = None, tick: Callable[[], object] | None = None
) -> None:
    """Write all of ``data`` to ``fd``. With a ``deadline`` the fd must be non-blocking
    (``os.set_blocking(fd, False)``): a reader that stops reading then costs a
    :class:`DetectorTimeoutError` at the deadline, never a hang."""
    view = memoryview(data)
    while view:
        try:
            written = os.write(fd, view)
        except BlockingIOError:
            written = 0
        view = view[written:]
        if view:
            _wait(fd, select.POLLOUT, deadline, tick)


# -- evaluator side ---------------------------------------------------------------------------
def encode_init(config: dict[str, Any]) -> bytes:
    body = json.dumps(config, sort_keys=True).encode()
    return INIT_MAGIC + struct.pack("<I", len(body)) + body


def encode_step(observations: np.ndarray, episode_start: np.ndarray) -> bytes:
    return (
        STEP_MAGIC
        + np.ascontiguousarray(observations, dtype="<f4").tobytes()
        + np.ascontiguousarray(episode_start, dtype=np.uint8).tobytes()
    )


def read_reply(
    fd: int, batch: int, deadline: float | None, tick: Callable[[], object] | None = None
) -> np.ndarray:
    """Read one reply: the actions (int64, ``(batch,)``), or raise with the detector's error."""
    status = read_exact(fd, 1, deadline, tick)[0]
    if status == STATUS_OK:
        return np.frombuffer(read_exact(fd, 8 * batch, deadline, tick), dtype="<i8").astype(
            np.int64
        )
    if status == STATUS_ERROR:
        (length,) = struct.unpack("<I", read_exact(fd, 4, deadline, tick))
        if length > MAX_ERROR_BYTES:
            raise ProtocolError(f"error message of {length} bytes exceeds {MAX_ERROR_BYTES}")
        raise DetectorError(read_exact(fd, length, deadline, tick).decode("utf-8", "replace"))
    raise ProtocolError(f"unknown status byte {status} (allowed: 0 = ok, 1 = error)")


class DetectorError(RuntimeError):
    """The detector process reported an error (its message is the text)."""


# -- detector side ----------------------------------------------------------------------------
def read_init(fd: int) -> dict[str, Any]:
    if read_exact(fd, 4) != INIT_MAGIC:
        raise ProtocolError("expected init message")
    (length,) = struct.unpack("<I", read_exact(fd, 4))
    if length > MAX_INIT_BYTES:
        raise ProtocolError(f"init message too long ({length} bytes)")
    return json.loads(read_exact(fd, length))


def encode_ok(actions: np.ndarray | None = None) -> bytes:
    payload = b"" if actions is None else np.ascontiguousarray(actions, dtype="<i8").tobytes()
    return bytes([STATUS_OK]) + payload


def encode_error(message: str) -> bytes:
    body = message.encode("utf-8", "replace")[:MAX_ERROR_BYTES]
    return bytes([STATUS_ERROR]) + struct.pack("<I", len(body)) + body
