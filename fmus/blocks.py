"""Registry of the blocks that `quadcosim build` turns into FMUs (model name -> module of its class)."""

from __future__ import annotations

import importlib

BLOCKS: dict[str, str] = {
    "QuadrotorPlant": "fmus.plant.quadrotor_plant",
    "IsmcAttitudeController": "fmus.attitude.ismc_attitude_controller",
    "PidAttitudeController": "fmus.attitude.pid_attitude_controller",
    "PdPositionController": "fmus.position.pd_position_controller",
    "ReferenceTrajectory": "fmus.reference.reference_trajectory",
    "WindDisturbance": "fmus.disturbance.wind_disturbance",
}


def block_class(name: str) -> type:
    """The pythonfmu slave class of a registered block."""
    if name not in BLOCKS:
        raise KeyError(f"unknown block {name!r}; known blocks: {', '.join(BLOCKS)}")
    return getattr(importlib.import_module(BLOCKS[name]), name)
