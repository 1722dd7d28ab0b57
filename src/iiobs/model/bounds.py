"""The model constants the observer needs (paper P1, P3), computed from the robot itself.

``lam1 I <= M(q) <= lam2 I`` and ``||C(q, x) y|| <= c ||x|| ||y||`` over the joint range.
Found by dense quasi-random sampling plus bounded local refinement (scipy), then a margin.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pinocchio as pin
from threadpoolctl import threadpool_limits

from ..progress import Progress
from ..errors import ConfigError, IiobsError, ModelError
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
        out = {"lam1": self.lam1, "lam2": self.lam2, "c": self.c}
        if self.search is not None:
            s = self.search
            out.update(
                lam1_raw=s.lam1_raw, lam2_raw=s.lam2_raw, c_raw=s.c_raw, margin=s.margin,
                q_lam1=s.q_lam1.tolist(), q_lam2=s.q_lam2.tolist(), q_c=s.q_c.tolist(),
                c_unfolding_max=s.c_unfolding_max, samples=s.samples,
                coriolis_samples=s.coriolis_samples, refinements=s.refinements,
                evaluations=s.evaluations, seconds=s.seconds, budget=s.budget,
                complete=s.complete, cached=s.cached,
            )
        return out

    @classmethod
    def from_dict(cls, data: dict) -> "Bounds":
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
        value, x, _, y, z = _power_method(T[None], x0=self.x_warm, random_starts=0,
                                          svd_starts=int(self.x_warm is None), tol=1e-10,
                                          max_iter=100, upper=False)
        self.x_warm = x
        if not self.symmetric:
            return float(value[0]), None
        x, y, z = x[0], y[0], z[0]
        cfg = self.robot.configuration(q)
        a0 = np.zeros(self.n)
        d_plus = pin.computeRNEADerivatives(self.model0, self.data0, cfg, x + y, a0)[0].copy()
        d_minus = pin.computeRNEADerivatives(self.model0, self.data0, cfg, x - y, a0)[0]
        return float(value[0]), 0.25 * z @ (d_plus - d_minus)


def _unit(v: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(norm > 0, norm, 1.0)


def _top_eig(gram: np.ndarray, count: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Largest eigenvalues (clipped at 0) and eigenvectors of a batch of symmetric Gram
    matrices: singular values squared and vectors, without a full SVD."""
    w, V = np.linalg.eigh(gram)
    return np.maximum(w[:, ::-1][:, :count], 0.0), V[:, :, ::-1][:, :, :count]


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
    lower, x, upper, _, _ = _power_method(T, x0, random_starts, svd_starts, tol, max_iter, seed)
    return lower, x, upper


def _power_method(T, x0=None, random_starts=4, svd_starts=3, tol=1e-12, max_iter=300, seed=0,
                  upper=True):
    """:func:`tensor_norm`, also returning the maximizing y and z (and no upper bound, None,
    unless ``upper``). Every contraction is one batched matrix product over a reshaped T
    (n^2 x n per sample)."""
    S, n = T.shape[0], T.shape[1]
    by_k = T.reshape(S, n * n, n)  # (i, j) x k: contracting x
    bound = u_x = None
    if upper or svd_starts or x0 is None:
        unfold_x = np.ascontiguousarray(np.moveaxis(T, 3, 1)).reshape(S, n, n * n)
        sx, u_x = _top_eig(unfold_x @ unfold_x.transpose(0, 2, 1), max(1, min(svd_starts, n)))
        if x0 is None:
            x0 = np.eye(n)[np.argmax(np.linalg.norm(unfold_x, axis=2), axis=1)]
    if upper:
        unfold_z = T.reshape(S, n, n * n)
        sz, _ = _top_eig(unfold_z @ unfold_z.transpose(0, 2, 1))
        bound = np.sqrt(np.minimum(sx[:, 0], sz[:, 0]))
    rng = np.random.default_rng(seed)
    starts = [np.asarray(x0, float).reshape(S, n)]
    starts += [u_x[:, :, i] for i in range(min(svd_starts, n))]
    starts += [_unit(rng.standard_normal((S, n))) for _ in range(random_starts)]
    best = np.full(S, -1.0)
    best_x, best_y, best_z = np.zeros((S, n)), np.zeros((S, n)), np.zeros((S, n))
    for x in starts:
        A = (by_k @ x[:, :, None]).reshape(S, n, n)
        y = _top_eig(A.transpose(0, 2, 1) @ A)[1][:, :, 0]
        value = np.zeros(S)
        z = y
        for _ in range(max_iter):
            z = _unit((A @ y[:, :, None])[:, :, 0])
            y = _unit((A.transpose(0, 2, 1) @ z[:, :, None])[:, :, 0])
            zy = (z[:, :, None] * y[:, None, :]).reshape(S, 1, n * n)
            g = (zy @ by_k)[:, 0, :]
            new = np.linalg.norm(g, axis=1)
            x = _unit(g)
            A = (by_k @ x[:, :, None]).reshape(S, n, n)
            done = np.all(new - value <= tol * np.maximum(new, 1.0))
            value = new
            if done:
                break
        better = value > best
        best = np.where(better, value, best)
        best_x = np.where(better[:, None], x, best_x)
        best_y = np.where(better[:, None], y, best_y)
        best_z = np.where(better[:, None], z, best_z)
    return best, best_x, bound, best_y, best_z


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


