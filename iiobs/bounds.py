"""The model constants the observer needs (paper P1, P3), computed from the robot itself.

``lam1 I <= M(q) <= lam2 I`` and ``||C(q, x) y|| <= c ||x|| ||y||`` over the joint range.
Found by dense quasi-random sampling plus bounded local refinement (scipy), then a margin.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from scipy.optimize import minimize
from scipy.stats import qmc

from .errors import IiobsError
from .robot import Robot


@dataclass(frozen=True)
class BoundsSearch:
    """How :func:`estimate_bounds` found the bounds: raw extremes, where, and the work it took."""

    lam1_raw: float
    lam2_raw: float
    c_raw: float
    q_lam1: np.ndarray
    q_lam2: np.ndarray
    q_c: np.ndarray
    #: Largest, over the samples, of a certified upper bound of the Coriolis tensor norm at
    #: that sample (spectral norm of its best unfolding): how tight the local search is.
    c_unfolding_max: float
    margin: float
    samples: int
    refinements: int
    evaluations: int
    seconds: float


@dataclass(frozen=True)
class Bounds:
    """lam1, lam2 (kg m^2) bound M(q) (paper P1); c (kg m^2) bounds the Coriolis term (P3)."""

    lam1: float
    lam2: float
    c: float
    search: BoundsSearch | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        for name in ("lam1", "lam2", "c"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise IiobsError(f"bound {name} must be a positive finite number, got {value!r}")
        if self.lam1 > self.lam2:
            raise IiobsError(f"bound lam1 = {self.lam1} exceeds lam2 = {self.lam2}")

    def as_dict(self) -> dict:
        out = {"lam1": self.lam1, "lam2": self.lam2, "c": self.c}
        if self.search is not None:
            s = self.search
            out.update(
                lam1_raw=s.lam1_raw, lam2_raw=s.lam2_raw, c_raw=s.c_raw, margin=s.margin,
                q_lam1=s.q_lam1.tolist(), q_lam2=s.q_lam2.tolist(), q_c=s.q_c.tolist(),
                c_unfolding_max=s.c_unfolding_max, samples=s.samples,
                refinements=s.refinements, evaluations=s.evaluations, seconds=s.seconds,
            )
        return out


def sampling_box(robot: Robot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-coordinate [lo, hi] to search, and which coordinates actually matter.

    Unlimited joints use [-pi, pi], and so does a revolute range wider than 2 pi (M and C are
    2 pi-periodic in a revolute angle). A joint whose parent is the fixed world moves the whole
    arm rigidly, which changes neither M nor C: it is held at mid-range, out of the search.
    """
    lo = robot.lower_limits.copy()
    hi = robot.upper_limits.copy()
    model = robot.model
    free = np.ones(robot.nv, bool)
    for j in range(1, model.njoints):
        v = model.joints[j].idx_v
        too_wide = not robot.prismatic[v] and hi[v] - lo[v] >= 2 * np.pi
        if not (np.isfinite(lo[v]) and np.isfinite(hi[v])) or too_wide:
            lo[v], hi[v] = -np.pi, np.pi
        if model.parents[j] == 0:
            free[v] = False
    return lo, hi, free


class _Evaluator:
    """M eigenvalues and the Coriolis tensor norm at configurations, counting the work."""

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self.n = robot.nv
        self.eye = np.eye(self.n)
        self.count = 0
        self.x_warm: np.ndarray | None = None

    def mass_eigs(self, q: np.ndarray) -> np.ndarray:
        self.count += 1
        return np.linalg.eigvalsh(self.robot.mass_matrix(q))

    def tensor(self, q: np.ndarray) -> np.ndarray:
        """T[i, j, k] = C(q, e_k)[i, j]: C(q, x) is linear in x, so n calls give all of it."""
        r = self.robot
        cfg = r.configuration(q)
        return np.stack(
            [pin.computeCoriolisMatrix(r.model, r.data, cfg, self.eye[k]) for k in range(self.n)],
            axis=-1,
        )

    def coriolis_norm(self, q: np.ndarray) -> float:
        """Warm-started from the last maximizer, since refinement moves q in small steps."""
        self.count += 1
        value, x, _ = tensor_norm(
            self.tensor(q)[None], x0=self.x_warm, random_starts=0, svd_starts=1
        )
        self.x_warm = x
        return float(value[0])


