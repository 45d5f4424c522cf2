"""The Gymnasium envs: one shared contract (``base``), the batched simulation and the native
vector env (``vector``), one module per plant with its env and its vector env."""

from fdi_gym.envs.base import INFO_KEYS, FaultDetectionEnv
from fdi_gym.envs.dc_motor import DCMotorFaultEnv, DCMotorFaultVectorEnv
from fdi_gym.envs.two_tanks import TwoTanksFaultEnv, TwoTanksFaultVectorEnv
from fdi_gym.envs.vector import FaultDetectionVectorEnv

__all__ = [
    "INFO_KEYS",
    "DCMotorFaultEnv",
    "DCMotorFaultVectorEnv",
    "FaultDetectionEnv",
    "FaultDetectionVectorEnv",
    "TwoTanksFaultEnv",
    "TwoTanksFaultVectorEnv",
]