# On matrices of n <= 50, BLAS threads cost more than they give: 30 joints take 7.8 s with two
# threads and 4.1 s with one on this project's 2-core machines.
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
        raise ConfigError(f"the bounds' time budget must be a positive number of seconds, "
                         f"got {budget!r}")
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
        eig_rows += [np.linalg.eigvalsh(robot.mass_matrix(full(z))) for z in Z[first:first + 256]]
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
        cvals[sl], cx[sl], cupper[sl] = tensor_norm(T, random_starts=0, svd_starts=0,
                                                    max_iter=20)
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
                res = minimize(fun, Z[i], method="L-BFGS-B", bounds=bounds_free,
                               jac=what != "c" or ev.symmetric, options={"maxiter": 60})
                found = (float(res.fun), res.x)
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
        lam1_raw=lam1, lam2_raw=lam2, c_raw=c,
        q_lam1=full(z1), q_lam2=full(z2), q_c=full(zc),
        c_unfolding_max=float(cupper.max()), margin=float(margin), samples=len(eigs),
        coriolis_samples=n_c, refinements=refinements, evaluations=ev.count, seconds=seconds,
        budget=budget, complete=complete,
    )
    return Bounds(
        # A one-joint arm has C = 0; any positive c bounds it, and Bounds wants c > 0.
        lam1=lam1 * (1 - margin), lam2=lam2 * (1 + margin), c=max(c, 1e-12) * (1 + margin),
        search=search,
    )


def cache_dir() -> Path:
    """Where computed bounds are kept: $IIOBS_CACHE_DIR, else $XDG_CACHE_HOME/iiobs/bounds,
    else ~/.cache/iiobs/bounds."""
    if os.environ.get("IIOBS_CACHE_DIR"):
        return Path(os.environ["IIOBS_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "iiobs" / "bounds"


@functools.lru_cache(maxsize=None)
def _code_digest() -> bytes:
    """This module's code, read once: a change to the search invalidates the cache."""
    return hashlib.sha256(Path(__file__).read_bytes()).digest()


def _cache_key(robot: Robot, settings: dict) -> str:
    """A hash of everything the bounds depend on: the model as Pinocchio holds it (bodies,
    joints, limits, armature: so locking, chains and file edits all count), the search
    settings and this module's code."""
    h = hashlib.sha256()
    h.update(robot.model.saveToString().encode())
    for arr in (robot.model.armature, robot.lower_limits, robot.upper_limits):
        h.update(np.ascontiguousarray(arr, float).tobytes())
    h.update(json.dumps(settings, sort_keys=True).encode())
    h.update(_code_digest())
    return h.hexdigest()[:32]


def cached_bounds(
    robot: Robot,
    margin: float = 0.05,
    samples: int | None = None,
    budget: float | None = None,
    progress: bool = False,
    cache: bool = True,
) -> Bounds:
    """:func:`estimate_bounds` with its default search, kept in :func:`cache_dir` per model
    hash, so the same model (file, locks, armature) is computed once. A cache that cannot be
    read or written is skipped, never an error."""
    settings = {"margin": margin, "samples": samples, "budget": budget}
    path = cache_dir() / f"{_cache_key(robot, settings)}.json" if cache else None
    if path is not None and path.is_file():
        try:
            bounds = Bounds.from_dict(json.loads(path.read_text()))
            return replace(bounds, search=replace(bounds.search, cached=True))
        except (OSError, ValueError, KeyError, TypeError, IiobsError):
            pass
    bounds = estimate_bounds(robot, margin=margin, samples=samples, budget=budget,
                             progress=progress)
    if path is not None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_text(json.dumps(bounds.as_dict()))
            os.replace(tmp, path)
        except OSError:
            pass
    return bounds
