"""Joint-velocity estimators: the paper's observer and the baselines a practitioner would pick.

Every estimator has ``reset(y0, xh0=None)`` and ``step(y, u, dt, x_true=None) -> xh`` (see
:mod:`iiobs.estimators.base`); the names, knobs and defaults are in
:mod:`iiobs.estimators.kinds`. The classes are imported on first use.
"""

import importlib
from typing import TYPE_CHECKING

from .kinds import ESTIMATORS, KINDS, EstimatorKind, Knob, check_knobs, kind

_EXPORTS = {
    "AugmentedIIObserver": ".observer",
    "BUILTIN": ".registry",
    "FiniteDifference": ".differences",
    "FrictionCompensated": ".base",
    "KinematicKalman": ".kalman",
    "LevantDifferentiator": ".levant",
    "ModelKalman": ".kalman",
    "NativeEstimator": ".base",
    "TrueVelocity": ".base",
    "VelocityEstimator": ".base",
    "build": ".registry",
    "builtin": ".registry",
    "check_dt": ".base",
    "check_vector": ".base",
}


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'iiobs.estimators' has no attribute {name!r}")


if TYPE_CHECKING:
    from .base import (
        FrictionCompensated,
        NativeEstimator,
        TrueVelocity,
        VelocityEstimator,
        check_dt,
        check_vector,
    )
    from .differences import FiniteDifference
    from .kalman import KinematicKalman, ModelKalman
    from .levant import LevantDifferentiator
    from .observer import AugmentedIIObserver
    from .registry import BUILTIN, build, builtin

__all__ = [
    "BUILTIN",
    "ESTIMATORS",
    "KINDS",
    "AugmentedIIObserver",
    "EstimatorKind",
    "FiniteDifference",
    "FrictionCompensated",
    "KinematicKalman",
    "Knob",
    "LevantDifferentiator",
    "ModelKalman",
    "NativeEstimator",
    "TrueVelocity",
    "VelocityEstimator",
    "build",
    "builtin",
    "check_dt",
    "check_knobs",
    "check_vector",
    "kind",
]
