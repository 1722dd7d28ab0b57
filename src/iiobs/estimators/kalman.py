"""Kalman filters for joint velocity: a kinematic one (constant acceleration) and one that
adds the robot model's acceleration f = M^-1(u - C v - g) to its prediction.

Both are linear filters per joint with the position as measurement. Every joint has the same
transition F(dt), process noise Q(dt), measurement row H = (1, 0, 0) and noise R, so one 3 x 3
covariance serves all joints: one Riccati step per sample does for every joint what nv
``filterpy.kalman.KalmanFilter`` objects would (the tests check it against filterpy to 1e-12).
That is why it is written by hand (``Kalman`` in iiobs/native/estimators.cpp): nv times less
work. Irregular dt is exact: F and Q are recomputed from each dt.
"""

from __future__ import annotations

import numpy as np

from ..model.robot import Robot
from .base import NativeEstimator, positive


class KinematicKalman(NativeEstimator):
    """Constant-acceleration Kalman filter per joint: state (q, qdot, qddot), continuous white
    jerk of spectral density ``process_noise`` (rad^2/s^5), position noise ``position_noise``
    (rad std). Its two knobs; Q is filterpy's ``Q_continuous_white_noise(3, dt, q)``."""

    name = kind = "kinematic_kalman"
    who = "kinematic Kalman filter"

    def __init__(
        self, nv: int, position_noise: float, process_noise: float, robot: Robot | None = None
    ) -> None:
        self.position_noise = positive(self.who, "position_noise (rad)", position_noise)
        self.process_noise = positive(self.who, "process_noise", process_noise)
        super().__init__(nv, robot)
        self.native.set(position_noise=self.position_noise, process_noise=self.process_noise)

    @property
    def covariance(self) -> np.ndarray:
        """The 3 x 3 covariance every joint shares."""
        return self.native.view("P").reshape(3, 3).copy()

    @property
    def state(self) -> np.ndarray:
        """(q, qdot, third state) per joint, 3 x nv."""
        return self.native.view("x").reshape(3, self.nv).copy()


class ModelKalman(KinematicKalman):
    """The kinematic filter with the robot model's acceleration as its input: state
    (q, qdot, a_d), q+ = q + qdot dt + (f + a_d) dt^2 / 2, qdot+ = qdot + (f + a_d) dt, with
    f = M^-1(q)(u - C(q, qdot) qdot - g(q)) from one ABA at the prior estimate (the model the
    observer uses) and a_d the model's acceleration error, a random walk driven by white jerk
    (``process_noise``, rad^2/s^5). With f = 0 it is :class:`KinematicKalman` exactly; a
    model that is right makes a_d small and the filter can trust its prediction more. The
    covariance ignores df/dx (f enters as a known input), which keeps it shared by the joints.
    """

    name = kind = "model_kalman"
    who = "model-based Kalman filter"

    def __init__(self, robot: Robot, position_noise: float, process_noise: float) -> None:
        super().__init__(robot.nv, position_noise, process_noise, robot)
        self.robot = robot
