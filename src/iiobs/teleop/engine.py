"""The engine: one door for every run. :func:`run_batch` runs any set of prepared runs
(:class:`PreparedRun`: a :class:`~iiobs.teleop.coupler.Teleoperator`, its timing and its start)
through a driver, and gives each its result: series, :class:`~iiobs.teleop.result.RunInfo`
and metrics, all computed here.

Every run is one C++ ``Run`` (iiobs/native/run.cpp) holding its plants, sensors, channels,
built-in estimators and log; its control step is written once, there. The *compiled* driver
advances any number of runs through a chunk of control steps in one call; the *Python* driver
steps them from Python, calling the same three parts of the step (sense, estimate, act) and
running in between the estimators only Python can run: classes written by a user against the
:class:`~iiobs.estimators.VelocityEstimator` protocol. :func:`driver_for` decides, and says why.
:class:`EngineRun` is one run's engine objects, which a live side (:mod:`iiobs.live.side`)
steps on the wall clock.

Everything random is drawn here, per chunk of :data:`CHUNK` steps, from each run's own seeded
streams (the sensors', the channels'), and handed to the run: both drivers consume the same
numbers, and a run's result does not depend on which others share its call.
"""

from __future__ import annotations

import ctypes
import math
import os
import time
import warnings
from collections.abc import Callable, Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from ..errors import ConfigError, DivergedError, DivergedWarning, EngineError
from ..estimators import (
    FrictionCompensated,
    NativeEstimator,
    builtin,
    guard_report,
    guard_run,
)
from ..native import Native, OwnHandle, library
from ..native.layout import LogLayout, codes
from ..progress import Progress
from ..realism import JointSensor, stream
from ..realism.config import BLOCK
from .channel import PacketChannel, make_channel
from .environment import Wall
from .metrics import RunningMetrics
from .result import RunInfo, RunPlan, Start, StoredResult, TeleopResult

if TYPE_CHECKING:  # annotations only: the coupler builds what this runs, and imports it
    from .coupler import Teleoperator
    from .coupling import Registration

#: Control steps per chunk: random numbers are drawn (a block per chunk), progress shown and
#: Ctrl-C handled between chunks.
CHUNK = BLOCK
#: Who steps a run: "auto" (the compiled driver when it can), "compiled" or "python".
DRIVERS = ("auto", "compiled", "python")
#: What :func:`run_batch` does with a run that diverged: warn, raise its DivergedError, or
#: return its result quietly (for a caller that reports it itself).
DIVERGED = ("warn", "raise", "return")
#: Velocities (rad/s) or positions (rad) beyond these mean the loop has blown up.
BLOWUP_VELOCITY = 1e3
BLOWUP_POSITION = 1e3
#: The logs of one call of the engine stay under this many bytes: a larger group of runs is
#: split into several calls.
BATCH_LOG_BYTES = 1 << 29

ROLES = ("master", "slave")


class LogSink(Protocol):
    """Where a run's log goes as it runs, instead of memory (:class:`iiobs.outputs.runlog.RunLog`
    writes it to disk): the rows of each chunk as the engine logs them, then the stored log."""

    def append(self, t: np.ndarray, table: np.ndarray) -> None:
        """The next rows: times ``t`` (s) and the table (rows x the LogLayout's width)."""

    def close(self) -> None:
        """The run is over (done, diverged, interrupted): write what is left."""

    def stored(self) -> tuple[Callable[[], np.ndarray], Mapping[str, np.ndarray]]:
        """The times as stored (a function that reads them from where they went) and the
        series."""
        ...


def native_estimator(estimator) -> Native | None:
    """The engine's component of a built-in estimator; None for a class of your own."""
    est = builtin(estimator)
    return None if est is None else est.native


def driver_for(tele: Teleoperator) -> tuple[str, str | None]:
    """("compiled", None), or ("python", why): the driver a run needs."""
    for side in tele.sides:
        if native_estimator(side.estimator) is None:
            return "python", (
                f"the {side.role}'s estimator ({type(side.estimator).__name__}) is a Python class"
            )
    return "compiled", None


