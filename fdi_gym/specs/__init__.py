"""The plants of the suite: one :class:`~fdi_gym.specs.base.PlantSpec` per plant.

:data:`SPECS` is the one list of plants; registration, env classes, dataset recipes' plants and
the splits' paper suites are derived from it; each spec also registers its paper-faithful
variant (:data:`PAPER_SPECS`). Suite order (boards, benchmark tables) is the
order here: append a new plant at the end.
"""

from fdi_gym.specs import dc_motor, three_tanks, two_tanks
from fdi_gym.specs.base import EnvDocs, PlantSpec

#: Every plant of the suite, by env id, in suite order.
SPECS: dict[str, PlantSpec] = {
    spec.env_id: spec for spec in (two_tanks.SPEC, dc_motor.SPEC, three_tanks.SPEC)
}


#: The paper-faithful variants: registered id -> the spec it is a variant of.
PAPER_SPECS: dict[str, PlantSpec] = {
    spec.paper_env_id: spec for spec in SPECS.values() if spec.has_variation
}


def spec_of(env_id: str) -> PlantSpec:
    """The spec of ``env_id`` (a ranked id or its paper variant's); an unknown id raises an
    error listing the suite's envs."""
    try:
        return SPECS[env_id] if env_id in SPECS else PAPER_SPECS[env_id]
    except (KeyError, TypeError):
        raise ValueError(
            f"unknown env {env_id!r}; the suite's envs are {list(SPECS)} and their "
            f"paper-faithful variants {list(PAPER_SPECS)}"
        ) from None


__all__ = ["PAPER_SPECS", "SPECS", "EnvDocs", "PlantSpec", "spec_of"]
