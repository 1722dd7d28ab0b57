"""Least squares over physically consistent bodies, solved as the convex problem it is.

minimise ||A g - b||^2 over g = [pi_1 .. pi_B, l] with each body's pseudo-inertia J(pi_i)
positive definite (a linear matrix inequality: Wensing, Kim and Slotine, "Linear matrix
inequalities for physically consistent inertial parameter identification", IEEE RA-L 2017)
and lower < l < upper. An interior-point method (Boyd and Vandenberghe, Convex Optimization,
11.3): Newton's method on t ||A g - b||^2 / 2 - sum log det J_i - sum log(bound gaps) for a
growing t, each iterate strictly consistent, the minimum found the global one to within
``gap`` of the objective.
"""

from __future__ import annotations

import math

import numpy as np

from .inertia import pseudo_inertia

#: d J / d pi: the pseudo-inertia of each unit parameter vector (J is linear in pi).
_BASIS = np.array([pseudo_inertia(e) for e in np.eye(10)])


class _Barrier:
    """-sum log det J_i(g) - sum log(bound gaps) over the constraints of g."""

    def __init__(self, bodies: int, lower: np.ndarray, upper: np.ndarray) -> None:
        self.k = 10 * bodies
        self.bodies = bodies
        self.lower, self.upper = lower, upper
        self.has_lower, self.has_upper = np.isfinite(lower), np.isfinite(upper)
        self.count = 4 * bodies + int(self.has_lower.sum() + self.has_upper.sum())

    def _J(self, g: np.ndarray) -> np.ndarray:
        return np.einsum("bk,kij->bij", g[: self.k].reshape(self.bodies, 10), _BASIS)

    def _gaps(self, g: np.ndarray):
        rest = g[self.k :]
        return (rest - self.lower)[self.has_lower], (self.upper - rest)[self.has_upper]

    def value(self, g: np.ndarray) -> float:
        """The barrier's value, +inf outside its domain."""
        low, high = self._gaps(g)
        if np.any(low <= 0) or np.any(high <= 0):
            return math.inf
        try:
            L = np.linalg.cholesky(self._J(g))
        except np.linalg.LinAlgError:
            return math.inf
        logdet = 2.0 * float(np.sum(np.log(np.diagonal(L, axis1=1, axis2=2))))
        return -logdet - float(np.sum(np.log(low)) + np.sum(np.log(high)))

    def derivatives(self, g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Gradient and Hessian at a point of the domain."""
        n, k = g.size, self.k
        grad, hess = np.zeros(n), np.zeros((n, n))
        P = np.linalg.solve(self._J(g)[:, None], _BASIS[None])  # J_b^-1 E_k
        grad[:k] = -np.einsum("bkii->bk", P).reshape(-1)
        blocks = np.einsum("bkij,blji->bkl", P, P)
        for i in range(self.bodies):
            hess[10 * i : 10 * i + 10, 10 * i : 10 * i + 10] = blocks[i]
        low, high = self._gaps(g)
        for mask, d, sign in ((self.has_lower, low, 1.0), (self.has_upper, high, -1.0)):
            idx = k + np.flatnonzero(mask)
            grad[idx] -= sign / d
            hess[idx, idx] += 1.0 / d**2
        return grad, hess

    def max_step(self, g: np.ndarray, step: np.ndarray) -> float:
        """The largest s with g + s step on the domain's boundary (inf: never)."""
        J, dJ = self._J(g), self._J(step)
        L = np.linalg.cholesky(J)
        Li = np.linalg.inv(L)
        # J + s dJ > 0 exactly when 1 + s lambda > 0 for the eigenvalues of L^-1 dJ L^-T
        lowest = np.linalg.eigvalsh(Li @ dJ @ np.swapaxes(Li, 1, 2))[:, 0]
        s = float(np.min(-1.0 / lowest[lowest < 0])) if np.any(lowest < 0) else math.inf
        low, high = self._gaps(g)
        d_low = step[self.k :][self.has_lower]
        d_high = -step[self.k :][self.has_upper]
        for gap, d in ((low, d_low), (high, d_high)):
            shrinking = d < 0
            if shrinking.any():
                s = min(s, float(np.min(-gap[shrinking] / d[shrinking])))
        return s


def consistent_least_squares(
    A: np.ndarray,
    b: np.ndarray,
    bodies: int,
    lower: np.ndarray,
    upper: np.ndarray,
    start: np.ndarray,
    gap: float = 1e-7,
) -> tuple[np.ndarray, int]:
    """(g, Newton steps): the minimiser of ||A g - b||^2 with the first 10 ``bodies`` entries
    of g consistent bodies (Pinocchio's dynamic parameters) and the rest within ``lower`` and
    ``upper`` (arrays over the rest; infinite: no bound), from ``start``, a strictly feasible
    point; to within ``gap`` times the objective (and an absolute 1e-12)."""
    H, q = A.T @ A, A.T @ b
    barrier = _Barrier(bodies, lower, upper)

    def objective(g):
        r = A @ g - b
        return 0.5 * float(r @ r)

    g = np.asarray(start, float).copy()
    if not math.isfinite(barrier.value(g)):
        raise ValueError("the start of the interior-point method is not strictly feasible")
    t = barrier.count / max(objective(g), 1e-12)
    steps = 0
    while True:
        for _ in range(200):  # Newton on t f + phi
            dphi, hphi = barrier.derivatives(g)
            grad = t * (H @ g - q) + dphi
            hess = t * H + hphi
            # Jacobi scaling (t H spans many decades once t is large) and a ridge at round-off
            # level: directions only the barrier curves (a payload against its own link) are
            # singular to working precision
            d = 1.0 / np.sqrt(np.maximum(np.diag(hess), 1e-300))
            scaled = hess * d[:, None] * d[None, :] + 1e-12 * np.eye(g.size)
            step = -d * np.linalg.solve(scaled, d * grad)
            decrement = float(-grad @ step)
            steps += 1
            value = t * objective(g) + barrier.value(g)
            # centred, or as far as double precision can tell values of this size apart
            if decrement / 2 <= max(1e-10, 1e-11 * abs(value)):
                break
            s = min(1.0, 0.99 * barrier.max_step(g, step))
            while s > 1e-12:  # backtracking (the step already stays inside the domain)
                trial = g + s * step
                if t * objective(trial) + barrier.value(trial) <= value - 0.25 * s * decrement:
                    break
                s *= 0.5
            if s <= 1e-12:
                break
            g = trial
        if barrier.count / t <= max(gap * objective(g), 1e-12):
            return g, steps
        t *= 20.0
