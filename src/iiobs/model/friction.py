"""Joint friction: viscous, Coulomb and Stribeck stiction, smooth so that it can be integrated.

Per joint j, the friction torque (N m, or N for prismatic joints) on the joint is

    tau_f = -( b v + (Fc + Fs exp(-(v/vs)^2)) tanh(v/ve) )

with b viscous (N m s/rad), Fc Coulomb (N m), Fs the extra breakaway torque of stiction near
v = 0 (N m), vs the Stribeck velocity and ve the smoothing velocity of the sign (rad/s). Every
term has the sign of -v, so tau_f . v <= 0: friction only dissipates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..errors import ConfigError


def _per_joint(name: str, value, nv: int, who: str) -> np.ndarray:
    arr = np.asarray(value, float)
    if arr.ndim == 0:
        arr = np.full(nv, float(arr))
    if arr.shape != (nv,):
        raise ConfigError(
            f"{who}: friction {name} has {arr.size} entries, the robot has {nv} joints"
        )
    if not (np.all(np.isfinite(arr)) and np.all(arr >= 0)):
        raise ConfigError(f"{who}: friction {name} must be >= 0, got {arr.tolist()}")
    return arr


@dataclass(frozen=True)
class FrictionModel:
    """Per-joint friction parameters (arrays of size nv); see the module docstring."""

    viscous: np.ndarray
    coulomb: np.ndarray
    stiction: np.ndarray
    stribeck_velocity: float = 0.1
    smoothing_velocity: float = 0.05

    @classmethod
    def create(
        cls,
        nv: int,
        viscous=0.0,
        coulomb=0.0,
        stiction=0.0,
        stribeck_velocity: float = 0.1,
        smoothing_velocity: float = 0.05,
        who: str = "friction",
    ) -> FrictionModel:
        """Validated model; each coefficient a number (all joints) or nv numbers."""
        for name, v in (
            ("stribeck_velocity", stribeck_velocity),
            ("smoothing_velocity", smoothing_velocity),
        ):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"{who}: friction {name} must be a number > 0 (rad/s), got {v!r}")

        def coefficient(name: str, value) -> np.ndarray:
            return np.ascontiguousarray(_per_joint(name, value, nv, who))

        return cls(
            coefficient("viscous", viscous),
            coefficient("coulomb", coulomb),
            coefficient("stiction", stiction),
            float(stribeck_velocity),
            float(smoothing_velocity),
        )

    @property
    def nv(self) -> int:
        return int(self.viscous.shape[0])

    @property
    def is_zero(self) -> bool:
        return not (self.viscous.any() or self.coulomb.any() or self.stiction.any())

    @cached_property
    def native(self):
        """The engine's friction component with these coefficients (the plant's and the
        estimators' friction)."""
        from ..native import Native

        model = Native("friction", self.nv)
        model.set(
            viscous=self.viscous,
            coulomb=self.coulomb,
            stiction=self.stiction,
            stribeck_velocity=self.stribeck_velocity,
            smoothing_velocity=self.smoothing_velocity,
        )
        return model

    def torque(self, v: np.ndarray) -> np.ndarray:
        """tau_f(v) (N m), opposing the joint velocities ``v`` (rad/s)."""
        v = np.ascontiguousarray(v, dtype=float)
        out = np.empty(self.nv)
        model = self.native
        model.lib.friction_torque(model.ptr, v.ctypes.data, out.ctypes.data)
        return out

    def scaled(self, factor: np.ndarray) -> FrictionModel:
        """Each joint's coefficients times ``factor[j]`` (e.g. M_jj, to give friction as a rate)."""
        return FrictionModel.create(
            self.nv,
            self.viscous * factor,
            self.coulomb * factor,
            self.stiction * factor,
            self.stribeck_velocity,
            self.smoothing_velocity,
        )

    def as_dict(self) -> dict:
        return {
            "viscous": self.viscous.tolist(),
            "coulomb": self.coulomb.tolist(),
            "stiction": self.stiction.tolist(),
            "stribeck_velocity": self.stribeck_velocity,
            "smoothing_velocity": self.smoothing_velocity,
        }
