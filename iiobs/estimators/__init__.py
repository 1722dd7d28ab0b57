"""Joint-velocity estimators: the paper's observer and the baselines a practitioner would pick.

Every estimator has ``reset(y0, xh0=None)`` and ``step(y, u, dt, x_true=None) -> xh`` (see
:mod:`iiobs.estimators.base`).
"""

from .base import (FrictionCompensated, TrueVelocity, VelocityEstimator, check_dt,
                   check_vector)
from .differences import FiniteDifference
from .kalman import KinematicKalman, ModelKalman
from .levant import LevantDifferentiator
from .observer import AugmentedIIObserver
from .registry import ESTIMATORS, KINDS, EstimatorKind, Knob, build, check_knobs

__all__ = ["ESTIMATORS", "KINDS", "AugmentedIIObserver", "EstimatorKind", "FiniteDifference",
           "FrictionCompensated", "Knob", "build", "check_knobs",
           "KinematicKalman", "LevantDifferentiator", "ModelKalman", "TrueVelocity",
           "VelocityEstimator", "check_dt", "check_vector"]
