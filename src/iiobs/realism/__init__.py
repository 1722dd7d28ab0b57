"""The real world in the loop, as parameters and draws: sensors, the plant against the model,
friction, lossy channels, and the ``ideal``, ``typical`` and ``harsh`` presets."""

from typing import TYPE_CHECKING

from ..lazy import lazy_exports

_EXPORTS = {
    "PRESETS": ".presets",
    "PRESET_NAMES": ".presets",
    "ChannelSpec": ".config",
    "FrictionSpec": ".config",
    "PlantSpec": ".config",
    "Realism": ".config",
    "SensorSpec": ".config",
    "realism_from_table": ".config",
    "stream": ".config",
    "arm_mass": ".plant",
    "perturbed_plant": ".plant",
    "realize": ".plant",
    "resolve_friction": ".plant",
    "JointSensor": ".sensors",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())

if TYPE_CHECKING:
    from .config import (
        ChannelSpec,
        FrictionSpec,
        PlantSpec,
        Realism,
        SensorSpec,
        realism_from_table,
        stream,
    )
    from .plant import arm_mass, perturbed_plant, realize, resolve_friction
    from .presets import PRESET_NAMES, PRESETS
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
