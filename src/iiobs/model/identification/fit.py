"""Identification of a robot's bodies, rotor inertia, friction, torque offsets and optionally a
payload from a recorded log: physically consistent, regularised toward the URDF with a weight
chosen on held-back data, and judged on data it was not fitted on.

The model is :mod:`~iiobs.model.identification.design`'s. Each body's parameters (and the
payload's) are Pinocchio's log-Cholesky parameters of its pseudo-inertia (Rucker and Wensing,
"Smooth parameterization of rigid-body inertia", IEEE RA-L 2022; ``LogCholeskyParameters``
with its analytic Jacobian), so every solution has m > 0 and moments satisfying the triangle
inequality; armature, viscous, Coulomb and stiction are bounded >= 0. Solved with
``scipy.optimize.least_squares`` on the QR-compressed problem.

How it generalises: the part of the log before the held-back tail is cut into blocks of time;
each block is predicted by a fit on the others (samples within the derivative's window of the
block left out, since they share its positions). That cross-validated error chooses the prior's
weight, the Stribeck velocity and which joints carry a stiction term, and is reported per joint
next to the fitted one. The tail (``holdout``) is never looked at until the end.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from scipy import optimize

from ...errors import ConfigError, LogError
from ...logs.trajectory import Trajectory
from ...progress import Progress
from ..drive import Drive
from ..friction import FrictionModel
from ..robot import Robot
from .convex import consistent_least_squares
from .design import (
    BODY_TERMS,
    FIT_RATE_HZ,
    JOINT_TERMS,
    SMOOTHING_VELOCITY,
    Compressed,
    Design,
    build_design,
    compress,
    half_window,
)
from .inertia import (
    d_from_log_cholesky,
    defect,
    from_log_cholesky,
    from_pseudo_inertia,
    nearest_consistent,
    pseudo_inertia,
    to_log_cholesky,
)

#: Length (m) that makes first moments and inertias comparable to masses in the prior.
LENGTH_SCALE = 0.1
#: Weights of the prior tried (relative: 1 weighs a body parameter's deviation, in units of
#: its own mass, like one joint's torque residual in N m per sample).
REGULARIZATION_GRID = (1e-4, 1e-3, 1e-2, 1e-1, 1.0)
#: Stribeck velocities tried (rad/s) for the joints whose held-back error a stiction term lowers.
STRIBECK_GRID = (0.05, 0.1, 0.2)
#: A stiction term stays on a joint whose held-back mean square it lowers by this fraction:
#: smaller gains are the noise of the blocks' split.
STICTION_GAIN = 0.01
#: Singular values of the column-normalised regressor below this fraction of the largest: a
#: combination the excitation does not see (structurally zero up to round-off).
NULL_SPACE = 1e-6
#: A held-back error this many times the fitted one is reported as not generalising.
OVERFIT = 2.0
#: A mass moved by more than this factor from the URDF's is reported.
MASS_FACTOR = 1.5
#: A payload or joint term's coefficient costs this fraction of the torque energy it carries:
#: nothing against the data, but a bound on terms the training blocks cannot tell apart.
FREE_RIDGE = 1e-4
#: Evaluations of the log-Cholesky refinement of the convex solution (it starts at the optimum).
POLISH_EVALUATIONS = 50
#: How far a log-Cholesky parameter may move from its start: a mass factor of 1e4 either way,
#: which no real body needs, and which keeps exp() finite.
LOG_RANGE = 0.5 * math.log(1e4)


@dataclass(frozen=True)
class IdentifyOptions:
    """``holdout``: fraction at the end of the log kept for the final report (0: none);
    ``folds``: blocks of the rest for cross-validation; ``regularization``: the prior's weight
    (None: chosen among REGULARIZATION_GRID); ``armature``: identify rotor inertia;
    ``payload``: a link of the URDF carrying an unknown payload; ``stribeck``: try a stiction
    term per joint; ``max_evaluations``: per least-squares solve."""

    holdout: float = 0.3
    folds: int = 5
    regularization: float | None = None
    armature: bool = True
    payload: str | None = None
    stribeck: bool = True
    max_evaluations: int = 300

    def __post_init__(self) -> None:
        if not 0 <= self.holdout < 1:
            raise ConfigError(f"--holdout must be a fraction in [0, 1), got {self.holdout}")
        if not (isinstance(self.folds, int) and self.folds >= 2):
            raise ConfigError(f"--folds must be an integer >= 2, got {self.folds}")
        r = self.regularization
        if r is not None and not (math.isfinite(r) and r > 0):
            raise ConfigError(f"--regularization must be a number > 0, got {r}")


@dataclass
class Identified:
    """What was identified and how well. Torque RMS per joint (N m): ``rms_before`` / ``rms_after``
    on the held-back tail (the URDF alone / identified; None without a tail), ``rms_cv``
    cross-validated on the rest, ``rms_fit`` in-sample."""

    robot: Robot
    pi: np.ndarray  # (n_bodies, 10), each body with everything Pinocchio merged into it
    payload: np.ndarray | None  # (10,) in the payload link's frame
    payload_link: str | None
    drive: Drive
    rms_before: np.ndarray | None
    rms_after: np.ndarray | None
    rms_cv: np.ndarray
    rms_fit: np.ndarray
    rms_cv_before: np.ndarray
    regularization: float
    cv_by_weight: dict[float, float]
    stiction_joints: list[str]
    condition_number: float
    unidentifiable: list[str]
    prior_fixes: list[str]
    warnings: list[str] = field(default_factory=list)
    samples_fit: int = 0
    samples_held_back: int = 0
    cost_evaluations: int = 0


@dataclass
class _Problem:
    """The parameter vector x = [log-Cholesky of each body, of the payload, active joint
    terms] and its map g(x) onto the design's columns."""

    nb: int
    nv: int
    pi0: np.ndarray  # (nb, 10) prior
    payload: bool
    active: np.ndarray  # over the design's columns
    weight: float
    start: np.ndarray  # strictly feasible g

    @property
    def n_inertial(self) -> int:
        return 10 * (self.nb + self.payload)

    def params(self, x: np.ndarray) -> np.ndarray:
        """g(x): the design's active columns' coefficients."""
        bodies = [from_log_cholesky(x[10 * i : 10 * i + 10]) for i in range(self.nb + self.payload)]
        return np.concatenate([*bodies, x[self.n_inertial :]])

    def d_params(self, x: np.ndarray) -> np.ndarray:
        n = x.size
        out = np.zeros((n, n))
        for i in range(self.nb + self.payload):
            s = slice(10 * i, 10 * i + 10)
            out[s, s] = d_from_log_cholesky(x[s])
        out[self.n_inertial :, self.n_inertial :] = np.eye(n - self.n_inertial)
        return out

    def prior(self) -> tuple[np.ndarray, np.ndarray]:
        """(values, scales) the prior pulls the bodies toward: the URDF's, in units of each
        body's mass and LENGTH_SCALE."""
        lengths = np.array([1, *[LENGTH_SCALE] * 3, *[LENGTH_SCALE**2] * 6])
        scales = [np.maximum(p[0], 1e-3) * lengths for p in self.pi0]
        return self.pi0.reshape(-1), np.concatenate(scales)

    def linear_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of the active joint terms: >= 0 but the offsets."""
        free = np.zeros(len(JOINT_TERMS) * self.nv, bool)
        k = JOINT_TERMS.index("offset")
        free[k * self.nv : (k + 1) * self.nv] = True
        lower = np.where(free[self.active[self.n_inertial :]], -np.inf, 0.0)
        return lower, np.full(lower.size, np.inf)

    def solve(self, system: Compressed, polish: bool = False) -> tuple[np.ndarray, int]:
        """(g, steps): the coefficients of the active columns minimising the compressed
        residual plus the prior over consistent bodies, found as the convex problem it is in g;
        ``polish``: then refined in Pinocchio's log-Cholesky parameters from that point."""
        R, z = system.R[:, self.active], system.z
        w = math.sqrt(self.weight * system.rows / self.nv)
        prior, scale = self.prior()
        k, n, nbody = self.n_inertial, R.shape[1], 10 * self.nb
        prior_rows = np.zeros((n, n))
        prior_rows[:nbody, :nbody] = np.diag(w / scale)
        # the payload and the joint terms, which have no prior, weighed by the torque each
        # carries: terms that cancel on the training blocks (Coulomb and offset of a joint
        # that never reverses there) stay small
        free = np.linalg.norm(R[:, nbody:], axis=0)
        prior_rows[nbody:, nbody:] = np.diag(math.sqrt(FREE_RIDGE) * free)
        lower, upper = self.linear_bounds()
        g, steps = consistent_least_squares(
            np.vstack([R, prior_rows]),
            np.concatenate([z, w * prior / scale, np.zeros(n - nbody)]),
            self.nb + self.payload,
            lower,
            upper,
            self.start,
        )
        if not polish:
            return g, steps
        x0 = np.concatenate(
            [
                *(to_log_cholesky(g[10 * i : 10 * i + 10]) for i in range(self.nb + self.payload)),
                g[k:],
            ]
        )
        # log-Cholesky diagonals within LOG_RANGE of the start: exp() stays finite
        x_lower = np.concatenate([np.full(k, -np.inf), lower])
        x_upper = np.concatenate([np.full(k, np.inf), upper])
        for i in range(self.nb + self.payload):
            diag = 10 * i + np.arange(4)
            x_lower[diag], x_upper[diag] = x0[diag] - LOG_RANGE, x0[diag] + LOG_RANGE

        target = np.concatenate([w * prior / scale, np.zeros(n - nbody)])

        def residual(x):
            g = self.params(x)
            return np.concatenate([R @ g - z, prior_rows @ g - target])

        def jacobian(x):
            dg = self.d_params(x)
            return np.vstack([R @ dg, prior_rows @ dg])

        sol = optimize.least_squares(
            residual,
            np.clip(x0, x_lower + 1e-12, x_upper - 1e-12),
            jac=jacobian,
            bounds=(x_lower, x_upper),
            method="trf",
            x_scale="jac",
            max_nfev=POLISH_EVALUATIONS,
            ftol=1e-10,
            xtol=1e-12,
        )
        better = sol.cost < 0.5 * np.sum(residual(x0) ** 2)
        return (self.params(sol.x) if better else g), steps + int(sol.nfev)


