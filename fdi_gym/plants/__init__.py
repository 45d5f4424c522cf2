"""Plant physics: batched closed-loop simulators, one module per plant."""

from fdi_gym.plants.base import Plant
from fdi_gym.plants.dc_motor import DCMotorParameters, DCMotorPlant
from fdi_gym.plants.three_tanks import ThreeTanksParameters, ThreeTanksPlant
from fdi_gym.plants.two_tanks import TwoTanksParameters, TwoTanksPlant

__all__ = [
    "DCMotorParameters",
    "DCMotorPlant",
    "Plant",
    "ThreeTanksParameters",
    "ThreeTanksPlant",
    "TwoTanksParameters",
    "TwoTanksPlant",
]
