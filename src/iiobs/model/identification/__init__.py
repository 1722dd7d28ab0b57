"""Identification from a recorded log: consistent inertias, the linear torque model, the
cross-validated fit of bodies, rotor inertia, friction and payload, and the URDF it writes."""

from .fit import Identified, IdentifyOptions, identify
from .inertia import check_consistent, defect, nearest_consistent
from .urdf_writer import write_urdf

__all__ = [
    "Identified",
    "IdentifyOptions",
    "check_consistent",
    "defect",
    "identify",
    "nearest_consistent",
    "write_urdf",
]
