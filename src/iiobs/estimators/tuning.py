"""Fair tuning: each estimator's knobs chosen by minimising its velocity error on a training
trajectory (a simulated run or a segment of a recorded log), to be evaluated on another.

On a log, an estimator is replayed causally over what it would see (positions, torques, the
intervals it is told) against a reference velocity (:func:`tune`); in a simulation it runs in
the loop of training runs (:mod:`iiobs.studies.tune`), since an estimator's lag changes the loop it
estimates. The error is the RMS over samples and joints after a settling time. Search
(:func:`search`): a log-spaced grid over each knob's range, then a bounded local refinement
from the best point (Brent for one knob, Nelder-Mead for two), in log10 space.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import IiobsError
from ..logs.trajectory import Trajectory, errors, settled
from ..model.robot import Robot
from .base import VelocityEstimator
from .kinds import kind
from .registry import build, builtin


def replay(estimator: VelocityEstimator, traj: Trajectory) -> np.ndarray:
    """The estimates (N x nv) of ``estimator`` run causally over ``traj``; a missing sample
    repeats the previous estimate. A built-in estimator replays in the engine (rows from a
    failed step on are NaN); a class of your own, step by step."""
    native = builtin(estimator)
    if native is not None:
        return native.replay(traj.y, traj.u, traj.dt)
    out = np.zeros_like(traj.reference)
    estimator.reset(traj.y[0])
    xh = np.zeros(traj.y.shape[1])
    for k in range(1, traj.t.size):
        if not math.isnan(traj.dt[k]):
            xh = estimator.step(traj.y[k], traj.u[k - 1], float(traj.dt[k]))
        out[k] = xh
    return out


@dataclass
class Tuned:
    name: str
    knobs: dict[str, float]
    rms: float
    evaluations: int


def search(
    name: str,
    costs: Callable[[list[dict]], list[float]],
    rate_hz: float,
    grid: int = 13,
    refine: int = 40,
) -> Tuned:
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
            found = costs([{kn.name: 10.0**x for kn, x in zip(k.knobs, key)} for key in todo])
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
        res = optimize.minimize_scalar(
            lambda x: at([x]),
            bounds=(lo, hi),
            method="bounded",
            options={"xatol": 0.01, "maxiter": refine},
        )
        candidates = [best, np.array([res.x])]
    else:
        res = optimize.minimize(
            at,
            best,
            method="Nelder-Mead",
            bounds=ranges,
            options={"xatol": 0.02, "fatol": 0.0, "maxfev": refine},
        )
        candidates = [best, res.x]
    top = min(candidates, key=at)
    return Tuned(
        name, {kn.name: float(10.0**x) for kn, x in zip(k.knobs, top)}, at(top), len(cache)
    )


def tune(
    name: str,
    robot: Robot,
    traj: Trajectory,
    observer: dict | None = None,
    settle: float = 0.5,
    friction=None,
    offset=None,
) -> Tuned:
    """The knobs of estimator ``name`` that minimise its RMS velocity error replayed on
    ``traj`` (open loop). ``observer``, ``friction``, ``offset``: as for
    :func:`~iiobs.estimators.build`."""
    rate, mask = traj.rate_hz, settled(traj, settle)

    def cost(knobs):
        try:
            est = build(
                name, robot, knobs, observer, rate_hz=rate, friction=friction, offset=offset
            )
        except IiobsError:
            return math.inf
        return errors(replay(est, traj), traj.reference, mask)["rms"]

    return search(name, lambda candidates: [cost(k) for k in candidates], rate)
