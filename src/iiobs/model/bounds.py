"""The model constants the observer needs (paper P1, P3), computed from the robot itself.

``lam1 I <= M(q) <= lam2 I`` and ``||C(q, x) y|| <= c ||x|| ||y||`` over the joint range.
Found by dense quasi-random sampling plus bounded local refinement (scipy), then a margin.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin
from threadpoolctl import threadpool_limits

from ..errors import ConfigError, ModelError
from ..progress import Progress
from .coriolis import power_method, tensor_norm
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
    #: configurations where M and the Coriolis tensor were sampled
    samples: int
    coriolis_samples: int
    refinements: int
    evaluations: int
    seconds: float
    #: the time budget (s) asked for, and whether the search finished within it
    budget: float | None = None
    complete: bool = True
    #: read from the bounds cache rather than computed now
    cached: bool = False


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
                raise ConfigError(f"bound {name} must be a positive finite number, got {value!r}")
        if self.lam1 > self.lam2:
            raise ConfigError(f"bound lam1 = {self.lam1} exceeds lam2 = {self.lam2}")

    def as_dict(self) -> dict:
        out: dict[str, Any] = {"lam1": self.lam1, "lam2": self.lam2, "c": self.c}
        if self.search is not None:
            s = self.search
            out.update(
                lam1_raw=s.lam1_raw,
                lam2_raw=s.lam2_raw,
                c_raw=s.c_raw,
                margin=s.margin,
                q_lam1=s.q_lam1.tolist(),
                q_lam2=s.q_lam2.tolist(),
                q_c=s.q_c.tolist(),
                c_unfolding_max=s.c_unfolding_max,
                samples=s.samples,
                coriolis_samples=s.coriolis_samples,
                refinements=s.refinements,
                evaluations=s.evaluations,
                seconds=s.seconds,
                budget=s.budget,
                complete=s.complete,
                cached=s.cached,
            )
        return out

    @classmethod
    def from_dict(cls, data: dict) -> Bounds:
        """The inverse of :meth:`as_dict`."""
        search = None
        if "samples" in data:
            fields = {k: data[k] for k in BoundsSearch.__dataclass_fields__ if k in data}
            for key in ("q_lam1", "q_lam2", "q_c"):
                fields[key] = np.asarray(fields[key], float)
            search = BoundsSearch(**fields)
        return cls(float(data["lam1"]), float(data["lam2"]), float(data["c"]), search)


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


class _OutOfTime(Exception):
    """The time budget ran out inside a local refinement."""


class _Evaluator:
    """M's eigenvalues and the Coriolis tensor norm at configurations, with their gradients,
    counting the work and keeping to a deadline."""

    def __init__(self, robot: Robot, deadline: float) -> None:
        self.robot = robot
        self.n = robot.nv
        self.eye = np.eye(self.n)
        self.count = 0
        self.deadline = deadline
        self.x_warm: np.ndarray | None = None
        self.best: tuple[float, np.ndarray] | None = None
        # dM/dq from RNEA's derivatives at zero velocity needs a model without gravity
        self.model0 = pin.Model(robot.model)
        self.model0.gravity.linear = np.zeros(3)
        self.data0 = self.model0.createData()
        self.symmetric = True

    def tick(self, value: float, z: np.ndarray) -> None:
        """Count an evaluation, keep the best, and stop at the deadline."""
        self.count += 1
        if self.best is None or value < self.best[0]:
            self.best = (value, z.copy())
        if time.perf_counter() > self.deadline:
            raise _OutOfTime

    def mass_eig(self, q: np.ndarray, which: int) -> tuple[float, np.ndarray]:
        """Eigenvalue ``which`` (0: smallest, -1: largest) of M(q) and its gradient in q:
        u^T (dM/dq_k) u, from RNEA's derivatives at (q, v = 0, a = u) without gravity."""
        w, U = np.linalg.eigh(self.robot.mass_matrix(q))
        u = U[:, which]
        cfg = self.robot.configuration(q)
        dtau_dq = pin.computeRNEADerivatives(self.model0, self.data0, cfg, np.zeros(self.n), u)[0]
        return float(w[which]), u @ dtau_dq

    def tensor(self, q: np.ndarray) -> np.ndarray:
        """T[i, j, k] = C(q, e_k)[i, j]: C(q, x) is linear in x, so n calls give all of it."""
        r = self.robot
        cfg = r.configuration(q)
        return np.stack(
            [pin.computeCoriolisMatrix(r.model, r.data, cfg, self.eye[k]) for k in range(self.n)],
            axis=-1,
        )

    def coriolis_norm(self, q: np.ndarray) -> tuple[float, np.ndarray | None]:
        """max ||C(q, x) y|| over unit x, y, warm-started from the last maximizer (refinement
        moves q in small steps), and its gradient in q when C(q, x) y is symmetric in x, y.

        At the maximizer (x, y, z = unit C(q, x) y) the gradient is that of z^T C(q, x) y with
        x, y, z held (envelope theorem); by symmetry C(q, x) y = (Q(x + y) - Q(x - y)) / 4 with
        Q(v) = C(q, v) v = rnea(q, v, 0) - g(q), so two RNEA derivative calls give it.
        """
        T = self.tensor(q)
        value, x, _, y, z = power_method(
            T[None],
            x0=self.x_warm,
            random_starts=0,
            svd_starts=int(self.x_warm is None),
            tol=1e-10,
            max_iter=100,
            upper=False,
        )
        self.x_warm = x
        if not self.symmetric:
            return float(value[0]), None
        x, y, z = x[0], y[0], z[0]
        cfg = self.robot.configuration(q)
        a0 = np.zeros(self.n)
        d_plus = pin.computeRNEADerivatives(self.model0, self.data0, cfg, x + y, a0)[0].copy()
        d_minus = pin.computeRNEADerivatives(self.model0, self.data0, cfg, x - y, a0)[0]
        return float(value[0]), 0.25 * z @ (d_plus - d_minus)