@dataclass
class PreparedRun:
    """One run, checked, not yet run (:meth:`Teleoperator.prepare
    <iiobs.teleop.coupler.Teleoperator.prepare>`, or a scenario's
    :func:`~iiobs.scenario.prepare_run`): the Teleoperator, the timing, the start, a label for
    progress, and ``about``: what the run is, for its :class:`RunInfo` (a scenario's run:
    ``scenario``, ``feedback``, ``bounds_master``, ``bounds_slave``); ``registration``: a task
    coupling's map between the workspaces, for this start (None: a joint coupling)."""

    tele: Teleoperator
    plan: RunPlan
    start: Start
    label: str = ""
    about: dict[str, Any] = field(default_factory=dict)
    registration: Registration | None = None

    @property
    def initial(self) -> dict:
        """Deprecated: the start as :meth:`Teleoperator.start`'s keyword arguments."""
        warnings.warn(
            "PreparedRun.initial is now .start (a Start)", DeprecationWarning, stacklevel=2
        )
        st = self.start
        return {
            "q0_master": st.q_master,
            "q0_slave": st.q_slave,
            "v0_master": st.v_master,
            "v0_slave": st.v_slave,
            "init_master": st.init_master,
            "init_slave": st.init_slave,
        }


def coupling_info(run: PreparedRun) -> dict | None:
    """A task coupling's record (its scales, registration and gains; None: a joint one)."""
    if run.tele.task is None:
        return None
    assert run.registration is not None
    return run.tele.task.info(run.registration)


def run_info(run: PreparedRun, t: np.ndarray, wall: float, driver: str, **extra) -> RunInfo:
    """A run's :class:`RunInfo`: what ``run`` is, ``t`` the times it logged, ``wall`` the
    seconds it took, stepped by ``driver``; ``extra``: the fields that depend on how it ran
    (``batch``, ``realism_stats``, ``live``)."""
    tele, plan = run.tele, run.plan
    m, s = tele.master, tele.slave
    simulated = float(t[-1]) if t.size else 0.0
    coupling = coupling_info(run)
    nv_slave = None if coupling is None else tele.nv_slave
    gains = (
        {"p": tele.p.tolist(), "k_master": m.k.tolist(), "k_slave": s.k.tolist()}
        if tele.task is None
        else tele.task.gains.as_dict()
    )
    return RunInfo(
        master=m.robot.name,
        slave=s.robot.name,
        nv=tele.nv,
        estimator_master=m.estimator.name,
        estimator_slave=s.estimator.name,
        duration=plan.duration,
        simulated=simulated,
        control_dt=plan.control_dt,
        plant_dt=plan.h,
        integrator=plan.integrator,
        driver=driver,
        wall_s=wall,
        realtime_factor=(simulated / wall) if wall > 0 and t.size else None,
        gains=gains,
        gain_condition=tele.gain_check.as_dict(),
        dbar_master=tele.delay_master.dbar,
        dbar_slave=tele.delay_slave.dbar,
        measure_interaction=tele.measure_interaction,
        realism=None if tele.realism is None else tele.realism.as_dict(),
        nv_slave=nv_slave,
        coupling=coupling,
        saturate=True if tele.saturate else None,
        **extra,
        **run.about,
    )