def _payload_at(robot: Robot, link: str | None) -> tuple[int, pin.SE3] | None:
    if link is None:
        return None
    m = robot.model
    links = [f.name for f in m.frames if f.type == pin.FrameType.BODY]
    if link not in links:
        raise ConfigError(
            f"--payload {link}: not a link of {robot.name} (links: {', '.join(links)})"
        )
    frame = m.frames[m.getFrameId(link, pin.FrameType.BODY)]
    if frame.parentJoint == 0:
        raise ConfigError(f"--payload {link}: the link does not move (it is fixed to the base)")
    return frame.parentJoint - 1, frame.placement


def consistent_prior(robot: Robot) -> tuple[np.ndarray, list[str]]:
    """The URDF's bodies, each inconsistent one replaced by the nearest consistent inertia,
    and a line per replacement naming the body, what was wrong and what changed."""
    m = robot.model
    pi0, fixes = [], []
    for j in range(1, m.njoints):
        pi = m.inertias[j].toDynamicParameters()
        problem = defect(pi)
        if problem:
            new = nearest_consistent(pi)
            before, after = (
                np.linalg.eigvalsh(pin.Inertia.FromDynamicParameters(p).inertia) for p in (pi, new)
            )
            fixes.append(
                f"the body of joint '{m.names[j]}' is not physically consistent ({problem}): "
                f"starting from the nearest consistent one (mass {new[0]:.4g} kg, principal "
                f"moments {_moments(before)} -> {_moments(after)} kg m^2)"
            )
            pi = new
        pi0.append(pi)
    return np.array(pi0), fixes


