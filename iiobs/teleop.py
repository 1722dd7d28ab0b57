"""The teleoperation coupler: master and slave robots, P+d control (Eq. 4) over delay channels,
a human on the master and a wall on the slave, simulated as a sampled-data loop.

The true plants (Eq. 1) are integrated with fixed-step RK4 at ``plant_dt``; the estimators,
channels and controllers run every ``control_dt`` with the torque held in between (zero-order
hold). Interaction forces are evaluated at the plant rate; what the observers see of them
(``measure_interaction``) is their value at the control instant, as a force sensor gives it.

With a :class:`~iiobs.realism.Realism` that is not ideal, the plants are perturbed copies of the
models (inertias, payload) with joint friction, the estimators and controllers see positions
and torques through :class:`~iiobs.realism.JointSensor`, and the channels lose and reorder
packets; the ideal case runs the code of the ideal simulation unchanged.

This module's loop is the reference. :mod:`iiobs.lockstep` runs the same steps compiled (and
several runs of one arm pair at once) whenever it supports the run, which ``simulate`` does by
default; the tests hold the two to 1e-9 rad.
"""

from __future__ import annotations

import csv
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from .controller import GainCheck, PDGains, check_gains, pd_torque
from .delay import ConstantDelay, DelayChannel, DelayProfile
from .environment import HumanForce, Wall
from .errors import IiobsError
from .estimators import VelocityEstimator, check_vector
from .friction import FrictionModel
from .realism import JointSensor, PacketChannel, Realism, realize, stream
from .robot import Robot

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

#: Velocities (rad/s) or positions (rad) beyond these mean the loop has blown up.
BLOWUP_VELOCITY = 1e3
BLOWUP_POSITION = 1e3


def require_same_nv(master: Robot, slave: Robot) -> None:
    """Joint-space P+d couples joint j to joint j: both arms need the same nv."""
    if master.nv != slave.nv:
        raise IiobsError(
            f"master {master.name} has nv = {master.nv} but slave {slave.name} has nv = "
            f"{slave.nv}: joint-space P+d coupling needs the same number of joints"
        )


class _Side:
    """One robot's true plant, its interaction force and its controller state. ``robot`` is the
    model the controller (and estimator) use, ``plant`` the one simulated (the same object in
    the ideal case)."""

    def __init__(self, robot: Robot, estimator: VelocityEstimator, k: np.ndarray,
                 frame: str | None, plant: Robot | None = None,
                 friction: FrictionModel | None = None) -> None:
        self.robot = robot
        self.plant = plant or robot
        self.model, self.data = self.plant.model, self.plant.data
        self.frame_id = robot.frame_index if frame is None else robot.frame_id(frame)
        self.estimator = estimator
        self.friction = friction
        self.sensor: JointSensor | None = None
        self.k = k
        self.nv = robot.nv
        self.tau = np.zeros(self.nv)
        self.force = np.zeros(3)
        #: What the estimator is given: the position reading and the measured torque.
        self.y = np.zeros(self.nv)
        self.u_meas = np.zeros(self.nv)
        #: the interval the estimator was told at this sample (NaN: the sample was dropped)
        self.dt = 0.0
        self.interaction = np.zeros(self.nv)

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """3 x nv linear Jacobian of the interaction frame; also updates its placement."""
        return pin.computeFrameJacobian(self.model, self.data, self.robot.configuration(q),
                                        self.frame_id, _LWA)[:3]

    def applied_torque(self, interaction: np.ndarray, v: np.ndarray) -> np.ndarray:
        """What acts on the plant's joints besides M, C and g: the controller's torque, the
        human or wall torque, and the plant's friction at velocity ``v`` (a new array)."""
        tau = self.tau + interaction
        if self.friction is not None:
            tau += self.friction.torque(v)
        return tau

    def position(self) -> np.ndarray:
        """World position of the interaction frame, as last placed by :meth:`jacobian`."""
        return self.data.oMf[self.frame_id].translation

    def place(self, q: np.ndarray) -> np.ndarray:
        pin.forwardKinematics(self.model, self.data, self.robot.configuration(q))
        return pin.updateFramePlacement(self.model, self.data, self.frame_id).translation


