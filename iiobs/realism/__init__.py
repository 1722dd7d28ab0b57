"""The real world in the loop: sensors, plant against model, friction, lossy channels."""

from .config import (PRESET_NAMES, PRESETS, ChannelSpec, FrictionSpec, PlantSpec, Realism,
                     SensorSpec, realism_from_table, stream)
from .network import GilbertElliott, PacketChannel
from .plant import arm_mass, perturbed_plant, realize, resolve_friction
from .sensors import JointSensor

__all__ = ["PRESETS", "PRESET_NAMES", "ChannelSpec", "FrictionSpec", "GilbertElliott",
           "JointSensor", "PacketChannel", "PlantSpec", "Realism", "SensorSpec", "arm_mass",
           "perturbed_plant", "realism_from_table", "realize", "resolve_friction", "stream"]
