"""Joint-velocity estimators: the paper's observer and the baselines a practitioner would pick.

Every estimator has ``reset(y0, xh0=None)`` and ``step(y, u, dt, x_true=None) -> xh`` (see
:mod:`iiobs.estimators.base`).
"""

from .base import (FrictionCompensated, NativeEstimator, TrueVelocity, VelocityEstimator,
                   check_dt, check_vector)
from .differences import FiniteDifference
from .kalman import KinematicKalman, ModelKalman
from .levant import LevantDifferentiator
from .observer import AugmentedIIObserver
from .registry import (BUILTIN, ESTIMATORS, KINDS, EstimatorKind, Knob, build, builtin,
                       check_knobs)

__all__ = ["BUILTIN", "ESTIMATORS", "KINDS", "AugmentedIIObserver", "EstimatorKind", "FiniteDifference",
           "FrictionCompensated", "Knob", "NativeEstimator", "build", "builtin", "check_knobs",
           "KinematicKalman", "LevantDifferentiator", "ModelKalman", "TrueVelocity",
           "VelocityEstimator", "check_dt", "check_vector"]