def _moments(values) -> str:
    return "(" + ", ".join(f"{v:.4g}" for v in values) + ")"


def _blocks(candidates: np.ndarray, folds: int) -> list[np.ndarray]:
    """``candidates`` (sorted sample indices) cut into ``folds`` contiguous blocks."""
    return [b for b in np.array_split(candidates, folds) if b.size]


def identify(
    robot: Robot,
    traj: Trajectory,
    options: IdentifyOptions | None = None,
    progress: bool = False,
) -> Identified:
    """Identify ``robot`` on ``traj`` (positions and measured torques, stale samples already
    removed); see the module docstring for what is fitted and how it is judged."""
    opt = options or IdentifyOptions()
    n, nv = traj.t.size, robot.nv
    half = half_window(traj)
    stride = max(1, int(round(traj.rate_hz / FIT_RATE_HZ)))
    split = int(round((1 - opt.holdout) * n))
    usable = np.arange(half, n - half)  # the ends have one-sided derivatives
    fit_samples = usable[(usable < split - half) & (usable % stride == 0)]
    tail = usable[(usable >= split) & (usable % stride == 0)]
    if fit_samples.size < 10 * opt.folds or (opt.holdout > 0 and tail.size < 10):
        raise LogError(
            f"{traj.source}: {n} samples are too few to identify from with {opt.folds} folds"
            f" and a {opt.holdout:g} hold-back (the derivatives need +-{half} samples)"
        )
    meter = Progress("identify", 1.0, enabled=progress)
    meter.note(f"regressors for {fit_samples.size + tail.size} samples")
    pi0, fixes = consistent_prior(robot)
    for line in fixes:
        warnings.warn(line, stacklevel=2)
    payload_at = _payload_at(robot, opt.payload)
    base = build_design(robot, traj, np.concatenate([fit_samples, tail]), payload_at)
    in_fit = np.arange(base.samples.size) < fit_samples.size
    nb = robot.model.njoints - 1
    cols = _columns(nb, nv, payload_at is not None)
    blocks = _blocks(np.flatnonzero(in_fit), opt.folds)

    def folds_of(design: Design):
        """(training system, held rows) per block, and the whole fit part's system."""
        D = design.matrix()
        out = []
        for b in blocks:
            s0, s1 = base.samples[b[0]], base.samples[b[-1]]
            near = (base.samples >= s0 - half) & (base.samples <= s1 + half)
            train = in_fit & ~near
            rows = design.rows(train)
            out.append(
                (
                    compress(D[rows], design.tau[rows]),
                    design.rows(np.isin(np.arange(in_fit.size), b)),
                )
            )
        rows = design.rows(in_fit)
        return out, compress(D[rows], design.tau[rows]), D

    evaluations = 0

    def cross_validate(design: Design, prob: _Problem) -> tuple[np.ndarray, np.ndarray]:
        """Per-joint held-back mean square over all blocks, and each block's mean square over
        its joints (N^2 m^2)."""
        nonlocal evaluations
        folds, _, D = folds_of(design)
        sse, count, per_fold = np.zeros(nv), 0, []
        for system, held in folds:
            g, nfev = prob.solve(system)
            evaluations += nfev
            err = (D[held][:, prob.active] @ g - design.tau[held]).reshape(-1, nv)
            sse += np.sum(err**2, axis=0)
            count += err.shape[0]
            per_fold.append(float(np.mean(err**2)))
        return sse / count, np.array(per_fold)

    has_payload = payload_at is not None

    def problem(active: np.ndarray, weight: float) -> _Problem:
        start = _start(pi0, payload_at is not None, active, cols)
        return _Problem(nb, nv, pi0, has_payload, active, weight, start)

    weights = (opt.regularization,) if opt.regularization else REGULARIZATION_GRID
    cv_by_weight: dict[float, float] = {}
    plain = _active(cols, opt, [])
    trials_w = []
    for i, wgt in enumerate(weights):
        meter.note(f"cross-validating the prior's weight {wgt:g} ({i + 1}/{len(weights)})")
        mse, per_fold = cross_validate(base, problem(plain, wgt))
        cv_by_weight[wgt] = float(math.sqrt(mse.mean()))
        trials_w.append((wgt, mse, per_fold))
    weight, mse_plain = _one_standard_error(trials_w)
    stiction: list[int] = []
    design, chosen_velocity = base, STRIBECK_GRID[0]
    if opt.stribeck:
        every = _active(cols, opt, range(nv))
        trials = []
        for vs in STRIBECK_GRID:
            meter.note(f"cross-validating a stiction term, Stribeck velocity {vs:g} rad/s")
            trial = base.with_stribeck(vs)
            mse, _ = cross_validate(trial, problem(every, weight))
            trials.append((float(np.minimum(mse, mse_plain).sum()), vs, mse, trial))
        _, velocity, mse_vs, trial = min(trials, key=lambda t: t[0])
        stiction = [j for j in range(nv) if mse_vs[j] < (1 - STICTION_GAIN) * mse_plain[j]]
        if stiction:
            design, chosen_velocity = trial, velocity
    final = problem(_active(cols, opt, stiction), weight)
    meter.note("the final fit")
    mse_cv = cross_validate(design, final)[0] if stiction else mse_plain
    folds, system, D = folds_of(design)
    g, nfev = final.solve(system, polish=True)
    evaluations += nfev
    coef = np.zeros(cols.size)
    coef[final.active] = g
    meter.done()

    def rms(coefficients: np.ndarray, mask: np.ndarray) -> np.ndarray:
        rows = design.rows(mask)
        err = (D[rows] @ coefficients - design.tau[rows]).reshape(-1, nv)
        return np.sqrt(np.mean(err**2, axis=0))

    urdf = np.zeros(cols.size)
    urdf[: 10 * nb] = np.array(
        [robot.model.inertias[j].toDynamicParameters() for j in range(1, nb + 1)]
    ).reshape(-1)
    urdf[cols.joint("armature")] = robot.model.armature
    before_cv = np.sqrt(
        np.mean(
            np.concatenate([(D[h] @ urdf - design.tau[h]).reshape(-1, nv) for _, h in folds]) ** 2,
            axis=0,
        )
    )
    tail_mask = ~in_fit
    drive = Drive(
        coef[cols.joint("armature")],
        FrictionModel.create(
            nv,
            viscous=coef[cols.joint("viscous")],
            coulomb=coef[cols.joint("coulomb")],
            stiction=coef[cols.joint("stiction")],
            stribeck_velocity=chosen_velocity,
            smoothing_velocity=SMOOTHING_VELOCITY,
        ),
        coef[cols.joint("offset")],
    )
    pi = coef[: 10 * nb].reshape(nb, 10)
    payload = coef[10 * nb : 10 * nb + 10] if payload_at is not None else None
    cond, unidentifiable = _identifiability(system.R, cols, robot, final.active)
    result = Identified(
        robot=robot,
        pi=pi,
        payload=payload,
        payload_link=opt.payload,
        drive=drive,
        rms_before=rms(urdf, tail_mask) if opt.holdout > 0 else None,
        rms_after=rms(coef, tail_mask) if opt.holdout > 0 else None,
        rms_cv=np.sqrt(mse_cv),
        rms_fit=rms(coef, in_fit),
        rms_cv_before=before_cv,
        regularization=weight,
        cv_by_weight=cv_by_weight,
        stiction_joints=[robot.joint_names[j] for j in stiction],
        condition_number=cond,
        unidentifiable=unidentifiable,
        prior_fixes=fixes,
        samples_fit=int(in_fit.sum()),
        samples_held_back=int(tail_mask.sum()),
        cost_evaluations=evaluations,
    )
    result.warnings = _judge(result)
    for line in result.warnings:
        warnings.warn(line, stacklevel=2)
    return result