class EngineRun:
    """One run's engine objects: the C++ run with its sensors and channels, and the views the
    drivers read."""

    def __init__(self, prepared: PreparedRun, sink: LogSink | None = None) -> None:
        self.prepared, self.sink = prepared, sink
        self.tele, self.plan, self.start_state = prepared.tele, prepared.plan, prepared.start
        tele, plan, start = self.tele, self.plan, self.start_state
        n = tele.nv
        self.lib = library()
        self.codes = codes()
        run = self.native = Native("run", n, tele.nv_slave)
        run.set(
            steps=plan.steps,
            dt=plan.control_dt,
            h=plan.h,
            substeps=plan.substeps,
            rk4=float(plan.integrator == "rk4"),
            log_every=plan.log_every,
            gravity_compensation=float(tele.gravity_compensation),
            measure_interaction=float(tele.measure_interaction),
            residual=float(tele.realism is not None),
            blowup_position=BLOWUP_POSITION,
            blowup_velocity=BLOWUP_VELOCITY,
            p=tele.p,
            log_rows=CHUNK,  # drained after each chunk (drain)
        )
        realism = tele.realism
        seed = realism.seed if realism is not None else 0
        channel_spec = None if realism is None else realism.channel
        self.sensors: list[JointSensor | None] = []
        self.channels = []
        self.external = []
        self.guards = []  # the engine's guard on a Python estimator, per side (or None)
        q0 = (start.q_master, start.q_slave)
        v0 = (start.v_master, start.v_slave)
        profiles = (tele.delay_master, tele.delay_slave)
        self.coupling = self._coupling(prepared)
        self._attach("coupling", self.coupling)
        width = None if self.coupling is None else int(self.coupling.get("orientation")) * 4 + 3
        self._handles = []  # the run's own copies of the models: runs may step in parallel
        for s, side in enumerate(tele.sides):
            role = side.role
            robot, plant = OwnHandle(side.robot.model), OwnHandle(side.plant.model)
            self._handles += [robot, plant]
            self.lib.run_handles(run.ptr, s, robot.value, plant.value)
            force = tele.human if s == 0 else tele.wall
            kind = self.codes.interaction[
                "NONE" if force is None else ("HUMAN" if s == 0 else "WALL")
            ]
            run.set(
                **{
                    f"k_{role}": side.k,
                    f"q_{role}": q0[s],
                    f"v_{role}": v0[s],
                    f"interaction_{role}": kind,
                    f"frame_{role}": side.frame_id,
                }
            )
            if tele.saturate:
                run.set(**{f"limit_{role}": side.robot.effort_limits})
            if isinstance(force, Wall):
                run.set(
                    **{
                        f"point_{role}": force.point,
                        f"normal_{role}": force.normal,
                        f"stiffness_{role}": force.stiffness,
                        f"damping_{role}": force.damping,
                    }
                )
            self.guards.append(guard_run(side.estimator, side.robot))
            est = native_estimator(side.estimator)
            self.external.append(est is None)
            guard = self.guards[-1]
            self._attach(f"estimator_{role}", guard.native if guard is not None else est)
            sensor_spec = None if realism is None else realism.sensor_of(role)
            sensor = (
                None
                if sensor_spec is None or sensor_spec.is_ideal
                else JointSensor(
                    sensor_spec, side.robot.nv, plan.control_dt, stream(seed, f"sensor_{role}")
                )
            )
            self.sensors.append(sensor)
            self._attach(f"sensor_{role}", None if sensor is None else sensor.native)
            self._attach(
                f"friction_{role}", None if side.friction is None else side.friction.native
            )
            channel = make_channel(
                profiles[s],
                q0[s] if width is None else np.zeros(width),
                channel_spec,
                None
                if channel_spec is None or channel_spec.is_ideal
                else stream(seed, f"channel_{role}"),
            )
            self.channels.append(channel)
            self._attach(f"channel_{role}", channel.native)
        if self.lib.run_prepare(run.ptr):
            raise EngineError(f"engine: {self.lib.text(self.lib.run_ready, run.ptr)}")
        self.lib.run_rows(run.ptr, CHUNK)
        self.status = run.view("status")
        self.log = layout_of(tele)
        self._logged, self._table = run.view("logged"), run.view("log")
        self.rows_done = 0  # rows drained
        # a run without a sink keeps its log in memory, given room when it first logs (a live
        # side's run is handed its sink, stream, just before)
        self.memory: np.ndarray | None = None
        self.metrics = RunningMetrics(coupling=coupling_info(prepared))
        # fixed-size state: these views stay valid for the run's life
        self._views = {
            (name, s): run.view(f"{name}_{role}")
            for s, role in enumerate(ROLES)
            for name in ("y", "u_meas", "v", "q", "dt_told", "xh_external", "msg")
        }
        self.diverged_in_python: DivergedError | None = None
        self.live_side = -1

    @staticmethod
    def _coupling(prepared: PreparedRun) -> Native | None:
        """The engine's task coupling of a run (None: joint-space P+d)."""
        tele = prepared.tele
        if tele.task is None:
            return None
        reg = prepared.registration
        assert reg is not None
        coupling = Native("task_coupling", tele.nv, tele.nv_slave)
        coupling.set(
            scale=reg.scale,
            orientation=float(tele.task.coupling.orientation),
            offset=reg.offset,
            rotation=reg.rotation.ravel(),
            align=reg.align.ravel(),
        )
        # V1 in the master's energy: the slave's kinetic energy weighs force_scale / S
        weights = {"master": 1.0, "slave": tele.task.coupling.force_scale / reg.scale}
        q_rest = {"master": prepared.start.q_master, "slave": prepared.start.q_slave}
        side_index = {"master": 0, "slave": 1}
        for side in tele.sides:
            role, gains = side.role, tele.task.sides[side.role]
            coupling.set(
                **{
                    f"frame_{role}": side.frame_id,
                    f"kp_{role}": gains["kp"],
                    f"ko_{role}": gains["ko"],
                    f"dp_{role}": gains["dp"],
                    f"do_{role}": gains["do"],
                    f"k_{role}": gains["k"],
                    f"weight_{role}": weights[role],
                    f"force_limit_{role}": tele.force_limits[side_index[role]] or 0.0,
                }
            )
            if gains["null_k"] is not None:
                coupling.set(
                    **{
                        f"null_k_{role}": gains["null_k"],
                        f"null_d_{role}": gains["null_d"],
                        f"q_rest_{role}": q_rest[role],
                    }
                )
        return coupling

    def _attach(self, slot: str, component: Native | None) -> None:
        if self.lib.run_attach(
            self.native.ptr, slot.encode(), None if component is None else component.ptr
        ):
            raise EngineError(f"engine: cannot attach {slot}")

    def side_view(self, name: str, s: int) -> np.ndarray:
        return self._views[name, s]

    # ---- per chunk ---------------------------------------------------------------------
    def fill(self, k0: int, k1: int) -> None:
        """The random numbers, delays and human forces of control steps k0 <= k < k1."""
        plan, tele = self.plan, self.tele
        ts = np.arange(k0, k1) * plan.control_dt
        for channel in self.channels:
            channel.fill(ts)
        for sensor in self.sensors:
            if sensor is not None:
                sensor.fill()
        if tele.human is not None:
            times = np.empty((k1 - k0) * plan.substeps * 3)
            self.lib.run_stage_times(self.native.ptr, k0, k1, times.ctypes.data)
            self.native.view("human_master")[: times.size * 3] = tele.human.forces(times).ravel()
        self.native.set(chunk_start=k0)

    def begin(self) -> None:
        """The first readings, and each estimator reset on its own."""
        self.fill(0, min(CHUNK, self.plan.steps + 1))
        self.lib.run_start(self.native.ptr)
        for s, side in enumerate(self.tele.sides):
            init = self.start_state.init_master if s == 0 else self.start_state.init_slave
            side.estimator.reset(self.side_view("y", s).copy(), **init)
            guard = self.guards[s]
            if guard is not None:
                guard.reset(self.side_view("y", s).copy(), init.get("xh0"))

    @property
    def running(self) -> bool:
        return self.status[0] == self.codes.run["RUNNING"] and self.diverged_in_python is None

    def stream(self, sink: LogSink) -> None:
        """Send the log to ``sink`` from now on (before the run logs: a live side's file)."""
        assert self.rows_done == 0 and self._logged[0] == 0
        self.sink = sink

    def drain(self) -> None:
        """The rows logged since the last drain: into the metrics (both sides run here) and
        the sink (or memory); the engine's log emptied for the next chunk."""
        rows = int(self._logged[0])
        if rows == 0:
            return
        width = self.log.width
        table = self._table[: rows * width].reshape(rows, width)
        plan = self.plan
        t = (self.rows_done + np.arange(rows)) * plan.log_every * plan.control_dt
        if self.live_side < 0:
            self.metrics.add(t, self.log.split(table))
        if self.sink is None:
            if self.memory is None:
                self.memory = np.empty((plan.n_log, width))
            self.memory[self.rows_done : self.rows_done + rows] = table
        else:
            self.sink.append(t, table)
        self.rows_done += rows
        self._logged[0] = 0

    def row_buffers(self) -> dict[str, np.ndarray]:
        """Views of every buffer :meth:`fill` writes, one row per control step of a chunk,
        by name: ``human``, ``sensor_ROLE.NAME``, ``channel_ROLE.NAME`` (the channel carrying
        ROLE's readings)."""
        views = {"human": self.native.view("human_master")}
        for role, sensor, channel in zip(ROLES, self.sensors, self.channels):
            if sensor is not None:
                for name in ("pos_noise", "tau_noise", "delta", "event"):
                    views[f"sensor_{role}.{name}"] = sensor.native.view(name)
            packet = isinstance(channel, PacketChannel)
            for name in ("delay", "loss_u", "jitter_u") if packet else ("delay",):
                views[f"channel_{role}.{name}"] = channel.native.view(name)
        return views

    def python_step(self, k: int, sides: tuple[int, ...] = (0, 1)) -> None:
        """Control step k, the Python estimators stepped in Python (of ``sides``: a live
        process runs one)."""
        lib, ptr = self.lib, self.native.ptr
        lib.run_sense(ptr, k)
        for s, side in enumerate(self.tele.sides):
            if s not in sides:
                continue
            if not self.external[s]:
                lib.run_estimate(ptr, k, s)
                continue
            dt = float(self.side_view("dt_told", s)[0])
            if k == 0 or math.isnan(dt) or self.status[0] != self.codes.run["RUNNING"]:
                continue
            try:
                xh = side.estimator.step(
                    self.side_view("y", s).copy(),
                    self.side_view("u_meas", s).copy(),
                    dt,
                    x_true=self.side_view("v", s).copy(),
                )
            except DivergedError as exc:
                self.diverged_in_python = DivergedError(
                    f"t = {k * self.plan.control_dt:.4f} s: {exc}",
                    k * self.plan.control_dt,
                    side.role,
                    exc.joint,
                    exc.quantity,
                )
                return
            guard = self.guards[s]
            if guard is None:
                self.side_view("xh_external", s)[:] = xh
                continue
            guard.feed(xh)
            lib.run_estimate(ptr, k, s)
            fallback = guard.reset_asked()
            if fallback is not None:
                side.estimator.reset(self.side_view("y", s).copy(), xh0=fallback)
        lib.run_act(ptr, k)

    # ---- one side of a live run (iiobs.live.side) ---------------------------------------
    def run_side(self, s: int, operated: bool = False) -> None:
        """Step side ``s`` only, the other a peer process whose readings come in through
        :meth:`feed`; ``operated``: the master's force comes from :meth:`hold_force` (an
        operator's stream) rather than the scenario's human."""
        self.native.set(live_side=s)
        self.live_side = s
        if operated:
            self.native.set(interaction_master=self.codes.interaction["HUMAN"])

    def step(self, k: int) -> None:
        """Control step k of the side this run steps (see :meth:`run_side`)."""
        if self.external[self.live_side]:
            self.python_step(k, (self.live_side,))
        else:
            self.lib.run_step(self.native.ptr, k)
        if self._logged[0] >= CHUNK:
            self.drain()

    def feed(self, seq: int, y: np.ndarray, delay: float, loss_u: float, jitter_u: float) -> bool:
        """The peer's reading of its control step ``seq``, as it came over the network, into
        this side's incoming channel at that step's time, with the delay and draws the
        simulator gives it there. False: the channel refused it (an ideal channel whose
        receiver has moved past every sample it could sit between)."""
        channel = self.channels[1 - self.live_side]
        return channel.deliver(seq * self.plan.control_dt, y, delay, loss_u, jitter_u)

    def hold_force(self, k: int, force: np.ndarray) -> None:
        """The master's force (N, world) over control step ``k`` (of the chunk filled last)."""
        f = np.ascontiguousarray(force, float)
        row = k - int(self.native.get("chunk_start"))
        self.lib.run_hold_force(self.native.ptr, 0, row, f.ctypes.data)

    def enter_safe_state(self, mode: str) -> None:
        """Stop using the peer's readings: ``hold`` (P+d toward this side's reading now, with
        its damping and gravity compensation) or ``zero`` (no torque)."""
        sent = self.side_view("msg", self.live_side)
        self.native.set(safe_mode=self.codes.safe[mode.upper()], hold=sent.copy())

    @property
    def done(self) -> bool:
        """The run has logged its last step."""
        return self.status[0] == self.codes.run["DONE"]

    # ---- the result --------------------------------------------------------------------
    def result(self, wall: float, driver: str, interrupted: bool, batch: int) -> TeleopResult:
        """What the run logged, its info and (both sides run here) its metrics: ``wall`` the
        seconds it took, stepped by ``driver``, ``interrupted`` by Ctrl-C (then stopped at its
        last logged sample), in a call of the engine with ``batch`` runs."""
        tele, plan = self.tele, self.plan
        self.drain()
        series: Mapping[str, np.ndarray]
        times: Callable[[], np.ndarray]
        if self.sink is None:
            kept = np.empty((0, self.log.width)) if self.memory is None else self.memory
            series = self.log.split(kept[: self.rows_done])
            t = np.arange(self.rows_done) * plan.log_every * plan.control_dt
            times = lambda: t  # noqa: E731
        else:
            self.sink.close()
            times, series = self.sink.stored()  # read when asked for: not kept
        # the last time as the whole run's times would hold it, without making them
        last = (
            np.arange(max(self.rows_done - 1, 0), self.rows_done) * plan.log_every * plan.control_dt
        )
        extra: dict[str, Any] = {"batch": {"runs": batch} if batch > 1 else None}
        extra["guard"] = {
            side.role: guard_report(side.estimator) if guard is None else guard.guard_report()
            for side, guard in zip(tele.sides, self.guards)
        }
        if tele.realism is not None:
            extra["realism_stats"] = {
                side.role: {
                    "sensor": _stats(self.sensors[s]),
                    "channel_in": _stats(self.channels[1 - s]),
                    "friction": side.friction.as_dict() if side.friction else None,
                }
                for s, side in enumerate(tele.sides)
            }
        stopped = None
        if interrupted and self.running:
            # where the series end: a chunk under way when Ctrl-C came was finished
            ends = times()
            stopped = f"t = {ends[-1] if ends.size else 0.0:.4f} s"
        info = run_info(self.prepared, last, wall, driver, **extra)
        ended = {"divergence": self.divergence(), "interrupted": stopped}
        result: TeleopResult
        if self.sink is None:
            result = TeleopResult(times(), dict(series), info, **ended)  # type: ignore[arg-type]
        else:  # a stored log's series and times are read when asked for
            result = StoredResult(times, series, info, **ended)  # type: ignore[arg-type]
        if self.live_side < 0:  # one side's log has the other's columns empty: no metrics
            result.metrics = self.metrics.finish(result.info, result.diverged, result.interrupted)
        return result

    def divergence(self) -> DivergedError | None:
        if self.diverged_in_python is not None:
            return self.diverged_in_python
        code, step, s, joint, detail = (int(x) for x in self.status)
        t = step * self.plan.control_dt
        side = self.tele.sides[s]
        run_code = self.codes.run
        if code == run_code["CHANNEL_BACKWARDS"]:
            profile = (self.tele.delay_master, self.tele.delay_slave)[s]
            raise ConfigError(f"{profile.describe()}: t - d(t) went back in time at t = {t} s")
        if code == run_code["ESTIMATOR_FAILED"]:  # only a built-in fails inside the engine
            est = side.estimator
            inner = est.inner if isinstance(est, FrictionCompensated) else est
            assert isinstance(inner, NativeEstimator)
            message = inner.failure_message(
                detail, self.side_view("y", s), float(self.side_view("dt_told", s)[0])
            )
            return DivergedError(
                f"t = {t:.4f} s: {message}", t, side.role, None if joint < 0 else joint, est.name
            )
        if code == run_code["BLOWN_UP"]:
            position = detail == self.codes.blown["POSITION"]
            x = self.side_view("q" if position else "v", s)
            what, unit = ("position", "rad") if position else ("velocity", "rad/s")
            name = side.robot.joint_names[joint]
            if not np.all(np.isfinite(x)):
                text = f"{side.role} {what} is not finite (joint {name})"
            else:
                text = (
                    f"{side.role} {what} reached {float(np.abs(x).max()):.3g} {unit} at joint "
                    f"{name} (blow-up)"
                )
            return DivergedError(f"t = {t:.4f} s: {text}", t, side.role, joint, what)
        return None


