"""fdi-gym: Gymnasium benchmark suite for fault detection and isolation.

Importing the package registers its envs (idempotently), per plant spec
(:data:`fdi_gym.specs.SPECS`): the ranked env with realistic per-episode variation, its
paper-faithful variant (``variation="paper"``, :mod:`fdi_gym.plants.variation`) and the ids of
earlier versions (:attr:`fdi_gym.specs.PlantSpec.earlier_ids`, the paper variant too)::

    import gymnasium as gym
    import fdi_gym  # noqa: F401

    env = gym.make("TwoTanks-Fault-v1")                  # ranked: realistic variation
    paper = gym.make("TwoTanks-Fault-Paper-v1")          # messai2005's fixed setting
    v0 = gym.make("TwoTanks-Fault-v0")                   # the same as the paper variant

Without the import, Gymnasium's module prefix imports the package first:
``gym.make("fdi_gym:TwoTanks-Fault-v1")`` (Gymnasium 1.x reads no plugin entry points).
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from fdi_gym.specs import PAPER_SPECS, SPECS, PlantSpec, spec_of

# The one place of the version: pyproject.toml reads it from here (``dynamic = ["version"]``),
# so a wheel's metadata says the same. Not read from the installed metadata: an editable
# install keeps the version it was installed with (a checkout after a bump would report the
# old one). Bump it together with a CHANGELOG section and CITATION.cff (tests/test_version.py).
__version__ = "0.3.0"


def _register_envs() -> None:
    for spec in SPECS.values():
        for env_id, kwargs in spec.registrations.items():
            # Re-importing (e.g. in a subprocess vector env, or via "fdi_gym:ENV_ID") must not
            # re-register: Gymnasium warns on overriding an existing id.
            if env_id in registry:
                continue
            entry_point, vector_entry_point = spec.entry_point, spec.vector_entry_point
            if spec.earlier_ids.get(env_id):
                # An earlier id whose physics is gone: made with its warning.
                entry_point = "fdi_gym.envs.earlier:make_env"
                vector_entry_point = "fdi_gym.envs.earlier:make_vector_env"
                kwargs = {**kwargs, "earlier_id": env_id}
            register(
                id=env_id,
                entry_point=entry_point,
                vector_entry_point=vector_entry_point,
                max_episode_steps=spec.episode_steps,
                kwargs=kwargs,
            )


_register_envs()

__all__ = ["PAPER_SPECS", "SPECS", "PlantSpec", "__version__", "spec_of"]
