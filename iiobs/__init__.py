"""iiobs: augmented Immersion-and-Invariance velocity observers (n + 2 states) and P+d bilateral
teleoperation over time-varying delays, for any fixed-base URDF, on Pinocchio.

Implements Yang, Constantinescu and Shi, "Globally Stable Output Feedback Synchronization of
Teleoperation with Time-Varying Delays" (equation numbers in docstrings refer to it).
"""

from .bounds import Bounds, BoundsSearch, cached_bounds, estimate_bounds
from .controller import GainCheck, PDGains, check_gains, design_damping
from .delay import (ConstantDelay, DelayChannel, DelayProfile, JitterDelay, SinusoidalDelay,
                    TraceDelay)
from .environment import HumanForce, Wall
from .errors import IiobsError
from .estimators import (AugmentedIIObserver, FiniteDifference, FrictionCompensated,
                         KinematicKalman, LevantDifferentiator, ModelKalman, TrueVelocity,
                         VelocityEstimator)
from .friction import FrictionModel
from .lockstep import simulate_lockstep
from .realism import Realism, realism_from_table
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
    "FrictionCompensated",
    "FrictionModel",
    "GainCheck",
    "HumanForce",
    "IiobsError",
    "JitterDelay",
    "KinematicKalman",
    "LevantDifferentiator",
    "ModelKalman",
    "PDGains",
    "Realism",
    "Robot",
    "SinusoidalDelay",
    "TeleopResult",
    "Teleoperator",
    "TraceDelay",
    "TrueVelocity",
    "VelocityEstimator",
    "Wall",
    "bundled_robot_names",
    "cached_bounds",
    "check_gains",
    "design_damping",
    "estimate_bounds",
    "load_robot",
    "realism_from_table",
    "simulate_lockstep",
]

__version__ = "0.1.0"
