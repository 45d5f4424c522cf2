"""Fault injection, kept apart from the plants: effects, the batched injector, catalogues."""

from fdi_gym.faults.catalogue import NOMINAL, FaultCatalogue, FaultClass, Scenario, scenario_table
from fdi_gym.faults.effects import (
    ActuatorStuck,
    FaultEffect,
    ParameterChange,
    SensorBias,
    SensorDrift,
    SensorDropout,
    SensorFreeze,
    SensorGain,
)
from fdi_gym.faults.injector import FaultInjector

__all__ = [
    "NOMINAL",
    "ActuatorStuck",
    "FaultCatalogue",
    "FaultClass",
    "FaultEffect",
    "FaultInjector",
    "ParameterChange",
    "Scenario",
    "SensorBias",
    "SensorDrift",
    "SensorDropout",
    "SensorFreeze",
    "SensorGain",
    "scenario_table",
]
