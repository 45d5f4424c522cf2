"""The one way fdi-gym reaches Ray (the optional ``distributed`` extra).

``connect(address)`` joins the cluster at ``address`` (``None``: ``$RAY_ADDRESS`` if set, else
a local instance started here). The leaderboard (``--backend ray``), the dataset generator and
the SB3 sweep all connect through it, so the rule for which cluster is used lives here.
"""

from __future__ import annotations

import os
from typing import Any

#: The extra that installs Ray (pinned in constraints.txt).
INSTALL_HINT = 'pip install -e ".[distributed]" -c constraints.txt'


class RayUnavailableError(ImportError):
    """Ray is not installed here."""


def require_ray() -> Any:
    """The ``ray`` module, or :class:`RayUnavailableError` saying how to install it."""
    try:
        import ray
    except ImportError:
        raise RayUnavailableError(f"Ray is not installed: {INSTALL_HINT}") from None
    return ray


def connect(address: str | None = None, num_cpus: int | None = None) -> tuple[Any, bool]:
    """``(ray, started_here)``: Ray initialised for the cluster at ``address`` (``None``:
    ``$RAY_ADDRESS`` if set, else a local instance with ``num_cpus`` CPUs, default all, and no
    dashboard). ``started_here``: this call started Ray (the caller shuts it down)."""
    ray = require_ray()
    if ray.is_initialized():
        return ray, False
    address = address or os.environ.get("RAY_ADDRESS") or None
    # The driver's working directory is not shipped to workers: they run the installed code.
    if address is None:
        ray.init(
            num_cpus=num_cpus, include_dashboard=False, log_to_driver=False, configure_logging=False
        )
    else:
        ray.init(address=address, log_to_driver=False, configure_logging=False)
    return ray, True
