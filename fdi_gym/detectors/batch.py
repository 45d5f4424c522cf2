"""The shared part of a batched detector's ``predict``: the input checks, the episode starts
and the rows' resets (:class:`BatchDetector`), so a detector writes only its own step."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["BatchDetector", "episode_start_mask", "newest_samples", "starting_rows"]


def newest_samples(observation: Any, n_signals: int | None) -> tuple[NDArray[np.float64], bool]:
    """``(rows, single)``: the newest sample of every row, float64 ``(n_envs, n_signals)``, of
    an observation ``(n_envs, n_signals * history)`` or one ``(n_signals * history,)``
    (``single`` True); ``n_signals=None`` takes each row whole. A bad shape raises a
    ``ValueError`` naming the allowed ones."""
    obs = np.asarray(observation, dtype=np.float64)
    single = obs.ndim == 1
    if single:
        obs = obs[None]
    if n_signals is None:
        if obs.ndim != 2 or obs.shape[1] == 0:
            raise ValueError(
                f"observation must be (n_envs, obs_dim) or (obs_dim,), got shape "
                f"{np.shape(observation)}"
            )
        return obs, single
    if obs.ndim != 2 or obs.shape[1] % n_signals or obs.shape[1] == 0:
        raise ValueError(
            f"observation must be (n_envs, {n_signals} * history) or ({n_signals} * history,), "
            f"got shape {np.shape(observation)}"
        )
    return obs[:, -n_signals:], single


def episode_start_mask(episode_start: Any, n_rows: int) -> NDArray[np.bool_] | None:
    """``episode_start`` as a bool mask ``(n_rows,)``, or None if it was None; another shape
    raises a ``ValueError``."""
    if episode_start is None:
        return None
    start = np.asarray(episode_start, dtype=bool).reshape(-1)
    if start.shape != (n_rows,):
        raise ValueError(f"episode_start must have shape ({n_rows},), got {start.shape}")
    return start


def starting_rows(episode_start: Any, n_rows: int) -> NDArray[np.intp]:
    """Indices of the rows whose episode starts with this observation (none if
    ``episode_start`` is None); the shape is checked as by :func:`episode_start_mask`."""
    start = episode_start_mask(episode_start, n_rows)
    return np.flatnonzero(start) if start is not None else np.empty(0, dtype=np.intp)


class BatchDetector(ABC):
    """Base of a batched detector (:class:`fdi_gym.detectors.Detector`) that keeps one row of
    state per episode: its :meth:`predict` checks the inputs, resets the rows whose episode
    starts, calls :meth:`update` for the step and checks the actions it returns.

    ## What a subclass supplies

    - ``n_signals`` (a class or instance attribute): the signals of one sample. An observation of
      ``history`` samples is cut to its newest; ``None`` takes each row whole.
    - ``start_batch(n_rows)`` (optional): a batch of a new size (the first call, or another
      number of rows) starts; allocate the per-row arrays. Every row is then reset.
    - ``reset_rows(rows)``: called before the step with the indices of the rows whose episode
      starts (``episode_start`` True, or every row of a new batch); forget their memory.
    - ``update(samples) -> actions``: every step, after the resets, with the newest samples,
      float64 ``(n_rows, n_signals)``; return the integer actions ``(n_rows,)``. The base
      copies them, so returning an array the detector keeps updating is safe.

    ``episode_start=None`` starts no row (except those of a new batch). A 1-D observation is
    one row, and its action is returned as a scalar.

    ## Where the state lives

    By default in the detector (``self``), and ``predict`` hands the caller's ``state`` back
    unchanged. A detector that carries its state in the ``state`` value instead (SB3's
    recurrent style: the input state is never modified) overrides :meth:`resumes`, which loads
    a given state into ``self``, and :meth:`next_state`, which returns it.
    """

    #: Signals of one sample (the observation's newest ``n_signals`` entries are one sample);
    #: ``None``: the observation's rows as they are.
    n_signals: int | None = None
    #: Rows of the current batch (``None`` before the first call).
    n_rows: int | None = None

    def predict(
        self,
        observation: NDArray[np.floating],
        state: Any = None,
        episode_start: NDArray[np.bool_] | None = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.int64], Any]:
        """Decide step ``k`` of every row.

        Args:
            observation: ``(n_rows, n_signals * history)``, or one ``(n_signals * history,)``.
            state: what the previous call returned, or None.
            episode_start: bool ``(n_rows,)``; True rows start a new episode with this
                observation (they are reset first). None: no row starts.
            deterministic: ignored (reference detectors are deterministic).

        Returns:
            ``(actions, state)``: int64 actions ``(n_rows,)`` (a scalar for a 1-D
            observation) and the state for the next call.

        Raises:
            ValueError: an observation or ``episode_start`` of another shape (naming the
                allowed ones), or actions of another shape than ``(n_rows,)``.
            TypeError: actions that are not integers.
        """
        samples, single = newest_samples(observation, self.n_signals)
        n_rows = samples.shape[0]
        starting = starting_rows(episode_start, n_rows)
        if not self.resumes(state, n_rows):
            self.n_rows = n_rows
            self.start_batch(n_rows)
            starting = np.arange(n_rows)
        if len(starting):
            self.reset_rows(starting)
        actions = np.asarray(self.update(samples))
        if actions.dtype.kind not in "iu":
            raise TypeError(
                f"{type(self).__name__}.update must return integer actions, got {actions.dtype}"
            )
        if actions.shape != (n_rows,):
            raise ValueError(
                f"{type(self).__name__}.update must return actions of shape "
                f"({n_rows},), got {actions.shape}"
            )
        actions = actions.astype(np.int64)  # a copy: the caller never sees the held array
        return (actions[0] if single else actions), self.next_state(state)

    # -- what a subclass supplies ---------------------------------------------------------
    def start_batch(self, n_rows: int) -> None:  # noqa: B027 - a stateless detector has none
        """Allocate the per-row state of a batch of ``n_rows`` (default: nothing)."""

    @abstractmethod
    def reset_rows(self, rows: NDArray[np.intp]) -> None:
        """Forget the memory of ``rows`` (their episode starts with this step)."""

    @abstractmethod
    def update(self, samples: NDArray[np.float64]) -> NDArray[np.integer]:
        """The actions ``(n_rows,)`` of this step from the newest samples ``(n_rows,
        n_signals)`` (float64), every row's state advanced by one step."""

    # -- where the state lives ------------------------------------------------------------
    def resumes(self, state: Any, n_rows: int) -> bool:
        """Whether the rows go on from their state (else :meth:`start_batch` starts a new
        batch). Default: the state is in ``self``, so they go on while the batch keeps its
        size; ``state`` is not looked at."""
        return n_rows == self.n_rows

    def next_state(self, state: Any) -> Any:
        """The state :meth:`predict` returns. Default: the caller's ``state``, unchanged."""
        return state