@dataclass
class _Columns:
    """Names of the design's columns (bodies, payload, joint terms)."""

    names: np.ndarray
    nb: int
    nv: int
    payload: bool

    @property
    def size(self) -> int:
        return self.names.size

    def joint(self, term: str) -> np.ndarray:
        start = 10 * (self.nb + self.payload) + JOINT_TERMS.index(term) * self.nv
        return np.arange(start, start + self.nv)


def _columns(nb: int, nv: int, payload: bool) -> _Columns:
    names = [f"body {i}:{t}" for i in range(nb) for t in BODY_TERMS]
    names += [f"payload:{t}" for t in BODY_TERMS] if payload else []
    names += [f"{term} {j}" for term in JOINT_TERMS for j in range(nv)]
    return _Columns(np.array(names), nb, nv, payload)


def _active(cols: _Columns, opt: IdentifyOptions, stiction) -> np.ndarray:
    active = np.ones(cols.size, bool)
    if not opt.armature:
        active[cols.joint("armature")] = False
    off = [j for j in range(cols.nv) if j not in set(stiction)]
    active[cols.joint("stiction")[off]] = False
    return active


def _start(pi0: np.ndarray, payload: bool, active: np.ndarray, cols: _Columns) -> np.ndarray:
    """A strictly feasible g near the prior: each URDF body with a little mass spread over a
    LENGTH_SCALE box added (a URDF body may sit on the consistency bound); a payload of 1 % of
    the arm's mass, a sphere of LENGTH_SCALE radius at the link's origin; joint terms 0.01."""
    spread = np.diag([LENGTH_SCALE**2] * 3 + [1.0])
    bodies = [from_pseudo_inertia(pseudo_inertia(p) + 1e-3 * max(p[0], 1e-2) * spread) for p in pi0]
    if payload:
        m = 0.01 * float(np.sum(pi0[:, 0]))
        sphere = pin.Inertia(m, np.zeros(3), 0.4 * m * LENGTH_SCALE**2 * np.eye(3))
        bodies.append(sphere.toDynamicParameters())
    k = 10 * (cols.nb + cols.payload)
    linear = np.full(cols.size - k, 0.01)
    return np.concatenate([*bodies, linear[active[k:]]])