def default_samples(dim: int) -> int:
    """Quasi-random samples of M for ``dim`` free joints: 512 per joint, 256 to 8192, and
    beyond 16 joints fewer again (2048 at 50), where no sampling covers the box and the local
    refinement does the work."""
    count = 2 ** int(np.clip(math.ceil(math.log2(512 * max(dim, 1))), 8, 13))
    return count if dim <= 16 else 2 ** round(math.log2(count * 16 / dim))


def default_coriolis_samples(dim: int, n: int) -> int:
    """Samples of the Coriolis tensor (n^3 numbers, n Pinocchio calls each): as many as for M
    up to 8 joints, then fewer in proportion to n^2, at least 256; the gradient-based local
    refinement does the rest."""
    return int(min(default_samples(dim), max(256, 2 ** round(math.log2(8192 * 64 / n**2)))))


# On matrices of n <= 50, BLAS threads cost more than they give (docs/performance.md).
@threadpool_limits.wrap(limits=1, user_api="blas")
def estimate_bounds(
    robot: Robot,
    margin: float = 0.05,
    samples: int | None = None,
    refine: int = 3,
    seed: int = 0,
    budget: float | None = None,
    progress: bool = False,
) -> Bounds:
    """lam1, lam2, c over the joint range, made conservative by ``margin`` (a fraction).

    ``samples`` quasi-random (Sobol) configurations for M (default :func:`default_samples`) and
    as many, or :func:`default_coriolis_samples` by default, for the Coriolis tensor, then
    bounded L-BFGS-B refinement (analytic gradients) from the ``refine`` best samples of each
    bound. ``budget`` (s) caps the time: sampling stops at 60 % of it and refinement at 100 %,
    and ``.search`` says how many samples were reached and whether the search was complete.
    Returned values: lam1 (1 - margin), lam2 (1 + margin), c (1 + margin); raw extremes and the
    configurations where they were found are in ``.search``. ``progress`` shows a line on a
    terminal's stderr.
    """
    if not (isinstance(margin, (int, float)) and 0 <= margin < 1):
        raise ConfigError(f"margin must be a fraction in [0, 1), got {margin!r}")
    if samples is not None and not (isinstance(samples, int) and samples >= 1):
        raise ConfigError(f"samples must be a positive integer, got {samples!r}")
    if budget is not None and not (isinstance(budget, (int, float)) and budget > 0):
        raise ConfigError(
            f"the bounds' time budget must be a positive number of seconds, got {budget!r}"
        )
    # a singular M at the reference is said, with its way forward, before any search
    robot.require_dynamics()
    start = time.perf_counter()
    deadline = math.inf if budget is None else start + budget
    sampling_deadline = math.inf if budget is None else start + 0.6 * budget
    show = Progress(f"bounds of {robot.name} (nv = {robot.nv})", 1, enabled=progress)
    lo, hi, free = sampling_box(robot)
    dim = int(free.sum())
    mid = 0.5 * (lo + hi)
    n_mass = default_samples(dim) if samples is None else samples
    n_cor = default_coriolis_samples(dim, robot.nv) if samples is None else samples
    ev = _Evaluator(robot, deadline)

    def full(z: np.ndarray) -> np.ndarray:
        q = mid.copy()
        q[free] = z
        return q

    if dim == 0:
        Z = np.zeros((1, 0))
        n_mass = n_cor = 1
    else:
        # a Sobol sequence's prefixes are balanced point sets too: the Coriolis search and a
        # budget-cut search use the first points
        from scipy.stats import qmc

        unit = qmc.Sobol(d=dim, scramble=True, seed=seed).random(max(n_mass, n_cor))
        Z = qmc.scale(unit, lo[free], hi[free])
    complete = True
    eig_rows = []
    for first in range(0, n_mass, 256):
        if first and time.perf_counter() > sampling_deadline:
            complete = False
            break
        eig_rows += [np.linalg.eigvalsh(robot.mass_matrix(full(z))) for z in Z[first : first + 256]]
        show.note(f"M(q) at {len(eig_rows)}/{n_mass} samples")
    eigs = np.array(eig_rows)
    ev.count += len(eigs)
    # Coriolis tensors (n^3 numbers each) in chunks, so memory stays bounded for long chains.
    # Cheap lower bounds everywhere; the full multi-start search only where the certified
    # upper bound says the maximum could be.
    chunk = max(1, min(256, 2**21 // robot.nv**3))
    n_c = 0
    cvals, cupper = np.zeros(n_cor), np.zeros(n_cor)
    cx = np.zeros((n_cor, robot.nv))
    best_tensors: list[tuple[float, int, np.ndarray]] = []
    for first in range(0, n_cor, chunk):
        if first and time.perf_counter() > sampling_deadline:
            complete = False
            break
        T = np.array([ev.tensor(full(z)) for z in Z[first : min(first + chunk, n_cor)]])
        if first == 0:
            # Pinocchio's C is the Christoffel form, symmetric in (x, y); checked, not assumed,
            # because the analytic gradient of c relies on it
            scale = max(float(np.abs(T).max()), 1e-12)
            ev.symmetric = bool(np.abs(T - np.swapaxes(T, 2, 3)).max() <= 1e-9 * scale)
        sl = slice(first, first + len(T))
        cvals[sl], cx[sl], cupper[sl] = tensor_norm(T, random_starts=0, svd_starts=0, max_iter=20)
        n_c = first + len(T)
        for j in np.argsort(-cupper[sl])[:64]:
            best_tensors.append((cupper[first + j], first + j, T[j]))
        best_tensors = sorted(best_tensors, key=lambda e: -e[0])[:64]
        show.note(f"Coriolis tensor at {n_c}/{n_cor} samples")
    cvals, cupper, cx = cvals[:n_c], cupper[:n_c], cx[:n_c]
    candidates = [e for e in best_tensors if e[0] >= cvals.max()]
    if candidates:
        idx = np.array([e[1] for e in candidates])
        cvals[idx], cx[idx], _ = tensor_norm(np.array([e[2] for e in candidates]))
    ev.count += n_c
    bounds_free = list(zip(lo[free], hi[free]))
    refinements = 0
    from scipy.optimize import minimize

    def refine_extreme(values: np.ndarray, objective, what: str) -> tuple[float, np.ndarray]:
        """Minimize ``objective`` (value, gradient in q; over free coordinates) from the best
        sampled points, until the deadline."""
        nonlocal refinements, complete
        best_i = int(np.argmin(values))
        best_val, best_z = float(values[best_i]), Z[best_i]
        if dim == 0:
            return best_val, best_z

        def fun(z):
            value, grad = objective(full(z))
            ev.tick(value, z)
            return (value, grad[free]) if grad is not None else value

        for run, i in enumerate(np.argsort(values)[:refine]):
            if time.perf_counter() > deadline:
                complete = False
                break
            ev.x_warm = cx[i : i + 1] if what == "c" else None
            ev.best = None
            show.note(f"refining {what} from sample {run + 1}/{refine}")
            try:
                res = minimize(
                    fun,
                    Z[i],
                    method="L-BFGS-B",
                    bounds=bounds_free,
                    jac=what != "c" or ev.symmetric,
                    options={"maxiter": 60},
                )
                found: tuple[float, np.ndarray] | None = (float(res.fun), res.x)
            except _OutOfTime:
                complete = False
                found = ev.best
            refinements += 1
            if found is not None and found[0] < best_val:
                best_val, best_z = found[0], np.clip(found[1], lo[free], hi[free])
        return best_val, best_z

    def min_eig(q):
        return ev.mass_eig(q, 0)

    def neg_max_eig(q):
        value, grad = ev.mass_eig(q, -1)
        return -value, -grad

    def neg_c(q):
        value, grad = ev.coriolis_norm(q)
        return -value, None if grad is None else -grad

    lam1, z1 = refine_extreme(eigs[:, 0], min_eig, "lam1")
    neg_lam2, z2 = refine_extreme(-eigs[:, -1], neg_max_eig, "lam2")
    neg_cv, zc = refine_extreme(-cvals, neg_c, "c")
    lam2, c = -neg_lam2, -neg_cv
    seconds = time.perf_counter() - start
    show.done()
    if not lam1 > 1e-10 * max(lam2, 1e-300):
        w, U = np.linalg.eigh(robot.mass_matrix(full(z1)))
        raise ModelError(robot.singular_mass_message(full(z1), w[0], U[:, 0]))
    search = BoundsSearch(
        lam1_raw=lam1,
        lam2_raw=lam2,
        c_raw=c,
        q_lam1=full(z1),
        q_lam2=full(z2),
        q_c=full(zc),
        c_unfolding_max=float(cupper.max()),
        margin=float(margin),
        samples=len(eigs),
        coriolis_samples=n_c,
        refinements=refinements,
        evaluations=ev.count,
        seconds=seconds,
        budget=budget,
        complete=complete,
    )
    return Bounds(
        # A one-joint arm has C = 0; any positive c bounds it, and Bounds wants c > 0.
        lam1=lam1 * (1 - margin),
        lam2=lam2 * (1 + margin),
        c=max(c, 1e-12) * (1 + margin),
        search=search,
    )
