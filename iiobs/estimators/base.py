"""The velocity-estimator interface, state feedback, and a friction-aware wrapper.

Every estimator has ``reset(y0, xh0=None)`` and ``step(y, u, dt, x_true=None) -> xh``: ``y`` the
measured joint coordinates at the new sample (rad), ``u`` the total torque applied over the
interval just ended (N m), ``dt`` the interval (s). ``x_true`` is the true velocity, which only
state feedback (a simulation baseline) reads.
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import numpy as np

from ..errors import IiobsError


@runtime_checkable
class VelocityEstimator(Protocol):
    """What the teleoperation loop needs from a joint-velocity estimator."""

    name: str
    nv: int

    def reset(self, y0: np.ndarray, xh0: np.ndarray | None = None) -> None: ...

    def step(
        self, y: np.ndarray, u: np.ndarray, dt: float, x_true: np.ndarray | None = None
    ) -> np.ndarray: ...

    @property
    def xh(self) -> np.ndarray: ...


def check_vector(name: str, value, n: int) -> np.ndarray:
    """``value`` as a finite float array of shape (n,), or an IiobsError naming ``name``."""
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n,):
        raise IiobsError(f"{name} must have shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise IiobsError(f"{name} has non-finite entries: {arr.tolist()}")
    return arr


def check_dt(dt: float) -> float:
    if not (isinstance(dt, (int, float)) and 0.0 < dt < math.inf):
        raise IiobsError(f"dt must be a positive finite number of seconds, got {dt!r}")
    return float(dt)


class TrueVelocity:
    """State feedback: the estimate is the true velocity (a simulation baseline)."""

    name = "state"

    def __init__(self, nv: int) -> None:
        self.nv = int(nv)
        self._xh = np.zeros(self.nv)

    def reset(self, y0, xh0=None) -> None:
        check_vector("y0", y0, self.nv)
        self._xh[:] = 0.0 if xh0 is None else check_vector("xh0", xh0, self.nv)

    def step(self, y, u, dt, x_true=None) -> np.ndarray:
        if x_true is None:
            raise IiobsError("state feedback needs the true velocity: pass x_true")
        self._xh[:] = x_true
        return self._xh

    def restore_state(self, xh: np.ndarray) -> None:
        """Take back the estimate the compiled loop (iiobs.lockstep) ended with."""
        self._xh[:] = xh

    @property
    def xh(self) -> np.ndarray:
        return self._xh


class FrictionCompensated:
    """A model-based estimator told of joint friction and a torque sensor offset: it is given
    u + tau_f(xh) - offset, with tau_f the friction torque at its own last estimate, so that
    its model's f = M^-1(u + tau_f - offset - C xh - g) includes them. Everything else (r,
    sigma_hat, kx, ...) is the wrapped estimator's."""

    def __init__(self, inner: VelocityEstimator, friction=None, offset=None) -> None:
        if friction is not None and friction.nv != inner.nv:
            raise IiobsError(f"friction model has {friction.nv} joints, the estimator {inner.nv}")
        self.inner, self.friction = inner, friction
        self.offset = None if offset is None else check_vector("torque offset", offset, inner.nv)
        self.name, self.nv = inner.name, inner.nv

    def reset(self, y0, xh0=None, **kwargs) -> None:
        self.inner.reset(y0, xh0, **kwargs)

    def step(self, y, u, dt, x_true=None) -> np.ndarray:
        u = np.asarray(u, float)
        if self.friction is not None:
            u = u + self.friction.torque(self.inner.xh)
        if self.offset is not None:
            u = u - self.offset
        return self.inner.step(y, u, dt, x_true)

    @property
    def xh(self) -> np.ndarray:
        return self.inner.xh

    def __getattr__(self, name: str):
        # only reached for what this wrapper does not define: the wrapped estimator's extras
        return getattr(self.inner, name)