def _one_standard_error(trials) -> tuple[float, np.ndarray]:
    """(weight, its per-joint held-back mean square): the strongest prior whose held-back
    error is within one standard error (over the blocks) of the lowest, the usual rule for
    a regulariser chosen by cross-validation (Hastie, Tibshirani and Friedman, The Elements
    of Statistical Learning, 7.10): the data cannot tell it from the best, and it moves the
    model least from the URDF."""
    means = [per_fold.mean() for _, _, per_fold in trials]
    lowest = int(np.argmin(means))
    folds = trials[lowest][2]
    limit = means[lowest] + folds.std(ddof=1) / math.sqrt(folds.size)
    wgt, mse, _ = max((t for t, m in zip(trials, means) if m <= limit), key=lambda t: t[0])
    return wgt, mse


def _identifiability(R: np.ndarray, cols: _Columns, robot: Robot, active: np.ndarray):
    """Condition number of the column-normalised regressor over what the excitation sees, and
    the parameters that lie mostly in what it does not (kept at the URDF's values by the
    prior). The payload's columns repeat its body's, so they are left out here."""
    keep = active.copy()
    if cols.payload:
        keep[10 * cols.nb : 10 * cols.nb + 10] = False
    A = R[:, keep]
    norms = np.linalg.norm(A, axis=0)
    seen = norms > 0
    _, s, Vt = np.linalg.svd(A[:, seen] / norms[seen], full_matrices=True)
    rank = int(np.sum(s > NULL_SPACE * s[0]))
    null = Vt[rank:]
    hidden = np.zeros(keep.sum(), bool)
    hidden[~seen] = True
    hidden[np.flatnonzero(seen)[np.sum(null**2, axis=0) > 0.5]] = True
    names = []
    for name in cols.names[keep][hidden]:
        if name.startswith("body "):
            body, term = name[5:].split(":")
            names.append(f"{robot.model.names[int(body) + 1]}.{term}")
        else:
            term, j = name.split(" ")
            names.append(f"{robot.joint_names[int(j)]}.{term}")
    return float(s[0] / s[rank - 1]), names


def _judge(r: Identified) -> list[str]:
    """Warnings: joints whose held-back error is far above the fitted one, masses far from
    the URDF's."""
    out = []
    for j, name in enumerate(r.robot.joint_names):
        if r.rms_cv[j] > OVERFIT * r.rms_fit[j]:
            out.append(
                f"joint '{name}': held-back torque error {r.rms_cv[j]:.3g} N m is "
                f"{r.rms_cv[j] / r.rms_fit[j]:.1f} times the fitted {r.rms_fit[j]:.3g} N m "
                "(the fit does not generalise there: more excitation, or a torque the model lacks)"
            )
    m = r.robot.model
    for j in range(1, m.njoints):
        before, after = m.inertias[j].mass, r.pi[j - 1, 0]
        if before > 0 and not 1 / MASS_FACTOR <= after / before <= MASS_FACTOR:
            out.append(
                f"the body of joint '{m.names[j]}': mass {before:.3g} kg -> {after:.3g} kg "
                f"(x{after / before:.2f}, beyond a factor {MASS_FACTOR:g} of the URDF's)"
            )
    return out
