"""iiobs: augmented Immersion-and-Invariance velocity observers (n + 2 states) and P+d bilateral
teleoperation over time-varying delays, for any fixed-base URDF, on Pinocchio.

Implements Yang, Constantinescu and Shi, "Globally Stable Output Feedback Synchronization of
Teleoperation with Time-Varying Delays" (equation numbers in docstrings refer to it).
"""

from .bounds import Bounds, BoundsSearch, cached_bounds, estimate_bounds
from .errors import (ConfigError, DivergedError, EngineError, IiobsError, InputError, LogError,
                     ModelError)
from .estimators import (AugmentedIIObserver, FiniteDifference, FrictionCompensated,
                         KinematicKalman, LevantDifferentiator, ModelKalman, TrueVelocity,
                         VelocityEstimator)
from .friction import FrictionModel
from .realism import Realism, realism_from_table
from .robot import Robot, bundled_robot_names, load_robot
from .teleop import (ConstantDelay, DelayChannel, DelayProfile, GainCheck, HumanForce,
                     JitterDelay, PacketChannel, PDGains, SinusoidalDelay, TeleopResult,
                     Teleoperator, TraceDelay, Wall, check_gains, design_damping, driver_for,
                     simulate_batch)

__all__ = [
    "AugmentedIIObserver",
    "Bounds",
    "BoundsSearch",
    "ConfigError",
    "ConstantDelay",
    "DelayChannel",
    "DelayProfile",
    "DivergedError",
    "EngineError",
    "FiniteDifference",
    "FrictionCompensated",
    "FrictionModel",
    "GainCheck",
    "HumanForce",
    "IiobsError",
    "InputError",
    "JitterDelay",
    "KinematicKalman",
    "LevantDifferentiator",
    "LogError",
    "ModelError",
    "ModelKalman",
    "PDGains",
    "PacketChannel",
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
    "driver_for",
    "estimate_bounds",
    "load_robot",
    "realism_from_table",
    "simulate_batch",
]

__version__ = "0.1.0"