@dataclass
class TeleopResult:
    """Time series of a run (arrays with first axis time), its metrics, and how it was run."""

    t: np.ndarray
    series: dict[str, np.ndarray]
    info: dict
    metrics: dict = field(default_factory=dict)
    diverged: str | None = None
    #: where Ctrl-C stopped the run ("t = ... s"); the series hold what was computed
    interrupted: str | None = None

    def __getitem__(self, name: str) -> np.ndarray:
        return self.series[name]

    def save(self, directory: str | Path, stem: str) -> tuple[Path, Path]:
        """Write ``stem.npz`` (all arrays) and ``stem.csv`` (one column per scalar) to directory."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        npz = directory / f"{stem}.npz"
        np.savez_compressed(npz, t=self.t, **self.series)
        columns, data = ["t"], [self.t[:, None]]
        for name, arr in self.series.items():
            arr2 = arr.reshape(arr.shape[0], -1)
            columns += [name] if arr2.shape[1] == 1 else [f"{name}_{i}" for i in range(arr2.shape[1])]
            data.append(arr2)
        table = np.hstack(data)
        path = directory / f"{stem}.csv"
        with path.open("w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(columns)
            writer.writerows(np.round(table, 10).tolist())
        return npz, path


class Teleoperator:
    """Master and slave robots coupled by P+d control (Eq. 4) over delayed channels.

    ``estimator_master`` / ``estimator_slave``: any :class:`VelocityEstimator` (the observer,
    finite differences, or state feedback). ``delay_master`` delays the master's positions on
    their way to the slave (d_m), ``delay_slave`` the slave's to the master (d_s).
    ``measure_interaction``: the observers' u includes the human and wall torques (the paper
    assumes them measured); False leaves them out, to see what that costs. ``realism``: sensors,
    plant errors, friction and lossy channels (None or an ideal one: none of them), with its
    seed drawing the plants here and the noise at each :meth:`simulate`.
    """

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
        for role, est, robot in (("master", estimator_master, master),
                                 ("slave", estimator_slave, slave)):
            if not isinstance(est, VelocityEstimator) or est.nv != robot.nv:
                raise IiobsError(f"{role} estimator must be a VelocityEstimator with nv = {robot.nv}")
        self.nv = master.nv
        self.gains = gains
        self.p, k_m, k_s = gains.vectors(self.nv)
        self.delay_master = delay_master or ConstantDelay(0.0)
        self.delay_slave = delay_slave or ConstantDelay(0.0)
        self.human, self.wall = human, wall
        self.measure_interaction = measure_interaction
        self.gravity_compensation = gravity_compensation
        self.realism = realism if realism is not None and not realism.is_ideal else None
        ideal = (None, None)
        self.master = _Side(master, estimator_master, k_m, human.frame if human else None,
                            *(ideal if self.realism is None else realize(self.realism, master,
                                                                         "master")))
        self.slave = _Side(slave, estimator_slave, k_s, wall.frame if wall else None,
                           *(ideal if self.realism is None else realize(self.realism, slave,
                                                                        "slave")))
        self._no_torque = np.zeros(self.nv)
        self._no_torque.flags.writeable = False
        self.gain_check: GainCheck = check_gains(
            gains, self.delay_master.dbar, self.delay_slave.dbar, self.nv
        )

    # ---- plant -------------------------------------------------------------------------
    def _interaction(self, side: _Side, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Joint torque of the human (master) or the wall (slave) at (t, q, v); sets side.force."""
        if side is self.master:
            if self.human is None:
                return self._no_torque
            J = side.jacobian(q)
            side.force = self.human.force(t)
            return J.T @ side.force
        if self.wall is None:
            return self._no_torque
        J = side.jacobian(q)
        side.force = self.wall.force(side.position(), J @ v)
        return J.T @ side.force

    def _accel(self, side: _Side, t: float, q: np.ndarray, v: np.ndarray,
               interaction: np.ndarray | None = None) -> np.ndarray:
        """Plant acceleration; ``interaction`` is the torque of :meth:`_interaction` at (t, q, v)
        when the caller already has it."""
        if interaction is None:
            interaction = self._interaction(side, t, q, v)
        return pin.aba(side.model, side.data, side.robot.configuration(q), v,
                       side.applied_torque(interaction, v))

    # Both integrators take the interaction torque at (t, q, v), which the control instant has
    # just computed, for their first evaluation.
    def _rk4(self, side: _Side, t: float, q: np.ndarray, v: np.ndarray, h: float, steps: int,
             interaction: np.ndarray):
        for i in range(steps):
            s = t + i * h
            a1 = self._accel(side, s, q, v, interaction if i == 0 else None)
            q2, v2 = q + 0.5 * h * v, v + 0.5 * h * a1
            a2 = self._accel(side, s + 0.5 * h, q2, v2)
            q3, v3 = q + 0.5 * h * v2, v + 0.5 * h * a2
            a3 = self._accel(side, s + 0.5 * h, q3, v3)
            q4, v4 = q + h * v3, v + h * a3
            a4 = self._accel(side, s + h, q4, v4)
            q = q + (h / 6.0) * (v + 2.0 * v2 + 2.0 * v3 + v4)
            v = v + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        return q, v

    def _semi_implicit_euler(self, side: _Side, t: float, q: np.ndarray, v: np.ndarray,
                             h: float, steps: int, interaction: np.ndarray):
        """v += h a(q, v); q += h v: one ABA per step (what MuJoCo does by default)."""
        for i in range(steps):
            v = v + h * self._accel(side, t + i * h, q, v, interaction if i == 0 else None)
            q = q + h * v
        return q, v

    INTEGRATORS = ("rk4", "semi_implicit_euler")

    # ---- what the estimators see ------------------------------------------------------
    @staticmethod
    def _estimate(side: _Side, t: float, q: np.ndarray, v: np.ndarray, u: np.ndarray,
                  control_dt: float) -> None:
        """One estimator sample at control time t: exact (q, u) without a sensor, else the
        sensor's reading, skipped when the sample is dropped."""
        if side.sensor is None:
            side.estimator.step(q, u, control_dt, x_true=v)
            side.dt = control_dt
            return
        dt = side.sensor.read(t, q, v)
        side.dt = math.nan if dt is None else dt
        if dt is not None:
            side.estimator.step(side.sensor.y, u, dt, x_true=v)

    def _channel(self, profile: DelayProfile, initial: np.ndarray, name: str):
        if self.realism is None or self.realism.channel.is_ideal:
            return DelayChannel(profile, initial)
        return PacketChannel(profile, initial, self.realism.channel,
                             stream(self.realism.seed, name))

    # ---- simulation --------------------------------------------------------------------
    ENGINES = ("auto", "compiled", "python")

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
        a 0.125 ms step over 12 s, contact included. ``init_*`` are passed to the estimators' reset
        (e.g. ``{"xh0": [...], "r0": 2.0}``). Logs every ``log_every``-th control step.
        Divergence (non-finite or blown-up state) stops the run and keeps what was computed.
        ``integrator``: "rk4" (default) or "semi_implicit_euler" (4x cheaper per plant step,
        first order). ``engine``: "auto" runs the compiled loop of :mod:`iiobs.lockstep` when it
        supports this run (same results, a fraction of the time) and the Python loop otherwise;
        "compiled" insists on it, "python" never uses it.
        """
        plan = self.plan(duration, control_dt, plant_dt, log_every, integrator)
        start = self.start(plan, q0_master, q0_slave, v0_master, v0_slave, init_master,
                           init_slave)
        return self.run(plan, start, progress, label, engine)

    def run(self, plan: "RunPlan", start, progress: bool = False, label: str = "",
            engine: str = "auto") -> TeleopResult:
        """Run ``plan`` from ``start`` (what :meth:`start` returned); see :meth:`simulate`."""
        if engine not in self.ENGINES:
            raise IiobsError(f"engine must be one of {', '.join(self.ENGINES)}, got {engine!r}")
        if engine != "python":
            from .lockstep import run_planned, unsupported

            why = unsupported(self)
            if why is None:
                return run_planned([self], plan, [start], progress, label)[0]
            if engine == "compiled":
                raise IiobsError(f"engine 'compiled' cannot run this: {why}")
        return self._simulate_python(plan, start, progress, label)

    def plan(self, duration: float, control_dt: float, plant_dt: float | None, log_every: int,
             integrator: str) -> "RunPlan":
        """The checked timing of a run (see :meth:`simulate` for the arguments)."""
        if not (math.isfinite(duration) and duration > 0):
            raise IiobsError(f"duration must be a positive number of seconds, got {duration!r}")
        if not (math.isfinite(control_dt) and 0 < control_dt <= duration):
            raise IiobsError(f"control_dt must be in (0, duration], got {control_dt!r}")
        if plant_dt is None:
            plant_dt = min(control_dt / 2, 5e-4)
        if not (math.isfinite(plant_dt) and 0 < plant_dt <= control_dt):
            raise IiobsError(f"plant_dt must be in (0, control_dt], got {plant_dt!r}")
        if not (isinstance(log_every, int) and log_every >= 1):
            raise IiobsError(f"log_every must be a positive integer, got {log_every!r}")
        if integrator not in self.INTEGRATORS:
            raise IiobsError(f"integrator must be one of {', '.join(self.INTEGRATORS)}, "
                             f"got {integrator!r}")
        substeps = max(1, int(round(control_dt / plant_dt)))
        steps = int(round(duration / control_dt))
        return RunPlan(duration, control_dt, control_dt / substeps, substeps, steps, log_every,
                       integrator)

    def start(self, plan: "RunPlan", q0_master=None, q0_slave=None, v0_master=None,
              v0_slave=None, init_master: dict | None = None,
              init_slave: dict | None = None) -> tuple[np.ndarray, ...]:
        """Checked initial (q_m, q_s, v_m, v_s); makes the sensors and resets the estimators on
        their first readings."""
        n, m, s = self.nv, self.master, self.slave
        qm = check_vector("q0_master", m.robot.q_reference if q0_master is None else q0_master, n).copy()
        qs = check_vector("q0_slave", s.robot.q_reference if q0_slave is None else q0_slave, n).copy()
        vm = check_vector("v0_master", np.zeros(n) if v0_master is None else v0_master, n).copy()
        vs = check_vector("v0_slave", np.zeros(n) if v0_slave is None else v0_slave, n).copy()
        m.dt = s.dt = 0.0
        sensor_spec = None
        if self.realism is not None and not self.realism.sensor.is_ideal:
            sensor_spec = self.realism.sensor
        for side, role, q, v in ((m, "master", qm, vm), (s, "slave", qs, vs)):
            side.sensor = None if sensor_spec is None else JointSensor(
                sensor_spec, n, plan.control_dt, stream(self.realism.seed, f"sensor_{role}"))
            side.y = q if side.sensor is None else side.sensor.start(q, v)
        m.estimator.reset(m.y, **(init_master or {}))
        s.estimator.reset(s.y, **(init_slave or {}))
        return qm, qs, vm, vs

    def _simulate_python(self, plan: "RunPlan", start, progress: bool,
                         label: str) -> TeleopResult:
        advance = self._rk4 if plan.integrator == "rk4" else self._semi_implicit_euler
        control_dt, h, substeps, steps = plan.control_dt, plan.h, plan.substeps, plan.steps
        log_every = plan.log_every
        n, m, s = self.nv, self.master, self.slave
        qm, qs, vm, vs = start
        ch_m = self._channel(self.delay_master, m.y, "channel_master")  # master -> slave, d_m
        ch_s = self._channel(self.delay_slave, s.y, "channel_slave")  # slave -> master, d_s
        log = _Log(plan.n_log, n, residual=self.realism is not None)
        u_m, u_s = np.zeros(n), np.zeros(n)
        diverged = None
        wall_start = time.perf_counter()
        progress = Progress(label, plan.steps) if progress else None
        interrupted = None
        k = 0
        try:
            for k in range(steps + 1):
                t = k * control_dt
                if k > 0:
                    try:
                        self._estimate(m, t, qm, vm, m.u_meas, control_dt)
                        self._estimate(s, t, qs, vs, s.u_meas, control_dt)
                    except IiobsError as exc:
                        diverged = f"t = {t:.4f} s: {exc}"
                        break
                m.y = qm if m.sensor is None else m.sensor.y
                s.y = qs if s.sensor is None else s.sensor.y
                ym, ys = m.y, s.y
                ch_m.send(t, ym)
                ch_s.send(t, ys)
                q_sd = ch_s.receive(t)
                q_md = ch_m.receive(t)
                gm = m.robot.gravity(ym) if self.gravity_compensation else 0.0
                gs = s.robot.gravity(ys) if self.gravity_compensation else 0.0
                pd_torque(m.tau, ym, m.estimator.xh, q_sd, self.p, m.k, gm)
                pd_torque(s.tau, ys, s.estimator.xh, q_md, self.p, s.k, gs)
                tau_h = self._interaction(m, t, qm, vm)
                tau_e = self._interaction(s, t, qs, vs)
                m.interaction, s.interaction = tau_h, tau_e
                contact = self.wall is not None and self.wall.penetration(s.position()) > 0.0
                np.add(m.tau, tau_h if self.measure_interaction else 0.0, out=u_m)
                np.add(s.tau, tau_e if self.measure_interaction else 0.0, out=u_s)
                m.u_meas = u_m if m.sensor is None else m.sensor.torque(u_m)
                s.u_meas = u_s if s.sensor is None else s.sensor.torque(u_s)
                if k % log_every == 0:
                    log.record(self, t, qm, qs, vm, vs, contact, ch_m.last_delay, ch_s.last_delay)
                if k == steps:
                    break
                qm, vm = advance(m, t, qm, vm, h, substeps, tau_h)
                qs, vs = advance(s, t, qs, vs, h, substeps, tau_e)
                diverged = _blown_up(t + control_dt, qm, vm, qs, vs)
                if diverged:
                    break
                if progress is not None:
                    progress.update(k, t)
        except KeyboardInterrupt:
            interrupted = f"t = {k * control_dt:.4f} s"
        wall = time.perf_counter() - wall_start
        if progress is not None:
            progress.done(wall)
        t_arr, series = log.finish()
        info = self.run_info(plan, t_arr, wall, channels_in=(ch_s, ch_m))
        return TeleopResult(t_arr, series, info, diverged=diverged, interrupted=interrupted)

    def run_info(self, plan: "RunPlan", t: np.ndarray, wall: float, channels_in=(None, None),
                 engine: str = "python") -> dict:
        """The ``info`` of a run's result: what was run, on which engine, how long it took
        (wall, s)."""
        m, s = self.master, self.slave
        info = {
            "master": m.robot.name, "slave": s.robot.name, "nv": self.nv,
            "estimator_master": m.estimator.name, "estimator_slave": s.estimator.name,
            "duration": plan.duration, "simulated": float(t[-1]) if t.size else 0.0,
            "control_dt": plan.control_dt, "plant_dt": plan.h, "integrator": plan.integrator,
            "engine": engine, "wall_clock_s": wall,
            "realtime_factor": (float(t[-1]) / wall) if wall > 0 and t.size else None,
            "gains": {"p": self.p.tolist(), "k_master": m.k.tolist(), "k_slave": s.k.tolist()},
            "gain_condition": self.gain_check.as_dict(),
            "dbar_master": self.delay_master.dbar, "dbar_slave": self.delay_slave.dbar,
            "measure_interaction": self.measure_interaction,
            "realism": None if self.realism is None else self.realism.as_dict(),
        }
        if self.realism is not None:
            info["realism_stats"] = {
                role: {"sensor": side.sensor.stats() if side.sensor is not None else None,
                       "channel_in": ch.stats() if isinstance(ch, PacketChannel) else None,
                       "friction": side.friction.as_dict() if side.friction else None}
                for role, side, ch in (("master", m, channels_in[0]),
                                       ("slave", s, channels_in[1]))}
        return info


@dataclass(frozen=True)
class RunPlan:
    """A run's timing: ``steps`` control steps of ``control_dt`` (s), each ``substeps`` plant
    steps of ``h`` (s) with ``integrator``, logging every ``log_every``-th step."""

    duration: float
    control_dt: float
    h: float
    substeps: int
    steps: int
    log_every: int
    integrator: str

    @property
    def n_log(self) -> int:
        return self.steps // self.log_every + 1


class Progress:
    """``label  37% (t = 14.8 s)`` on stderr while a run goes, when stderr is a terminal."""

    def __init__(self, label: str, steps: int) -> None:
        self.label, self.steps = label, max(steps, 1)
        self.tty = sys.stderr.isatty()
        self._last = -1

    def update(self, k: int, t: float) -> None:
        if self.tty and (pct := int(100 * k / self.steps)) != self._last:
            self._last = pct
            print(f"\r{self.label} {pct:3d}% (t = {t:.1f} s)", end="", file=sys.stderr,
                  flush=True)

    def done(self, wall: float) -> None:
        if self.tty:
            print(f"\r{self.label} done in {wall:.1f} s".ljust(50), file=sys.stderr)


def _blown_up(t: float, qm, vm, qs, vs) -> str | None:
    # one reduction per signal on the fast path; "not <=" is also true for NaN
    for name, arr, limit, unit in (("master position", qm, BLOWUP_POSITION, "rad"),
                                   ("master velocity", vm, BLOWUP_VELOCITY, "rad/s"),
                                   ("slave position", qs, BLOWUP_POSITION, "rad"),
                                   ("slave velocity", vs, BLOWUP_VELOCITY, "rad/s")):
        peak = float(np.abs(arr).max())
        if not peak <= limit:
            if not np.all(np.isfinite(arr)):
                return f"t = {t:.4f} s: {name} is not finite"
            return f"t = {t:.4f} s: {name} reached {peak:.3g} {unit} (blow-up)"
    return None


class _Log:
    """Preallocated time series, filled in place (no per-step allocation of containers)."""

    VECTORS = ("q_master", "q_slave", "qd_master", "qd_slave", "xh_master", "xh_slave",
               "tau_master", "tau_slave", "y_master", "y_slave", "u_master", "u_slave")
    SCALARS = ("contact", "delay_master", "delay_slave", "dt_master", "dt_slave", "r_master", "r_slave",
               "sigma_hat_master", "sigma_hat_slave", "kx_master", "kx_slave", "ks_master", "ks_slave",
               "Vo", "V1")

    def __init__(self, size: int, nv: int, residual: bool = False) -> None:
        self.i = 0
        #: also log the torque model residual u_meas - RNEA_model(q, v, a_plant): what a user
        #: of a real arm measures of the model's error (costs one ABA and one RNEA per side)
        self.residual = residual
        self.t = np.zeros(size)
        self.data = {name: np.zeros((size, nv)) for name in self.VECTORS}
        self.data.update({name: np.zeros(size) for name in self.SCALARS})
        self.data["force_human"] = np.zeros((size, 3))
        self.data["force_wall"] = np.zeros((size, 3))
        self.data["ee_slave"] = np.zeros((size, 3))
        self.data["ee_master"] = np.zeros((size, 3))
        if residual:
            self.data["torque_residual_master"] = np.zeros((size, nv))
            self.data["torque_residual_slave"] = np.zeros((size, nv))

    def record(self, tele: Teleoperator, t, qm, qs, vm, vs, contact, dm, ds) -> None:
        i, d = self.i, self.data
        m, s = tele.master, tele.slave
        self.t[i] = t
        d["q_master"][i], d["q_slave"][i] = qm, qs
        d["qd_master"][i], d["qd_slave"][i] = vm, vs
        d["xh_master"][i], d["xh_slave"][i] = m.estimator.xh, s.estimator.xh
        d["tau_master"][i], d["tau_slave"][i] = m.tau, s.tau
        d["y_master"][i], d["y_slave"][i] = m.y, s.y
        d["u_master"][i], d["u_slave"][i] = m.u_meas, s.u_meas
        d["dt_master"][i], d["dt_slave"][i] = m.dt, s.dt
        d["force_human"][i], d["force_wall"][i] = m.force, s.force
        d["ee_master"][i] = m.position() if tele.human is not None else m.place(qm)
        d["ee_slave"][i] = s.position() if tele.wall is not None else s.place(qs)
        d["contact"][i] = float(contact)
        d["delay_master"][i], d["delay_slave"][i] = dm, ds
        vo, kinetic = 0.0, 0.0
        for side, q, v, tag in ((m, qm, vm, "master"), (s, qs, vs, "slave")):
            est = side.estimator
            M = side.plant.mass_matrix(q)
            if self.residual:
                a = side.plant.forward_dynamics(q, v, side.applied_torque(side.interaction, v))
                d[f"torque_residual_{tag}"][i] = side.u_meas - side.robot.inverse_dynamics(q, v, a)
            kinetic += 0.5 * float(v @ M @ v)
            d[f"r_{tag}"][i] = getattr(est, "r", math.nan)
            d[f"sigma_hat_{tag}"][i] = getattr(est, "sigma_hat", math.nan)
            d[f"kx_{tag}"][i] = getattr(est, "kx", math.nan)
            d[f"ks_{tag}"][i] = getattr(est, "ks", math.nan)
            vo += est.lyapunov(v, M) if hasattr(est, "lyapunov") else math.nan
        d["Vo"][i] = vo
        dq = qm - qs
        d["V1"][i] = kinetic + 0.5 * float(dq @ (tele.p * dq))
        self.i += 1

    def finish(self) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        return self.t[: self.i], {k: v[: self.i] for k, v in self.data.items()}