def _stats(part) -> dict | None:
    """A sensor's or a packet channel's statistics; None for an ideal one."""
    return part.stats() if isinstance(part, (JointSensor, PacketChannel)) else None


def layout_of(tele: Teleoperator) -> LogLayout:
    """The log of a Teleoperator's runs."""
    limits = tele.saturate or any(x is not None for x in tele.force_limits)
    return LogLayout(
        tele.nv, tele.realism is not None, tele.nv_slave, tele.task is not None, limits
    )


def coupling_of(prepared: PreparedRun) -> Native | None:
    """The engine's task coupling of a run (None: joint-space P+d)."""
    return EngineRun._coupling(prepared)


def log_bytes(plan: RunPlan, nv: int) -> int:
    """Bytes of one run's log at most (every group's columns, both arms of ``nv`` joints)."""
    return plan.n_log * 8 * LogLayout(nv, True, nv, True, True).width


def run_batch(
    runs: list[PreparedRun],
    driver: str = "auto",
    progress: bool = False,
    diverged: str = "warn",
    sinks: list[LogSink | None] | None = None,
) -> list[TeleopResult]:
    """Run ``runs`` and give their results, in order, each with its info and metrics. Runs of
    one timing share calls of the engine (each with the result it gets alone; a group whose
    logs would pass :data:`BATCH_LOG_BYTES` is split). ``driver``: "auto" (the compiled
    driver for every run it can run, the Python driver for the others), "compiled" (refused,
    saying why, for a run that needs Python) or "python" (every run stepped from Python).
    ``diverged``: what to do with a run that diverged (:data:`DIVERGED`). ``sinks``: per run,
    where its log goes as it runs (None: memory); a streamed run's series are read from it.
    Its metrics are computed as it runs, and do not need the series."""
    if driver not in DRIVERS:
        raise ConfigError(f"driver must be one of {', '.join(DRIVERS)}, got {driver!r}")
    if diverged not in DIVERGED:
        raise ConfigError(f"diverged must be one of {', '.join(DIVERGED)}, got {diverged!r}")
    sinks = sinks if sinks is not None else [None] * len(runs)
    if len(sinks) != len(runs):
        raise ConfigError(f"{len(runs)} runs but {len(sinks)} log sinks")
    drivers = []
    for run in runs:
        needed, why = driver_for(run.tele)
        if driver == "compiled" and why is not None:
            raise ConfigError(f"driver 'compiled' cannot run this: {why}")
        drivers.append("python" if driver == "python" else needed)
    results: list[TeleopResult | None] = [None] * len(runs)
    groups: dict[RunPlan, list[int]] = {}
    for i, run in enumerate(runs):
        groups.setdefault(run.plan, []).append(i)
    for plan, members in groups.items():
        nv = max(max(runs[i].tele.nv, runs[i].tele.nv_slave) for i in members)
        size = max(1, BATCH_LOG_BYTES // log_bytes(plan, nv))
        for first in range(0, len(members), size):
            batch = members[first : first + size]
            label = runs[batch[0]].label if len(batch) == 1 else f"{len(batch)} runs"
            done = _run_together(
                [runs[i] for i in batch],
                [drivers[i] for i in batch],
                progress,
                label,
                [sinks[i] for i in batch],
            )
            for i, result in zip(batch, done):
                results[i] = result
    out = [r for r in results if r is not None]
    assert len(out) == len(runs)  # every group ran
    for run, result in zip(runs, out):
        if result.divergence is not None and diverged == "raise":
            raise result.divergence
        if result.divergence is not None and diverged == "warn":
            warnings.warn(
                f"{run.label or 'the run'} diverged ({result.diverged}): its series stop "
                "there (result.divergence)",
                DivergedWarning,
                stacklevel=3,
            )
    return out


def _run_together(
    runs: list[PreparedRun],
    drivers: list[str],
    progress: bool,
    label: str,
    sinks: list[LogSink | None],
) -> list[TeleopResult]:
    """One call of the engine: ``runs`` of one timing, each with its driver and sink."""
    plan = runs[0].plan
    engine_runs = [EngineRun(run, sink) for run, sink in zip(runs, sinks)]
    for run in engine_runs:
        run.begin()
    compiled = [r for r, d in zip(engine_runs, drivers) if d == "compiled"]
    stepped = [r for r, d in zip(engine_runs, drivers) if d == "python"]
    lib = library()
    # the compiled runs in one group per core, each advanced by a thread (ctypes releases the
    # GIL; every run has its own models)
    threads = max(1, min(len(compiled), os.cpu_count() or 1))
    groups = [compiled[i::threads] for i in range(threads)] if compiled else []
    pointers = [(ctypes.c_void_p * len(g))(*(r.native.ptr for r in g)) for g in groups]
    pool = ThreadPoolExecutor(threads) if threads > 1 else None

    def advance(k0: int, k1: int) -> None:
        if pool is None:
            for group, ptrs in zip(groups, pointers):
                lib.runs_advance(ptrs, len(group), k0, k1)
            return
        done = [
            pool.submit(lib.runs_advance, ptrs, len(group), k0, k1)
            for group, ptrs in zip(groups, pointers)
        ]
        for future in done:
            future.result()

    meter = Progress(label or "run", plan.steps, enabled=progress)
    interrupted = False
    started = time.perf_counter()
    k0 = 0
    try:
        while k0 <= plan.steps:
            k1 = min(k0 + CHUNK, plan.steps + 1)
            if k0 > 0:
                for run in engine_runs:
                    if run.running:
                        run.fill(k0, k1)
            advance(k0, k1)
            for run in stepped:
                for k in range(k0, k1):
                    if not run.running:
                        break
                    run.python_step(k)
            for run in engine_runs:
                run.drain()
            k0 = k1
            meter.update(k0 - 1, f"t = {(k0 - 1) * plan.control_dt:.1f} s")
            if not any(run.running for run in engine_runs):
                break
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if pool is not None:
            pool.shutdown(wait=True)
    wall = time.perf_counter() - started
    meter.done()
    return [
        run.result(wall / len(engine_runs), driver, interrupted, len(engine_runs))
        for run, driver in zip(engine_runs, drivers)
    ]


def simulate_batch(
    teles: list[Teleoperator],
    duration: float,
    control_dt: float = 1e-3,
    plant_dt: float | None = None,
    initial: list[dict] | None = None,
    log_every: int = 1,
    integrator: str = "rk4",
    progress: bool = False,
    diverged: str = "warn",
) -> list[TeleopResult]:
    """Run several Teleoperators (any arms) with the timing of :meth:`Teleoperator.simulate`
    (same arguments) in one call of the engine; ``initial``: per run, the keyword arguments of
    its start (``q0_master``, ``v0_slave``, ``init_master``, ...). Each result is the one
    ``simulate`` gives that run alone."""
    initial = initial if initial is not None else [{}] * len(teles)
    if len(initial) != len(teles):
        raise ConfigError(f"{len(teles)} runs but {len(initial)} initial states")
    runs = [
        tele.prepare(
            duration, control_dt, plant_dt, log_every=log_every, integrator=integrator, **init
        )
        for tele, init in zip(teles, initial)
    ]
    return run_batch(runs, "auto", progress, diverged)


def simulate(
    teles: list[Teleoperator],
    plan: RunPlan,
    starts: list[Start],
    progress: bool = False,
    label: str = "",
    engine: str = "auto",
) -> list[TeleopResult]:
    """Deprecated: :func:`run_batch` of ``PreparedRun(tele, plan, start)``."""
    warnings.warn(
        "iiobs.teleop.engine.simulate is now run_batch(runs, driver=...)",
        DeprecationWarning,
        stacklevel=2,
    )
    if len(starts) != len(teles):
        raise ConfigError(f"{len(teles)} runs but {len(starts)} initial states")
    runs = [PreparedRun(tele, plan, start, label) for tele, start in zip(teles, starts)]
    return run_batch(runs, engine, progress, "return")
