"""The detector contract the leaderboard evaluates: :class:`Detector` and its factory."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from gymnasium import spaces


@runtime_checkable
class Detector(Protocol):
    """A batched, causal fault detector: Stable-Baselines3's ``predict`` (its
    ``PolicyPredictor``), so any SB3 policy is one unchanged.

    ## The call

    ```python
    actions, state = detector.predict(observation, state=None, episode_start=None,
                                      deterministic=True)
    ```

    The evaluator (``leaderboard/child.py``) makes one call per step ``k`` for a batch of
    ``n`` episodes that run in lockstep, and simulates step ``k + 1`` only after it has the
    decisions of step ``k``: a detector is causal by construction.

    - ``observation``: float32 ``(n, obs_dim)``, step ``k`` of every episode as the env returns
      it. With ``history=1`` (the leaderboard's) that is one sample of the signals the env's
      ``plant.observation_names`` lists, units in the names: two tanks ``level1_m``,
      ``level2_m`` and the commanded actuators ``P1 P2 V1 V2 V3 V4`` (0 or 1); DC motor
      ``motor_current_A generator_current_A tachometer_V speed_reference_rpm
      control_signal_V``; three tanks ``level1_m level2_m level3_m pump1_flow_m3_s
      pump2_flow_m3_s``. With ``history=H`` the last ``H`` samples, oldest first.
    - ``state``: what the previous call returned (None at the first call). SB3's recurrent
      policies carry their hidden state here; a detector may instead keep its state in itself
      and return None.
    - ``episode_start``: bool ``(n,)``, True where an episode starts with this observation:
      that row's memory must be forgotten first. The leaderboard starts every row together at
      step 0; other callers may restart rows one at a time.
    - ``deterministic``: always True from the evaluator.

    It returns ``(actions, state)``:

    - ``actions``: an integer numpy array ``(n,)``, one decision per episode for step ``k``:
      ``0`` = no fault, ``c >= 1`` = an alarm naming fault class ``c`` (the env's
      ``Discrete(1 + n_classes)``; the classes are the env catalogue's ``class_names``). The
      evaluator refuses another dtype, shape or range and fails the run with the message.
    - ``state``: handed back at the next call.

    The decision for one episode must depend on that episode's observations only: the batch
    is a convenience, not a signal, so results do not depend on how episodes are batched.

    ## Writing one

    :class:`fdi_gym.detectors.BatchDetector` does the shared part of ``predict`` (input checks,
    the rows' resets at episode starts, the action checks): a detector supplies
    ``reset_rows(rows)`` and ``update(samples) -> actions``. The smallest complete example
    (alarm with class ``1`` once a reading has been negative):

    ```python
    import numpy as np
    from fdi_gym.detectors import BatchDetector

    class NegativeReading(BatchDetector):
        def start_batch(self, n_rows: int) -> None:
            self.alarm = np.zeros(n_rows, dtype=np.int64)  # per-episode memory

        def reset_rows(self, rows: np.ndarray) -> None:
            self.alarm[rows] = 0

        def update(self, samples: np.ndarray) -> np.ndarray:
            self.alarm[(samples < 0).any(axis=1)] = 1  # held: faults are permanent
            return self.alarm

    def factory(*, env_id, observation_space, action_space):
        return NegativeReading()
    ```

    ``isinstance(obj, Detector)`` checks that ``obj`` has a ``predict`` (Python checks no
    signature at run time).
    """

    def predict(
        self,
        observation: NDArray[np.floating],
        state: Any = None,
        episode_start: NDArray[np.bool_] | None = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.integer], Any]:
        """The decisions ``(n,)`` for step ``k`` of the ``n`` episodes of ``observation``
        ``(n, obs_dim)``, and the state for the next call (see the class docstring)."""
        ...


class DetectorFactory(Protocol):
    """What a detector spec ``module:factory`` names: called once per detector process as
    ``factory(env_id=..., observation_space=..., action_space=...)`` with the env's id, its
    ``Box`` observation space (``history=1``) and its ``Discrete`` action space. It returns a
    :class:`Detector`, or raises (e.g. ``ValueError`` for an env it does not support: the run
    then fails with that message). It runs inside the load time limit, so it is the place to
    compile or warm up what the first step would otherwise pay for."""

    def __call__(
        self, *, env_id: str, observation_space: spaces.Box, action_space: spaces.Discrete
    ) -> Detector: ...
