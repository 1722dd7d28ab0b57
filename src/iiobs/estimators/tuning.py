"""Fair tuning: each estimator's knobs chosen by minimising its velocity error on a training
trajectory (a simulated run or a segment of a recorded log), to be evaluated on another.

On a log, an estimator is replayed causally over what it would see (positions, torques, the
intervals it is told) against a reference velocity (:func:`tune`); in a simulation it runs in
the loop of a training run (``iiobs.tune``), since an estimator's lag changes the loop it
estimates. The error is the RMS over samples and joints after a settling time. Search
(:func:`search`): a log-spaced grid over each knob's range, then a bounded local refinement
from the best point (Brent for one knob, Nelder-Mead for two), in log10 space.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from ..errors import ConfigError, IiobsError, LogError
from ..robot import Robot
from .base import VelocityEstimator
from .kinds import kind
from .registry import build, builtin


@dataclass(frozen=True)
class Trajectory:
    """What an estimator is fed at each sample k, and the velocity it should find there.

    ``y[k]`` positions (rad), ``u[k]`` the torque applied from sample k on (N m), ``dt[k]`` the
    interval the estimator is told at sample k (NaN: the sample is missing; ``dt[0]`` unused),
    ``reference[k]`` the velocity to compare with (rad/s).
    """

    t: np.ndarray
    y: np.ndarray
    u: np.ndarray
    dt: np.ndarray
    reference: np.ndarray
    source: str

    @classmethod
    def from_log(cls, t, q, tau, dq, source: str, drop_stale: bool = True) -> "Trajectory":
        """A recorded log: time stamps, positions, measured torques, reference velocities.
        ``drop_stale``: a sample whose position repeats the previous one exactly is removed (the
        next one is told the whole interval), as a real-time estimator would skip it."""
        t, q, tau, dq = (np.asarray(a, float) for a in (t, q, tau, dq))
        keep = np.ones(t.size, bool)
        if drop_stale:
            keep[1:] = np.any(np.diff(q, axis=0) != 0, axis=1)
        t, q, tau, dq = t[keep], q[keep], tau[keep], dq[keep]
        dt = np.concatenate([[0.0], np.diff(t)])
        return cls(t, q, tau, dt, dq, source)

    def segment(self, start: float = -math.inf, stop: float = math.inf) -> "Trajectory":
        """The samples with start <= t < stop (the first of them is the estimator's y0)."""
        keep = (self.t >= start) & (self.t < stop)
        if keep.sum() < 3:
            raise LogError(f"{self.source}: fewer than 3 samples in [{start}, {stop}) s")
        return replace(self, t=self.t[keep], y=self.y[keep], u=self.u[keep], dt=self.dt[keep],
                       reference=self.reference[keep])

    @property
    def rate_hz(self) -> float:
        return 1.0 / float(np.nanmedian(self.dt[1:]))


def replay(estimator: VelocityEstimator, traj: Trajectory) -> np.ndarray:
    """The estimates (N x nv) of ``estimator`` run causally over ``traj``; a missing sample
    repeats the previous estimate. A built-in estimator replays in the engine (rows from a
    failed step on are NaN); a class of your own, step by step."""
    if builtin(estimator) is not None:
        return estimator.replay(traj.y, traj.u, traj.dt)
    out = np.zeros_like(traj.reference)
    estimator.reset(traj.y[0])
    xh = np.zeros(traj.y.shape[1])
    for k in range(1, traj.t.size):
        if not math.isnan(traj.dt[k]):
            xh = estimator.step(traj.y[k], traj.u[k - 1], float(traj.dt[k]))
        out[k] = xh
    return out


def errors(estimate: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> dict:
    """RMS and 99th percentile of |estimate - reference| over joints and the ``mask``ed
    samples, and both per joint (all infinite when the estimate is not finite)."""
    err = estimate[mask] - reference[mask]
    if not np.all(np.isfinite(err)):
        inf = [math.inf] * err.shape[1]
        return {"rms": math.inf, "p99": math.inf, "rms_per_joint": inf, "p99_per_joint": inf}
    return {"rms": float(np.sqrt(np.mean(err**2))),
            "p99": float(np.percentile(np.abs(err), 99)),
            "rms_per_joint": np.sqrt(np.mean(err**2, axis=0)).tolist(),
            "p99_per_joint": np.percentile(np.abs(err), 99, axis=0).tolist()}


def settled(traj: Trajectory, settle: float = 0.5) -> np.ndarray:
    """The samples after ``settle`` s from the trajectory's start."""
    return traj.t >= traj.t[0] + settle


@dataclass
class Tuned:
    name: str
    knobs: dict[str, float]
    rms: float
    evaluations: int


def search(name: str, costs: Callable[[list[dict]], list[float]], rate_hz: float,
           grid: int = 13, refine: int = 40) -> Tuned:
    """The knobs of estimator ``name`` minimising the cost: ``costs(candidates)`` scores a list
    of settings at once (so that the grid's can run together). A log-spaced grid over each
    knob's range (``grid`` points for one knob, ``grid // 2 + 1`` per axis for two), then a
    bounded local search from the best point (Brent for one knob, Nelder-Mead for two, at most
    ``refine`` more evaluations), in log10 space. Costs that raise IiobsError are infinite."""
    k = kind(name)
    ranges = []
    for kn in k.knobs:
        high = min(kn.high, 0.45 * rate_hz) if kn.unit == "Hz" else kn.high
        ranges.append((math.log10(kn.low), math.log10(high)))
    cache: dict[tuple, float] = {}

    def key_of(logs) -> tuple:
        return tuple(round(float(x), 6) for x in logs)

    def evaluate(many) -> None:
        todo = list(dict.fromkeys(key for key in map(key_of, many) if key not in cache))
        if not todo:
            return
        try:
            found = costs([{kn.name: 10.0 ** x for kn, x in zip(k.knobs, key)} for key in todo])
        except IiobsError:
            found = [math.inf] * len(todo)
        cache.update(zip(todo, map(float, found)))

    def at(logs) -> float:
        evaluate([logs])
        return cache[key_of(logs)]

    if not ranges:
        return Tuned(name, {}, at(()), len(cache))
    axis = grid if len(ranges) == 1 else grid // 2 + 1
    grids = [np.linspace(lo, hi, axis) for lo, hi in ranges]
    points = np.array(np.meshgrid(*grids, indexing="ij")).reshape(len(ranges), -1).T
    evaluate(points)
    best = min(points, key=at)
    from scipy import optimize

    if len(ranges) == 1:
        step = grids[0][1] - grids[0][0]
        lo, hi = max(ranges[0][0], best[0] - step), min(ranges[0][1], best[0] + step)
        res = optimize.minimize_scalar(lambda x: at([x]), bounds=(lo, hi), method="bounded",
                                       options={"xatol": 0.01, "maxiter": refine})
        candidates = [best, np.array([res.x])]
    else:
        res = optimize.minimize(at, best, method="Nelder-Mead", bounds=ranges,
                                options={"xatol": 0.02, "fatol": 0.0, "maxfev": refine})
        candidates = [best, res.x]
    top = min(candidates, key=at)
    return Tuned(name, {kn.name: float(10.0 ** x) for kn, x in zip(k.knobs, top)}, at(top),
                 len(cache))


def tune(name: str, robot: Robot, traj: Trajectory, observer: dict | None = None,
         settle: float = 0.5, friction=None, offset=None) -> Tuned:
    """The knobs of estimator ``name`` that minimise its RMS velocity error replayed on
    ``traj`` (open loop). ``observer``, ``friction``, ``offset``: as for
    :func:`~iiobs.estimators.build`."""
    rate, mask = traj.rate_hz, settled(traj, settle)

    def cost(knobs):
        try:
            est = build(name, robot, knobs, observer, rate_hz=rate, friction=friction,
                        offset=offset)
        except IiobsError:
            return math.inf
        return errors(replay(est, traj), traj.reference, mask)["rms"]

    return search(name, lambda candidates: [cost(k) for k in candidates], rate)


def local_polynomial_derivative(t: np.ndarray, q: np.ndarray, half_window: int = 10,
                                degree: int = 2, order: int = 1) -> np.ndarray:
    """A non-causal reference: at each sample, the ``order``-th derivative (1: velocity, 2:
    acceleration) of the least-squares polynomial of ``degree`` through the 2 half_window + 1
    samples around it (fewer at the ends), in the real time stamps. A quadratic over +-10
    samples is the Panda log README's velocity reference."""
    t = np.asarray(t, float)
    q = np.asarray(q, float).reshape(t.size, -1)
    n, w = t.size, 2 * half_window + 1
    if n < w:
        raise ConfigError(f"a local polynomial over {w} samples needs at least {w} samples")
    if not 1 <= order <= degree:
        raise ConfigError(f"derivative order {order} needs 1 <= order <= degree {degree}")
    starts = np.clip(np.arange(n) - half_window, 0, n - w)
    idx = starts[:, None] + np.arange(w)
    dt = t[idx] - t[:, None]  # time relative to the sample: derivatives are coefficients
    scale = float(np.median(np.abs(dt[:, -1]))) or 1.0  # conditioning of the normal equations
    V = (dt / scale)[:, :, None] ** np.arange(degree + 1)
    normal = np.einsum("nwi,nwj->nij", V, V)
    rhs = np.einsum("nwi,nwk->nik", V, q[idx])
    coef = np.linalg.solve(normal, rhs)[:, order, :]
    return coef * math.factorial(order) / scale**order
