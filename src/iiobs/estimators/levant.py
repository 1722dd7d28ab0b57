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
samples (z1 then equals the slope exactly). Written by hand (``Levant`` in
iiobs/native/estimators.cpp): no maintained library has it.
"""

from __future__ import annotations

from .base import NativeEstimator, positive


class LevantDifferentiator(NativeEstimator):
    """First-order robust exact differentiator per joint, implicit discretisation (see the
    module docstring). ``lipschitz``: L (rad/s^2), a bound on |qddot|: its one knob. ``lam0``,
    ``lam1``: Levant's 1.1 and 1.5."""

    name = kind = "levant"

    def __init__(
        self, nv: int, lipschitz: float = 10.0, lam0: float = 1.1, lam1: float = 1.5
    ) -> None:
        who = "levant differentiator"
        self.lipschitz = positive(who, "lipschitz", lipschitz)
        self.lam0, self.lam1 = positive(who, "lam0", lam0), positive(who, "lam1", lam1)
        super().__init__(nv)
        self.native.set(lipschitz=self.lipschitz, lam0=self.lam0, lam1=self.lam1)
