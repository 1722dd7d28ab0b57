"""The teleoperation coupler: master and slave robots, P+d control (Eq. 4) over delay channels,
a human on the master and a wall on the slave, simulated as a sampled-data loop.

The true plants (Eq. 1) are integrated with fixed-step RK4 at ``plant_dt``; the estimators,
channels and controllers run every ``control_dt`` with the torque held in between (zero-order
hold). Interaction forces are evaluated at the plant rate; what the observers see of them
(``measure_interaction``) is their value at the control instant, as a force sensor gives it.

With a :class:`~iiobs.realism.Realism` that is not ideal, the plants are perturbed copies of the
models (inertias, payload) with joint friction, the estimators and controllers see positions
and torques through :class:`~iiobs.realism.JointSensor`, and the channels lose and reorder
packets.

A :class:`Teleoperator` is the configuration; the engine (:mod:`iiobs.teleop.engine`) runs it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from ..estimators import VelocityEstimator, check_vector
from ..model.friction import FrictionModel
from ..model.robot import Robot
from ..realism import Realism, realize
from .controller import GainCheck, PDGains, check_gains
from .delay import ConstantDelay, DelayProfile
from .environment import HumanForce, Wall
from .result import RunPlan, TeleopResult

#: Velocities (rad/s) or positions (rad) beyond these mean the loop has blown up.
BLOWUP_VELOCITY = 1e3
BLOWUP_POSITION = 1e3

INTEGRATORS = ("rk4", "semi_implicit_euler")


def require_same_nv(master: Robot, slave: Robot) -> None:
    """Joint-space P+d couples joint j to joint j: both arms need the same nv."""
    if master.nv != slave.nv:
        raise ConfigError(
            f"master {master.name} has nv = {master.nv} but slave {slave.name} has nv = "
            f"{slave.nv}: joint-space P+d coupling needs the same number of joints"
        )


@dataclass
class Side:
    """One arm of the pair: ``robot`` the model the controller and estimator use, ``plant`` the
    one simulated (the same object in the ideal case) with its ``friction``, the damping gains
    ``k`` (N m s/rad) and the frame the interaction acts at."""

    role: str
    robot: Robot
    plant: Robot
    estimator: VelocityEstimator
    k: np.ndarray
    frame_id: int
    friction: FrictionModel | None = None


@dataclass(frozen=True)
class Start:
    """A run's checked initial state: positions (rad) and velocities (rad/s) per side, and the
    keyword arguments of each estimator's reset."""

    q_master: np.ndarray
    q_slave: np.ndarray
    v_master: np.ndarray
    v_slave: np.ndarray
    init_master: dict
    init_slave: dict


