"""The human operator on the master and the environment (a wall) on the slave.

Both are Cartesian forces (N) at a frame, mapped to joint torques through J^T (paper Eq. 1:
tau_h = J_m^T F_h, tau_e = J_s^T F_e). The engine reads the human's force as a table over the
integrator's stage times (:meth:`HumanForce.forces`), so a subclass with its own ``force(t)``
runs as written; the wall's spring-damper law is the engine's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError


def _direction(name: str, value) -> np.ndarray:
    v = np.asarray(value, float)
    if v.shape != (3,) or not np.all(np.isfinite(v)) or np.linalg.norm(v) == 0:
        raise ConfigError(f"{name} must be a non-zero 3-vector, got {value!r}")
    return v / np.linalg.norm(v)


def _nonneg(name: str, value: float) -> float:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
        raise ConfigError(f"{name} must be a finite number >= 0, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class HumanForce:
    """F_h(t) = (offset + amplitude sin(2 pi frequency t)) * axis, in the world frame (N).

    The paper's operator: 4 sin(pi t / 20) + 1 N along y (frequency 1/40 Hz).
    ``frame`` is where it acts on the master (None: the robot's default frame). A subclass
    may override :meth:`force` (a function of time only); :meth:`forces` then calls it.
    """

    axis: tuple = (0.0, 1.0, 0.0)
    amplitude: float = 4.0
    offset: float = 1.0
    frequency_hz: float = 1.0 / 40.0
    frame: str | None = None
    _axis: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        axis = _direction("human axis", self.axis)
        object.__setattr__(self, "axis", tuple(axis.tolist()))
        object.__setattr__(self, "_axis", axis)
        for name in ("amplitude", "offset", "frequency_hz"):
            if not math.isfinite(getattr(self, name)):
                raise ConfigError(f"human {name} must be finite, got {getattr(self, name)!r}")

    def magnitude(self, t):
        """offset + amplitude sin(2 pi f t) (N), for a time or an array of times (s)."""
        return self.offset + self.amplitude * np.sin(
            2 * math.pi * self.frequency_hz * np.asarray(t)
        )

    def force(self, t: float) -> np.ndarray:
        """F_h(t) (N, world)."""
        return float(self.magnitude(t)) * self._axis

    def forces(self, times: np.ndarray) -> np.ndarray:
        """F_h at each of ``times`` (any shape, s): an array of shape times.shape + (3,)."""
        times = np.asarray(times, float)
        if type(self).force is not HumanForce.force:
            flat = np.array([self.force(float(t)) for t in times.ravel()], float)
            return flat.reshape(times.shape + (3,))
        return self.magnitude(times)[..., None] * self._axis


@dataclass(frozen=True)
class Wall:
    """A plane through ``point`` with unit ``normal`` pointing into the wall; spring-damper
    (stiffness N/m, damping N s/m) on the penetration depth, acting only in contact and only
    pushing out: it never pulls the frame into the wall."""

    point: tuple = (0.0, 2.0, 0.0)
    normal: tuple = (0.0, 1.0, 0.0)
    stiffness: float = 1000.0
    damping: float = 100.0
    frame: str | None = None
    _point: np.ndarray = field(init=False, repr=False, compare=False)
    _normal: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        p = np.asarray(self.point, float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ConfigError(f"wall point must be a finite 3-vector, got {self.point!r}")
        normal = _direction("wall normal", self.normal)
        object.__setattr__(self, "point", tuple(p.tolist()))
        object.__setattr__(self, "normal", tuple(normal.tolist()))
        object.__setattr__(self, "_point", p)
        object.__setattr__(self, "_normal", normal)
        _nonneg("wall stiffness", self.stiffness)
        _nonneg("wall damping", self.damping)
        if type(self).force is not Wall.force:
            raise ConfigError(
                f"{type(self).__name__}: the wall's force law is the engine's "
                "(a spring-damper: stiffness, damping); a subclass cannot "
                "replace force()"
            )

    def penetration(self, position: np.ndarray) -> float:
        """Depth (m) of ``position`` inside the wall; <= 0 outside."""
        return float((np.asarray(position, float) - self._point) @ self._normal)

    def force(self, position: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """The wall's force on the frame (N, world) at ``position`` moving at ``velocity``
        (world): zero outside, never pulling inward."""
        from ..native import library

        pos, vel = (np.ascontiguousarray(x, dtype=float) for x in (position, velocity))
        out = np.zeros(3)
        library().wall_force(
            self._point.ctypes.data,
            self._normal.ctypes.data,
            float(self.stiffness),
            float(self.damping),
            pos.ctypes.data,
            vel.ctypes.data,
            out.ctypes.data,
        )
        return out
