"""Entry points of the earlier env ids whose physics is gone (:attr:`PlantSpec.earlier_ids`
with a warning): the paper-faithful variant, made with a warning that says what differs.

An earlier id that reproduces its version bit for bit (``TwoTanks-Fault-v0``) is registered
with the plant's own entry points and gives no warning. ``DCMotor-Fault-v0`` runs patan2007's
setting, but fdi-gym 0.1.0's v0 drove the motor by voltage: an id people have written down
must keep working, and must not pretend to be the env they measured on.
"""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING, Any

from fdi_gym.specs import SPECS, PlantSpec

if TYPE_CHECKING:
    from fdi_gym.envs.base import FaultDetectionEnv
    from fdi_gym.envs.vector import FaultDetectionVectorEnv


def _spec_with(earlier_id: str) -> PlantSpec:
    for spec in SPECS.values():
        if spec.earlier_ids.get(earlier_id):
            return spec
    known = [e for spec in SPECS.values() for e, text in spec.earlier_ids.items() if text]
    raise ValueError(
        f"earlier_id must be an earlier env id with a warning, one of {known}; got {earlier_id!r}"
    )


def _warn(spec: PlantSpec, earlier_id: str) -> None:
    # One warning per process (Python's default filter shows a UserWarning once per place).
    warnings.warn(f"{earlier_id}: {spec.earlier_ids[earlier_id]}", UserWarning, stacklevel=3)


def make_env(earlier_id: str, **kwargs: Any) -> FaultDetectionEnv:
    """The env of ``earlier_id`` (its spec's env class with the registered kwargs, i.e. the
    paper-faithful variant), after the id's warning."""
    from fdi_gym.envs import ENV_CLASSES

    spec = _spec_with(earlier_id)
    _warn(spec, earlier_id)
    return ENV_CLASSES[spec.env_id](**kwargs)


def make_vector_env(num_envs: int, earlier_id: str, **kwargs: Any) -> FaultDetectionVectorEnv:
    """The native vector env of ``earlier_id``, after the id's warning."""
    from fdi_gym.envs import VECTOR_ENV_CLASSES

    spec = _spec_with(earlier_id)
    _warn(spec, earlier_id)
    return VECTOR_ENV_CLASSES[spec.env_id](num_envs=num_envs, **kwargs)
