"""Kalman filters for joint velocity: a kinematic one (constant acceleration) and one that
adds the robot model's acceleration f = M^-1(u - C v - g) to its prediction.

Both are linear filters per joint with the position as measurement. Every joint has the same
transition F(dt), process noise Q(dt), measurement row H = (1, 0, ...) and noise R, so one
covariance matrix serves all joints: the state is an (m x nv) array and one m x m Riccati step
per sample does for every joint what nv ``filterpy.kalman.KalmanFilter`` objects would (the
tests check it against filterpy to 1e-12). That is why it is written by hand: nv times less work
and no per-joint Python objects. Irregular dt is exact: F and Q are recomputed from each dt.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ..errors import IiobsError
from ..robot import Robot
from .base import check_dt, check_vector


def _positive(who: str, name: str, value: float) -> float:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise IiobsError(f"{who}: {name} must be a number > 0, got {value!r}")
    return float(value)


class _SharedKalman:
    """A linear Kalman filter whose m x m covariance is shared by the nv joints."""

    m: int
    who: str

    def __init__(self, nv: int, position_noise: float, process_noise: float) -> None:
        self.nv = int(nv)
        self.position_noise = _positive(self.who, "position_noise (rad)", position_noise)
        self.process_noise = _positive(self.who, "process_noise", process_noise)
        self._r = self.position_noise**2
        self._x = np.zeros((self.m, self.nv))
        self._p = np.eye(self.m)

    def reset(self, y0, xh0=None) -> None:
        self._x[:] = 0.0
        self._x[0] = check_vector("y0", y0, self.nv)
        self._x[1] = 0.0 if xh0 is None else check_vector("xh0", xh0, self.nv)
        # position known to the noise; velocity (and acceleration) to a wide prior
        self._p = np.diag([self._r] + [1e2] * (self.m - 1))

    def _transition(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def _model_term(self, dt: float, u: np.ndarray) -> np.ndarray | float:
        """What the model adds to the prediction F x (nothing for a kinematic filter)."""
        return 0.0

    def step(self, y, u, dt, x_true=None) -> np.ndarray:
        dt = check_dt(dt)
        y = check_vector("y", y, self.nv)
        F, Q = self._transition(dt)
        self._x = F @ self._x + self._model_term(dt, u)
        P = F @ self._p @ F.T + Q
        s = P[0, 0] + self._r
        gain = P[:, 0] / s
        self._x += np.outer(gain, y - self._x[0])
        self._p = P - np.outer(gain, P[0])
        return self._x[1]

    @property
    def xh(self) -> np.ndarray:
        return self._x[1]


class KinematicKalman(_SharedKalman):
    """Constant-acceleration Kalman filter per joint: state (q, qdot, qddot), continuous white
    jerk of spectral density ``process_noise`` (rad^2/s^5), position noise ``position_noise``
    (rad std). Its two knobs; Q is filterpy's ``Q_continuous_white_noise(3, dt, q)``."""

    name = "kinematic_kalman"
    who = "kinematic Kalman filter"
    m = 3

    def _transition(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        F = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
        d2, d3, d4, d5 = dt**2, dt**3, dt**4, dt**5
        Q = self.process_noise * np.array([[d5 / 20, d4 / 8, d3 / 6], [d4 / 8, d3 / 3, d2 / 2],
                                           [d3 / 6, d2 / 2, dt]])
        return F, Q


class ModelKalman(KinematicKalman):
    """The kinematic filter with the robot model's acceleration as its input: state
    (q, qdot, a_d), q+ = q + qdot dt + (f + a_d) dt^2 / 2, qdot+ = qdot + (f + a_d) dt, with
    f = M^-1(q)(u - C(q, qdot) qdot - g(q)) from one ABA at the prior estimate (the model the
    observer uses) and a_d the model's acceleration error, a random walk driven by white jerk
    (``process_noise``, rad^2/s^5). With f = 0 it is :class:`KinematicKalman` exactly; a
    model that is right makes a_d small and the filter can trust its prediction more. The
    covariance ignores df/dx (f enters as a known input), which keeps it shared by the joints.
    """

    name = "model_kalman"
    who = "model-based Kalman filter"

    def __init__(self, robot: Robot, position_noise: float, process_noise: float) -> None:
        super().__init__(robot.nv, position_noise, process_noise)
        self.robot = robot

    def _model_term(self, dt: float, u: np.ndarray) -> np.ndarray:
        u = check_vector("u", u, self.nv)
        r = self.robot
        f = pin.aba(r.model, r.data, r.configuration(self._x[0]), self._x[1], u)
        return np.outer([0.5 * dt * dt, dt, 0.0], f)