def _unit(v: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(norm > 0, norm, 1.0)


def tensor_norm(
    T: np.ndarray,
    x0: np.ndarray | None = None,
    random_starts: int = 4,
    svd_starts: int = 3,
    tol: float = 1e-12,
    max_iter: int = 300,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Spectral norm max ||sum_k x_k T[..., k] y|| over unit x, y, for a batch T (S, n, n, n).

    The higher-order power method (alternating x, y, z updates, each a contraction) finds local
    maxima; it runs from several starts (``x0`` if given, else the e_k with the largest slice;
    the top ``svd_starts`` singular vectors of the x-unfolding; ``random_starts`` seeded random
    directions) and keeps the best, a lower bound that is the exact norm at a local maximum.
    The smallest spectral norm of the unfoldings is a certified upper bound.
    Returns (lower, maximizing x, upper).
    """
    S, n = T.shape[0], T.shape[1]
    unfold_x = np.moveaxis(T, 3, 1).reshape(S, n, n * n)  # rows indexed by x_k
    unfold_z = T.reshape(S, n, n * n)  # rows indexed by the output z_i
    u_x, s_x, _ = np.linalg.svd(unfold_x, full_matrices=False)
    upper = np.minimum(s_x[:, 0], np.linalg.norm(unfold_z, ord=2, axis=(1, 2)))
    if x0 is None:
        col_norms = np.linalg.norm(unfold_x, axis=2)
        x0 = np.eye(n)[np.argmax(col_norms, axis=1)]
    rng = np.random.default_rng(seed)
    starts = [np.asarray(x0, float).reshape(S, n)]
    starts += [u_x[:, :, i] for i in range(min(svd_starts, n))]
    starts += [_unit(rng.standard_normal((S, n))) for _ in range(random_starts)]
    best = np.full(S, -1.0)
    best_x = np.zeros((S, n))
    for x in starts:
        A = np.einsum("sijk,sk->sij", T, x)
        y = np.linalg.svd(A)[2][:, 0, :]
        value = np.zeros(S)
        for _ in range(max_iter):
            z = _unit(np.einsum("sijk,sj,sk->si", T, y, x))
            y = _unit(np.einsum("sijk,si,sk->sj", T, z, x))
            g = np.einsum("sijk,si,sj->sk", T, z, y)
            new = np.linalg.norm(g, axis=1)
            x = _unit(g)
            done = np.all(new - value <= tol * np.maximum(new, 1.0))
            value = new
            if done:
                break
        better = value > best
        best = np.where(better, value, best)
        best_x = np.where(better[:, None], x, best_x)
    return best, best_x, upper


def estimate_bounds(
    robot: Robot,
    margin: float = 0.05,
    samples: int | None = None,
    refine: int = 3,
    seed: int = 0,
) -> Bounds:
    """lam1, lam2, c over the joint range, made conservative by ``margin`` (a fraction).

    ``samples`` quasi-random (Sobol) configurations (default grows with the number of free
    joints), then bounded L-BFGS-B refinement from the ``refine`` best samples of each bound.
    Returned values: lam1 (1 - margin), lam2 (1 + margin), c (1 + margin); raw extremes and the
    configurations where they were found are in ``.search``.
    """
    if not (isinstance(margin, (int, float)) and 0 <= margin < 1):
        raise IiobsError(f"margin must be a fraction in [0, 1), got {margin!r}")
    start = time.perf_counter()
    lo, hi, free = sampling_box(robot)
    dim = int(free.sum())
    mid = 0.5 * (lo + hi)
    if samples is None:
        samples = 2 ** int(np.clip(math.ceil(math.log2(512 * max(dim, 1))), 8, 13))
    if samples < 1:
        raise IiobsError(f"samples must be positive, got {samples}")
    ev = _Evaluator(robot)

    def full(z: np.ndarray) -> np.ndarray:
        q = mid.copy()
        q[free] = z
        return q

    if dim == 0:
        Z = np.zeros((1, 0))
    else:
        unit = qmc.Sobol(d=dim, scramble=True, seed=seed).random(samples)
        Z = qmc.scale(unit, lo[free], hi[free])
    Q = np.array([full(z) for z in Z])
    eigs = np.array([ev.mass_eigs(q) for q in Q])
    # Coriolis tensors (n^3 numbers each) in chunks, so memory stays bounded for long chains.
    # Cheap lower bounds everywhere; the full multi-start search only where the certified
    # upper bound says the maximum could be.
    chunk = max(1, 2**21 // robot.nv**3)
    cvals, cupper = np.zeros(len(Q)), np.zeros(len(Q))
    cx = np.zeros((len(Q), robot.nv))
    best_tensors: list[tuple[float, int, np.ndarray]] = []
    for first in range(0, len(Q), chunk):
        T = np.array([ev.tensor(q) for q in Q[first : first + chunk]])
        sl = slice(first, first + len(T))
        cvals[sl], cx[sl], cupper[sl] = tensor_norm(T, random_starts=0, svd_starts=0,
                                                    max_iter=20)
        for j in np.argsort(-cupper[sl])[:64]:
            best_tensors.append((cupper[first + j], first + j, T[j]))
        best_tensors = sorted(best_tensors, key=lambda e: -e[0])[:64]
    candidates = [e for e in best_tensors if e[0] >= cvals.max()]
    if candidates:
        idx = np.array([e[1] for e in candidates])
        cvals[idx], cx[idx], _ = tensor_norm(np.array([e[2] for e in candidates]))
    ev.count += len(Q)
    bounds_free = list(zip(lo[free], hi[free]))

    def refine_extreme(values: np.ndarray, objective) -> tuple[float, np.ndarray, int]:
        """Minimize ``objective`` (over free coordinates) from the best sampled points."""
        best_i = int(np.argmin(values))
        best_val, best_z = float(values[best_i]), Z[best_i]
        if dim == 0:
            return best_val, best_z, 0
        runs = 0
        for i in np.argsort(values)[:refine]:
            ev.x_warm = cx[i : i + 1]
            res = minimize(objective, Z[i], method="L-BFGS-B", bounds=bounds_free,
                           options={"maxiter": 60})
            runs += 1
            if res.fun < best_val:
                best_val, best_z = float(res.fun), np.clip(res.x, lo[free], hi[free])
        return best_val, best_z, runs

    lam1, z1, r1 = refine_extreme(eigs[:, 0], lambda z: ev.mass_eigs(full(z))[0])
    neg_lam2, z2, r2 = refine_extreme(-eigs[:, -1], lambda z: -ev.mass_eigs(full(z))[-1])
    neg_c, zc, r3 = refine_extreme(-cvals, lambda z: -ev.coriolis_norm(full(z)))
    lam2, c = -neg_lam2, -neg_c
    if not lam1 > 0:
        raise IiobsError(
            f"{robot.name}: M(q) is singular or indefinite at q = {np.round(full(z1), 4).tolist()} "
            f"(smallest eigenvalue {lam1:.3g}); check the URDF's link inertias"
        )
    search = BoundsSearch(
        lam1_raw=lam1, lam2_raw=lam2, c_raw=c,
        q_lam1=full(z1), q_lam2=full(z2), q_c=full(zc),
        c_unfolding_max=float(cupper.max()), margin=float(margin), samples=len(Q),
        refinements=r1 + r2 + r3, evaluations=ev.count, seconds=time.perf_counter() - start,
    )
    return Bounds(
        # A one-joint arm has C = 0; any positive c bounds it, and Bounds wants c > 0.
        lam1=lam1 * (1 - margin), lam2=lam2 * (1 + margin), c=max(c, 1e-12) * (1 + margin),
        search=search,
    )
