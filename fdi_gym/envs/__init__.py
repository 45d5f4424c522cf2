"""The Gymnasium envs: one shared contract (``base``), one module per plant."""

from fdi_gym.envs.base import INFO_KEYS, FaultDetectionEnv
from fdi_gym.envs.two_tanks import TwoTanksFaultEnv

__all__ = ["INFO_KEYS", "FaultDetectionEnv", "TwoTanksFaultEnv"]

from fdi_gym.envs.dc_motor import DCMotorFaultEnv, DCMotorFaultVectorEnv

__all__ += ["DCMotorFaultEnv", "DCMotorFaultVectorEnv"]
