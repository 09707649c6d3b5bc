"""Registry of the blocks that `quadcosim build` turns into FMUs (model name -> module of its class)."""

from __future__ import annotations

import importlib
from typing import Any, ClassVar, Protocol

BLOCKS: dict[str, str] = {
    "QuadrotorPlant": "fmus.plant.quadrotor_plant",
    "IsmcAttitudeController": "fmus.attitude.ismc_attitude_controller",
    "PidAttitudeController": "fmus.attitude.pid_attitude_controller",
    "PdPositionController": "fmus.position.pd_position_controller",
    "ReferenceTrajectory": "fmus.reference.reference_trajectory",
    "WindDisturbance": "fmus.disturbance.wind_disturbance",
    "SuperTwistingAttitudeController": "fmus.attitude.sta_attitude_controller",
    "ControlAllocator": "fmus.actuators.control_allocator",
    "MotorDynamics": "fmus.actuators.motor_dynamics",
    "SensorModel": "fmus.sensing.sensor_model",
    "AttitudeEstimator": "fmus.sensing.attitude_estimator",
    "LqgAttitudeController": "fmus.attitude.lqg_attitude_controller",
    "IndiAttitudeController": "fmus.attitude.indi_attitude_controller",
    "LoopInjection": "fmus.actuators.loop_injection",
}


class BlockClass(Protocol):
    """What a block class offers its users, as fmus.fmi.slave.Block declares it (not imported: fmus.fmi
    imports this registry, and the import contracts forbid the cycle)."""

    #: the block's fmus.fmi.variables.Variable declarations
    VARIABLES: ClassVar[tuple[Any, ...]]


def block_class(name: str) -> type[BlockClass]:
    """The pythonfmu slave class of a registered block."""
    if name not in BLOCKS:
        raise KeyError(f"unknown block {name!r}; known blocks: {', '.join(BLOCKS)}")
    return getattr(importlib.import_module(BLOCKS[name]), name)
