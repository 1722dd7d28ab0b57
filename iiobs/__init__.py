"""iiobs: augmented Immersion-and-Invariance velocity observers (n + 2 states) and P+d bilateral
teleoperation over time-varying delays, for any fixed-base URDF, on Pinocchio.

Implements Yang, Constantinescu and Shi, "Globally Stable Output Feedback Synchronization of
Teleoperation with Time-Varying Delays" (equation numbers in docstrings refer to it).
"""

from .bounds import Bounds, BoundsSearch, estimate_bounds
from .errors import IiobsError
from .estimators import FiniteDifference, TrueVelocity, VelocityEstimator
from .observer import AugmentedIIObserver
from .robot import Robot, bundled_robot_names, load_robot

__all__ = [
    "AugmentedIIObserver",
    "Bounds",
    "BoundsSearch",
    "FiniteDifference",
    "IiobsError",
    "Robot",
    "TrueVelocity",
    "VelocityEstimator",
    "bundled_robot_names",
    "estimate_bounds",
    "load_robot",
]

__version__ = "0.1.0"