class Teleoperator:
    """Master and slave robots coupled by P+d control (Eq. 4) over delayed channels.

    ``estimator_master`` / ``estimator_slave``: any :class:`VelocityEstimator` (the observer,
    finite differences, state feedback, or a class of your own). ``delay_master`` delays the
    master's positions on their way to the slave (d_m), ``delay_slave`` the slave's to the
    master (d_s). ``measure_interaction``: the observers' u includes the human and wall torques
    (the paper assumes them measured); False leaves them out, to see what that costs.
    ``realism``: sensors, plant errors, friction and lossy channels (None or an ideal one: none
    of them), with its seed drawing the plants here and the noise at each run.
    """

    ENGINES = ("auto", "compiled", "python")

    def __init__(
        self,
        master: Robot,
        slave: Robot,
        estimator_master: VelocityEstimator,
        estimator_slave: VelocityEstimator,
        gains: PDGains = PDGains(),
        delay_master: DelayProfile | None = None,
        delay_slave: DelayProfile | None = None,
        human: HumanForce | None = None,
        wall: Wall | None = None,
        measure_interaction: bool = True,
        gravity_compensation: bool = True,
        realism: Realism | None = None,
    ) -> None:
        require_same_nv(master, slave)
        for role, est, robot in (
            ("master", estimator_master, master),
            ("slave", estimator_slave, slave),
        ):
            if not isinstance(est, VelocityEstimator) or est.nv != robot.nv:
                raise ConfigError(
                    f"{role} estimator must be a VelocityEstimator with nv = {robot.nv}"
                )
        if estimator_master is estimator_slave:
            raise ConfigError("master and slave need an estimator each (the same object twice)")
        self.nv = master.nv
        self.gains = gains
        self.p, k_m, k_s = gains.vectors(self.nv)
        self.delay_master = delay_master or ConstantDelay(0.0)
        self.delay_slave = delay_slave or ConstantDelay(0.0)
        for name, profile in (
            ("delay_master", self.delay_master),
            ("delay_slave", self.delay_slave),
        ):
            if not isinstance(profile, DelayProfile):
                raise ConfigError(f"{name} must be a DelayProfile, got {type(profile).__name__}")
        self.human, self.wall = human, wall
        self.measure_interaction = measure_interaction
        self.gravity_compensation = gravity_compensation
        self.realism = realism if realism is not None and not realism.is_ideal else None
        sides = []
        for role, robot, est, k, frame in (
            ("master", master, estimator_master, k_m, human.frame if human else None),
            ("slave", slave, estimator_slave, k_s, wall.frame if wall else None),
        ):
            plant, friction = robot, None
            if self.realism is not None:
                plant, friction = realize(self.realism, robot, role)
            frame_id = robot.frame_index if frame is None else robot.frame_id(frame)
            sides.append(Side(role, robot, plant, est, k, frame_id, friction))
        self.master, self.slave = sides
        self.gain_check: GainCheck = check_gains(
            gains, self.delay_master.dbar, self.delay_slave.dbar, self.nv
        )

    @property
    def sides(self) -> tuple[Side, Side]:
        return self.master, self.slave

    # ---- running -------------------------------------------------------------------------
    def simulate(
        self,
        duration: float,
        control_dt: float = 1e-3,
        plant_dt: float | None = None,
        q0_master=None,
        q0_slave=None,
        v0_master=None,
        v0_slave=None,
        init_master: dict | None = None,
        init_slave: dict | None = None,
        log_every: int = 1,
        progress: bool = False,
        label: str = "",
        integrator: str = "rk4",
        engine: str = "auto",
    ) -> TeleopResult:
        """Run for ``duration`` s. ``plant_dt`` defaults to control_dt / 2 (at most 0.5 ms):
        on the paper's scenario and kinova's (1 kN/m, 100 N s/m wall) it is within 1e-5 rad of
        a 0.125 ms step over 12 s, contact included. ``init_*`` are passed to the estimators'
        reset (e.g. ``{"xh0": [...], "r0": 2.0}``). Logs every ``log_every``-th control step.
        Divergence (a failed estimator, a non-finite or blown-up state) stops the run and keeps
        what was computed (``result.divergence``). ``integrator``: "rk4" (default) or
        "semi_implicit_euler" (4x cheaper per plant step, first order). ``engine``: "auto" runs
        the compiled driver unless an estimator is a Python class (which needs the Python
        driver); "compiled" insists on it, "python" always steps in Python (for tests: the
        same functions, the same numbers).
        """
        plan = self.plan(duration, control_dt, plant_dt, log_every, integrator)
        start = self.start(q0_master, q0_slave, v0_master, v0_slave, init_master, init_slave)
        return self.run(plan, start, progress, label, engine)

    def run(
        self,
        plan: RunPlan,
        start: Start,
        progress: bool = False,
        label: str = "",
        engine: str = "auto",
    ) -> TeleopResult:
        """Run ``plan`` from ``start`` (see :meth:`simulate`)."""
        from .engine import simulate

        return simulate([self], plan, [start], progress, label, engine)[0]

    def plan(
        self,
        duration: float,
        control_dt: float,
        plant_dt: float | None,
        log_every: int,
        integrator: str,
    ) -> RunPlan:
        """The checked timing of a run (see :meth:`simulate` for the arguments)."""
        if not (math.isfinite(duration) and duration > 0):
            raise ConfigError(f"duration must be a positive number of seconds, got {duration!r}")
        if not (math.isfinite(control_dt) and 0 < control_dt <= duration):
            raise ConfigError(f"control_dt must be in (0, duration], got {control_dt!r}")
        if plant_dt is None:
            plant_dt = min(control_dt / 2, 5e-4)
        if not (math.isfinite(plant_dt) and 0 < plant_dt <= control_dt):
            raise ConfigError(f"plant_dt must be in (0, control_dt], got {plant_dt!r}")
        if not (isinstance(log_every, int) and log_every >= 1):
            raise ConfigError(f"log_every must be a positive integer, got {log_every!r}")
        if integrator not in INTEGRATORS:
            raise ConfigError(
                f"integrator must be one of {', '.join(INTEGRATORS)}, got {integrator!r}"
            )
        substeps = max(1, int(round(control_dt / plant_dt)))
        steps = int(round(duration / control_dt))
        return RunPlan(
            duration, control_dt, control_dt / substeps, substeps, steps, log_every, integrator
        )

    def start(
        self,
        q0_master=None,
        q0_slave=None,
        v0_master=None,
        v0_slave=None,
        init_master: dict | None = None,
        init_slave: dict | None = None,
    ) -> Start:
        """The checked initial state (defaults: the reference configurations, at rest)."""
        n, m, s = self.nv, self.master, self.slave

        def vec(name, value, default):
            return check_vector(name, default if value is None else value, n).copy()

        return Start(
            vec("q0_master", q0_master, m.robot.q_reference),
            vec("q0_slave", q0_slave, s.robot.q_reference),
            vec("v0_master", v0_master, np.zeros(n)),
            vec("v0_slave", v0_slave, np.zeros(n)),
            dict(init_master or {}),
            dict(init_slave or {}),
        )

    def run_info(self, plan: RunPlan, t: np.ndarray, wall: float, engine: str) -> dict:
        """The ``info`` of a run's result: what was run, on which driver, how long it took
        (wall, s)."""
        m, s = self.master, self.slave
        return {
            "master": m.robot.name,
            "slave": s.robot.name,
            "nv": self.nv,
            "estimator_master": m.estimator.name,
            "estimator_slave": s.estimator.name,
            "duration": plan.duration,
            "simulated": float(t[-1]) if t.size else 0.0,
            "control_dt": plan.control_dt,
            "plant_dt": plan.h,
            "integrator": plan.integrator,
            "engine": engine,
            "wall_clock_s": wall,
            "realtime_factor": (float(t[-1]) / wall) if wall > 0 and t.size else None,
            "gains": {"p": self.p.tolist(), "k_master": m.k.tolist(), "k_slave": s.k.tolist()},
            "gain_condition": self.gain_check.as_dict(),
            "dbar_master": self.delay_master.dbar,
            "dbar_slave": self.delay_slave.dbar,
            "measure_interaction": self.measure_interaction,
            "realism": None if self.realism is None else self.realism.as_dict(),
        }
