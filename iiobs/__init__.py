"""iiobs: augmented Immersion-and-Invariance velocity observers (n + 2 states) and P+d bilateral
teleoperation over time-varying delays, for any fixed-base URDF, on Pinocchio.

Implements Yang, Constantinescu and Shi, "Globally Stable Output Feedback Synchronization of
Teleoperation with Time-Varying Delays" (equation numbers in docstrings refer to it).
"""

from .bounds import Bounds, BoundsSearch, estimate_bounds
from .controller import GainCheck, PDGains, check_gains, design_damping
from .delay import (ConstantDelay, DelayChannel, DelayProfile, JitterDelay, SinusoidalDelay,
                    TraceDelay)
from .environment import HumanForce, Wall
from .errors import IiobsError
from .estimators import FiniteDifference, TrueVelocity, VelocityEstimator
from .estimators import AugmentedIIObserver
from .robot import Robot, bundled_robot_names, load_robot
from .teleop import Teleoperator, TeleopResult

__all__ = [
    "AugmentedIIObserver",
    "Bounds",
    "BoundsSearch",
    "ConstantDelay",
    "DelayChannel",
    "DelayProfile",
    "FiniteDifference",
    "GainCheck",
    "HumanForce",
    "IiobsError",
    "JitterDelay",
    "PDGains",
    "Robot",
    "SinusoidalDelay",
    "TeleopResult",
    "Teleoperator",
    "TraceDelay",
    "TrueVelocity",
    "VelocityEstimator",
    "Wall",
    "bundled_robot_names",
    "check_gains",
    "design_damping",
    "estimate_bounds",
    "load_robot",
]

__version__ = "0.1.0"
