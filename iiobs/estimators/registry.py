"""Every estimator a run can use, by name, with its knobs (what tuning may change) and their
defaults and search ranges."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import ConfigError
from ..robot import Robot
from .base import FrictionCompensated, NativeEstimator, TrueVelocity, VelocityEstimator
from .differences import FiniteDifference
from .kalman import KinematicKalman, ModelKalman
from .levant import LevantDifferentiator
from .observer import AugmentedIIObserver


@dataclass(frozen=True)
class Knob:
    """One tunable parameter: its default and the (log-scale) range tuning searches."""

    name: str
    default: float
    low: float
    high: float
    unit: str


@dataclass(frozen=True)
class EstimatorKind:
    name: str
    description: str
    knobs: tuple[Knob, ...] = ()
    uses_model: bool = False
    #: built from AugmentedIIObserver's bounds and parameters (the ``observer`` of build)
    observer: bool = False


_CUTOFF = Knob("cutoff_hz", 50.0, 1.0, 450.0, "Hz")
_POSITION_NOISE = Knob("position_noise", 1e-5, 1e-8, 1.0, "rad")
_JERK = Knob("process_noise", 1e4, 1e-4, 1e14, "rad^2/s^5")

KINDS: dict[str, EstimatorKind] = {k.name: k for k in (
    EstimatorKind("state", "true velocity (state feedback, a simulation baseline)"),
    EstimatorKind("observer", "the paper's observer (Eq. 3) as designed", (), True, True),
    EstimatorKind("observer_dob", "the observer with kx as a bandwidth and a torque "
                  "disturbance estimate (beyond the paper)",
                  (Knob("bandwidth_hz", 50.0, 1.0, 450.0, "Hz"),
                   Knob("disturbance_hz", 2.0, 0.05, 50.0, "Hz")), True, True),
    EstimatorKind("finite_difference", "backward difference + first-order low-pass", (_CUTOFF,)),
    EstimatorKind("finite_difference_bw2", "backward difference + 2nd-order Butterworth",
                  (_CUTOFF,)),
    EstimatorKind("levant", "Levant's robust exact differentiator, implicit",
                  (Knob("lipschitz", 10.0, 1e-2, 1e4, "rad/s^2"),)),
    EstimatorKind("kinematic_kalman", "constant-acceleration Kalman filter",
                  (_POSITION_NOISE, _JERK)),
    EstimatorKind("model_kalman", "the kinematic Kalman filter with the model's acceleration "
                  "as input", (_POSITION_NOISE, _JERK), True),
)}

#: Estimators that estimate (every kind but state feedback).
ESTIMATORS = tuple(k for k in KINDS if k != "state")

#: The built-in classes, which the engine runs itself (exactly these: a subclass may step
#: differently, so it runs as Python).
BUILTIN = (AugmentedIIObserver, FiniteDifference, KinematicKalman, LevantDifferentiator,
           ModelKalman, TrueVelocity)


def builtin(estimator) -> NativeEstimator | FrictionCompensated | None:
    """``estimator`` if the engine runs it as it is (a built-in class, or one wrapped in
    :class:`FrictionCompensated`), else None (a class of your own)."""
    inner = estimator.inner if type(estimator) is FrictionCompensated else estimator
    return estimator if type(inner) in BUILTIN else None


def kind(name: str) -> EstimatorKind:
    if name not in KINDS:
        raise ConfigError(f"unknown estimator '{name}' (choose from {', '.join(KINDS)})")
    return KINDS[name]


def check_knobs(name: str, knobs: dict, where: str = "") -> dict[str, float]:
    """``knobs`` for estimator ``name`` with defaults filled in; unknown or non-positive knobs
    are an error naming them."""
    k = kind(name)
    allowed = {kn.name: kn for kn in k.knobs}
    unknown = sorted(set(knobs) - set(allowed))
    if unknown:
        what = ", ".join(allowed) if allowed else "none"
        raise ConfigError(f"{where}estimator {name} has no knob '{unknown[0]}' (knobs: {what})")
    out = {}
    for kn in k.knobs:
        value = knobs.get(kn.name, kn.default)
        if isinstance(value, bool) or not (isinstance(value, (int, float))
                                           and math.isfinite(value) and value > 0):
            raise ConfigError(f"{where}estimator {name}: {kn.name} must be a number > 0 "
                             f"({kn.unit}), got {value!r}")
        out[kn.name] = float(value)
    return out


def build(name: str, robot: Robot, knobs: dict | None = None, observer: dict | None = None,
          rate_hz: float | None = None, friction=None, offset=None) -> VelocityEstimator:
    """Estimator ``name`` for ``robot``. ``observer``: AugmentedIIObserver's bounds and
    parameters (used by the observer kinds only); ``rate_hz``: the nominal sample rate (the
    Butterworth filter's design rate); ``friction`` (a FrictionModel) and ``offset`` (N m):
    what a model-based estimator is told of joint friction and torque sensor offsets
    (:class:`FrictionCompensated`; ignored by the others)."""
    est = _build(name, robot, check_knobs(name, knobs or {}), observer, rate_hz)
    if KINDS[name].uses_model and (friction is not None or offset is not None):
        return FrictionCompensated(est, friction, offset)
    return est


def _build(name: str, robot: Robot, k: dict, observer: dict | None,
           rate_hz: float | None) -> VelocityEstimator:
    n = robot.nv
    if name == "state":
        return TrueVelocity(n)
    if name in ("observer", "observer_dob"):
        if observer is None:
            raise ConfigError(f"estimator {name} needs the observer's bounds and parameters")
        if name == "observer_dob":  # its bandwidth replaces any cap on kx
            observer = {key: v for key, v in observer.items() if key != "kx_max"}
        return AugmentedIIObserver(robot, **observer, **k)
    if name == "finite_difference":
        return FiniteDifference(n, k["cutoff_hz"], order=1)
    if name == "finite_difference_bw2":
        return FiniteDifference(n, k["cutoff_hz"], order=2, rate_hz=rate_hz)
    if name == "levant":
        return LevantDifferentiator(n, k["lipschitz"])
    if name == "kinematic_kalman":
        return KinematicKalman(n, k["position_noise"], k["process_noise"])
    return ModelKalman(robot, k["position_noise"], k["process_noise"])
