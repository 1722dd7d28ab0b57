"""The teleoperation simulation: two arms coupled by P+d control (Eq. 4) over delay channels,
the human and the wall, and the engine's drivers that run it."""

from .channel import DelayChannel, PacketChannel
from .controller import GainCheck, PDGains, check_gains, design_damping
from .coupler import BLOWUP_POSITION, BLOWUP_VELOCITY, Start, Teleoperator, require_same_nv
from .delay import ConstantDelay, DelayProfile, JitterDelay, SinusoidalDelay, TraceDelay
from .engine import driver_for, simulate_batch
from .environment import HumanForce, Wall
from .result import RunPlan, TeleopResult

__all__ = [
    "BLOWUP_POSITION",
    "BLOWUP_VELOCITY",
    "ConstantDelay",
    "DelayChannel",
    "DelayProfile",
    "GainCheck",
    "HumanForce",
    "JitterDelay",
    "PDGains",
    "PacketChannel",
    "RunPlan",
    "SinusoidalDelay",
    "Start",
    "TeleopResult",
    "Teleoperator",
    "TraceDelay",
    "Wall",
    "check_gains",
    "design_damping",
    "driver_for",
    "require_same_nv",
    "simulate_batch",
]
