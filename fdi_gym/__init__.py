"""fdi-gym: Gymnasium benchmark suite for fault detection and isolation.

Importing the package registers its envs (idempotently)::

    import gymnasium as gym
    import fdi_gym  # noqa: F401

    env = gym.make("TwoTanks-Fault-v0")
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

__version__ = "0.1.0"

#: Every env of the suite: id -> (entry point, episode steps).
ENV_SPECS: dict[str, tuple[str, int]] = {
    "TwoTanks-Fault-v0": ("fdi_gym.envs.two_tanks:TwoTanksFaultEnv", 5000),
    "DCMotor-Fault-v0": ("fdi_gym.envs.dc_motor:DCMotorFaultEnv", 5000),
}

#: Native vector envs (``gymnasium.make_vec(id, n, vectorization_mode="vector_entry_point")``,
#: also make_vec's default mode): id -> vector entry point.
VECTOR_ENTRY_POINTS: dict[str, str] = {
    "TwoTanks-Fault-v0": "fdi_gym.envs.two_tanks:TwoTanksFaultVectorEnv",
    "DCMotor-Fault-v0": "fdi_gym.envs.dc_motor:DCMotorFaultVectorEnv",
}


def _register_envs() -> None:
    for env_id, (entry_point, episode_steps) in ENV_SPECS.items():
        # Re-importing (e.g. in a subprocess vector env, or via "fdi_gym:ENV_ID") must not
        # re-register: Gymnasium warns on overriding an existing id.
        if env_id in registry:
            continue
        register(
            id=env_id,
            entry_point=entry_point,
            vector_entry_point=VECTOR_ENTRY_POINTS.get(env_id),
            max_episode_steps=episode_steps,
        )


_register_envs()

__all__ = ["ENV_SPECS", "VECTOR_ENTRY_POINTS", "__version__"]
