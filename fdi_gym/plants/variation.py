"""Per-episode variation of a plant: the two modes, and the draws every plant shares.

A real rig is never the nominal one: its parameters sit somewhere in their tolerance bands, its
disturbances change, it starts wherever operation left it. A detector that only works on the
nominal plant is lucky, not good. So every plant has two modes, chosen by the ``variation``
field of its parameter dataclass (an env kwarg, ``gym.make(env_id, variation="paper")``; the
``<Name>-Fault-Paper-v<n>`` ids register it):

* ``"realistic"`` (the default, the ranked envs): per episode, from the episode's generator,
  the physical parameters are drawn in documented tolerance bands
  (:meth:`fdi_gym.plants.base.Plant.episode_parameters` with the plant's
  :meth:`~fdi_gym.plants.base.Plant.parameter_spread`), the initial state is drawn around
  steady operation (the plant's ``initial_state``), the disturbances vary (its
  ``draw_exogenous``) and the fault sizes are drawn from ranges (its catalogue).
* ``"paper"``: the papers' exact settings: fixed nominal parameters, the papers' operating
  point, load and fault sizes. The reproduction reports run here; nothing is ranked here.

What a plant supplies for the realistic mode (the hooks of :mod:`fdi_gym.plants.base`, nothing
else): a ``variation`` field in its parameter dataclass, checked by :func:`check_variation`;
``parameter_spread()`` (relative half-width of the uniform band of every per-row parameter, 0
for the fault-only ones and in paper mode); the draws of ``initial_state`` and
``draw_exogenous`` in realistic mode; and the magnitude ranges of its catalogue. The ranges and
their sources are documented in ``docs/<plant>.md``.
"""

from __future__ import annotations

import math

import numpy as np

from fdi_gym._jit import jit

#: The variation modes, default first.
VARIATIONS = ("realistic", "paper")
REALISTIC, PAPER = VARIATIONS


def check_variation(value: object) -> str:
    """``value`` if it is one of :data:`VARIATIONS`; else a ValueError naming the allowed ones."""
    if value not in VARIATIONS:
        raise ValueError(f"variation must be one of {list(VARIATIONS)}, got {value!r}")
    return str(value)


def draw_relative(
    rng: np.random.Generator, nominal: np.ndarray, half_width: np.ndarray
) -> np.ndarray:
    """``nominal * (1 + half_width * u)`` with ``u`` uniform in ``[-1, 1)``, one draw per entry
    (always ``len(nominal)`` draws, whatever the widths, so that what the episode draws next
    does not depend on them). A uniform band is what a tolerance states: every value inside it
    is as likely as any other, nothing outside it occurs."""
    u = rng.random(len(nominal))
    return nominal * (1.0 + half_width * (2.0 * u - 1.0))


@jit(inline=True)
def ou_step(value, mean, std, decay, rng):
    """One step of an Ornstein-Uhlenbeck process sampled exactly: ``decay = exp(-dt / tau)``,
    stationary standard deviation ``std`` around ``mean``."""
    innovation = std * math.sqrt(1.0 - decay * decay)
    return mean + decay * (value - mean) + innovation * rng.standard_normal()


__all__ = ["PAPER", "REALISTIC", "VARIATIONS", "check_variation", "draw_relative", "ou_step"]
