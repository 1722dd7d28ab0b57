"""Levant's robust exact differentiator (first order), implicitly discretised.

Continuous time (Levant 1998), with e = z0 - y and the Lipschitz constant L >= |y''|:

    z0' = -lam1 L^(1/2) |e|^(1/2) sign(e) + z1,     z1' = -lam0 L sign(e),     qdot_hat = z1

Explicit Euler chatters at 1 kHz (z1 jumps by +-lam0 L dt every sample). The implicit (backward)
Euler discretisation of Brogliato, Polyakov and Efimov (IEEE TAC 2020, "The implicit
discretization of the super-twisting sliding-mode control algorithm"; compared with others by
Mojallizadeh et al., 2021) evaluates the set-valued sign at the new error, which has a closed
form: with w = z0 + h z1 - y+, a = h lam1 L^(1/2), c = h^2 lam0 L,

    |w| <= c:  e+ = 0, s = w / c                     (on the sliding set: no chattering)
    else:      s = sign(w), sqrt|e+| = (-a + sqrt(a^2 + 4 (|w| - c))) / 2

and z1+ = z1 - h lam0 L s, z0+ = y+ + e+. Without noise it is exact on a ramp after finitely many
samples (z1 then equals the slope exactly). Written by hand: no maintained library has it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..errors import IiobsError
from .base import check_dt, check_vector


@njit(cache=True)
def _implicit_step(z0, z1, y, h, lipschitz, lam0, lam1):
    for j in range(z0.shape[0]):
        w = z0[j] + h * z1[j] - y[j]
        a = h * lam1 * math.sqrt(lipschitz)
        c = h * h * lam0 * lipschitz
        if abs(w) <= c:
            e = 0.0
            s = w / c
        else:
            s = 1.0 if w > 0 else -1.0
            x = 0.5 * (-a + math.sqrt(a * a + 4.0 * (abs(w) - c)))
            e = s * x * x
        z1[j] -= h * lam0 * lipschitz * s
        z0[j] = y[j] + e


class LevantDifferentiator:
    """First-order robust exact differentiator per joint, implicit discretisation (see the
    module docstring). ``lipschitz``: L (rad/s^2), a bound on |qddot|: its one knob. ``lam0``,
    ``lam1``: Levant's 1.1 and 1.5."""

    name = "levant"

    def __init__(self, nv: int, lipschitz: float = 10.0, lam0: float = 1.1,
                 lam1: float = 1.5) -> None:
        for label, value in (("lipschitz", lipschitz), ("lam0", lam0), ("lam1", lam1)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise IiobsError(f"levant differentiator: {label} must be a number > 0, got "
                                 f"{value!r}")
        self.nv = int(nv)
        self.lipschitz, self.lam0, self.lam1 = float(lipschitz), float(lam0), float(lam1)
        self._z0 = np.zeros(self.nv)
        self._z1 = np.zeros(self.nv)

    def reset(self, y0, xh0=None) -> None:
        self._z0[:] = check_vector("y0", y0, self.nv)
        self._z1[:] = 0.0 if xh0 is None else check_vector("xh0", xh0, self.nv)

    def step(self, y, u, dt, x_true=None) -> np.ndarray:
        y = np.ascontiguousarray(check_vector("y", y, self.nv))
        _implicit_step(self._z0, self._z1, y, check_dt(dt), self.lipschitz, self.lam0,
                       self.lam1)
        return self._z1

    @property
    def xh(self) -> np.ndarray:
        return self._z1
