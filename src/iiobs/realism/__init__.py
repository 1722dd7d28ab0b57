"""The real world in the loop, as parameters and draws: sensors, the plant against the model,
friction, lossy channels, and the ``ideal``, ``typical`` and ``harsh`` presets."""

from .config import (
    PRESET_NAMES,
    PRESETS,
    ChannelSpec,
    FrictionSpec,
    PlantSpec,
    Realism,
    SensorSpec,
    realism_from_table,
    stream,
)
from .plant import arm_mass, perturbed_plant, realize, resolve_friction
from .sensors import JointSensor

__all__ = [
    "PRESETS",
    "PRESET_NAMES",
    "ChannelSpec",
    "FrictionSpec",
    "JointSensor",
    "PlantSpec",
    "Realism",
    "SensorSpec",
    "arm_mass",
    "perturbed_plant",
    "realism_from_table",
    "realize",
    "resolve_friction",
    "stream",
]
