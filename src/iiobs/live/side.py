"""One side of a live run (``iiobs serve master|slave``): its arm's plant, sensor, estimator
and P+d controller in the engine, stepped at the control rate on the wall clock, exchanging
STATE datagrams with the peer process.

The side builds the same engine run as the simulator (both arms, both channels, every random
number drawn from the same seeded streams), then steps only its own arm (the run's
``live_side``). The peer's readings come from the network: each STATE is sent into this
side's incoming channel at its send step's scenario time, with the delay, loss and jitter the
simulator would give it there, so that the channel holds it until its send time plus the
scenario's delay. When the network is faster than the scenario's delay, the live run is the
simulated run; where a packet physically arrives after the step that would have used it, it is
counted as *late* and its step-difference logged.

Every datagram is numbered and, with a key, authenticated (:mod:`.link`, :mod:`.auth`); a peer
silent, or its samples stale, beyond the watchdogs' limits (:mod:`.watchdog`) puts this side in
its safe state; what the side records, and writes as it runs, is :mod:`.sidelog`'s. Its memory
does not grow with the run's length: the tables it steps on are drawn a few chunks ahead
(:mod:`.tables`), its logs written a chunk at a time.
"""

from __future__ import annotations

import gc
import ipaddress
import math
import resource
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..logs.store import SUFFIX, Background, RunLog
from ..teleop.engine import CHUNK, EngineRun, PreparedRun
from .auth import SessionKeys
from .clock import ClockOffset, Pacer
from .handshake import master_start, new_session, slave_start
from .link import Link, address
from .options import ROLES, LiveOptions
from .packet import FAULT, MASTER, OPERATOR_ROLE, SLAVE, Kind, Packet, StateLayout, StateWriter
from .realtime import Realtime, core_of
from .realtime import enter as enter_realtime
from .realtime import leave as leave_realtime
from .sidelog import SideLog, timing_stem
from .tables import SideTables
from .watchdog import Watchdog

#: STATE copies a side sends to ``--monitor`` per second (the live view's input).
MONITOR_HZ = 50.0
#: How long a side that finished listens for its peer's last datagrams (ns).
LINGER_NS = 100_000_000
#: The interpreter's switch interval in the paced loop (s): the thread drawing the tables
#: ahead gives the loop the GIL within this, not Python's default 5 ms.
SWITCH_INTERVAL_S = 1e-4


@dataclass
class SideOutcome:
    """How a side's run ended: ``code`` 0 done, 1 diverged, 3 peer lost, 130 interrupted;
    ``message`` the one line saying so; ``files`` what it wrote."""

    code: int
    message: str
    files: list[Path] = field(default_factory=list)


class LiveSide:
    """One side's engine run, its tables drawn a few chunks ahead, and the loop."""

    def __init__(self, prepared: PreparedRun, options: LiveOptions) -> None:
        self.prepared, self.options = prepared, options
        plan = prepared.plan
        self.s = s = options.side
        self.plan = plan
        self.run = run = EngineRun(prepared)
        run.run_side(s, operated=options.operator_port is not None)
        run.begin()
        self.tables = SideTables(prepared, run, s, options.stale)
        #: a STATE's payload: what the peer's coupling needs (joint positions, or the pose)
        joints = self.run.side_view("y", s).size
        self.layout = StateLayout(joints, 0 if self.run.coupling is None else self.reading.size)
        self.n = self.layout.size

    def begin_step(self, k: int) -> None:
        """The random numbers, delays and human forces of control step k in the engine."""
        if k % CHUNK == 0:
            self.tables.enter(k // CHUNK)

    def take(self, seq: int, y: np.ndarray) -> bool:
        """The peer's reading of its step ``seq`` into the incoming channel, with the delay and
        draws the simulator gives it at that step (False: too late for the channel, or for
        the draws kept)."""
        draws = self.tables.draws(seq)
        return draws is not None and self.run.feed(seq, y, *draws)

    def close(self) -> None:
        """Stop drawing tables (the run is over, or given up)."""
        self.tables.close()

    @property
    def reading(self) -> np.ndarray:
        """What this side sends its peer each step: its position reading (rad), or for a task
        coupling its frame's pose (m, and a quaternion with orientation)."""
        return self.run.side_view("msg", self.s)

    def serve(self, out: Path) -> SideOutcome:
        """Connect, run the scenario's duration paced by the wall clock, write this side's
        log (ROLE.parquet) and timing log (ROLE.timing.parquet), each appended a chunk at a
        time as it runs, and its report (ROLE.json) to ``out``."""
        try:
            return self._serve(out)
        finally:
            self.close()

    def _serve(self, out: Path) -> SideOutcome:
        o = self.options
        master = address(o.bind if o.role == "master" else o.peer, o.master_port, "master")
        slave = address(o.bind if o.role == "slave" else o.peer, o.slave_port, "slave")
        own, peer = (master, slave) if o.role == "master" else (slave, master)
        keys = SessionKeys.from_file(o.key)
        if keys is None and not ipaddress.ip_address(own[0]).is_loopback:
            if not o.insecure:
                raise ConfigError(
                    f"the {o.role} would bind {own[0]}, not loopback, without a key: anyone "
                    "who reaches it could move the arm; give --key FILE (make one: iiobs key "
                    "FILE), or --insecure to take unauthenticated datagrams knowingly"
                )
            print(
                f"iiobs: warning: the {o.role} binds {own[0]} without a key (--insecure): "
                "anyone who can send it a datagram can move the arm",
                file=sys.stderr,
                flush=True,
            )
        session = o.session or None
        if o.role == "master" and session is None:
            session = new_session()
        role = MASTER if o.role == "master" else SLAVE
        link = Link(own, peer, session, f"the {o.role}", role, keys)
        operator = None
        realtime = None
        try:
            if o.operator_port is not None:
                # a haptic device's driver need not know the session: host, kind, role and,
                # with a key, its MAC are what it is checked by
                operator = Link(
                    address(o.bind, o.operator_port, "operator"),
                    address(o.operator_host, 1, "operator host"),
                    None,
                    "the operator stream",
                    role,
                    keys,
                    peer_host_only=True,
                )
            if o.realtime:
                realtime = enter_realtime(o.priority, core_of(self.s) if o.cpu is None else o.cpu)
            run = (self.n, self.plan.control_dt, self.plan.steps)
            if o.role == "master":
                epoch, offset = master_start(link, run, o.lead, o.start_timeout)
            else:
                epoch, offset = slave_start(link, run, o.start_timeout)
            return self._loop(link, operator, epoch, offset, out, realtime)
        finally:
            if realtime is not None:
                leave_realtime(realtime)
            link.close()
            if operator is not None:
                operator.close()

    def _loop(
        self,
        link: Link,
        operator: Link | None,
        epoch: int,
        offset: ClockOffset,
        out: Path,
        realtime: Realtime | None,
    ) -> SideOutcome:
        o, plan, run, s = self.options, self.plan, self.run, self.s
        steps, dt = plan.steps, plan.control_dt
        pacer = Pacer(epoch, int(round(dt * 1e9)), o.pacing)
        key = link.session_key()
        writer = StateWriter(link.role, link.session or 0, self.layout, key)
        y_own = self.reading
        # the live view draws joints: a task coupling's sends it them on a STATE of their own
        joints = self.run.side_view("y", s)
        view_writer = (
            writer
            if self.run.coupling is None
            else StateWriter(writer.role, link.session or 0, StateLayout(joints.size), key)
        )
        # a side killed mid-run leaves its log up to its last chunk
        about = {"control_dt": dt, "log_every": plan.log_every, "nv": self.prepared.tele.nv}
        run.stream(Background(RunLog(out, o.role, run.log.series, about=about, part_rows=CHUNK)))
        log = SideLog(o.role, steps, dt, out, self.tables.behind)
        watchdog = Watchdog(
            ROLES[1 - s],
            dt,
            o.timeout,
            o.stale,
            self.tables.needed,
            math.ceil(offset.round_trip_ns * 1e-9 / dt),
        )
        # the peer's clock minus this side's (the offset is the master's minus the slave's)
        peer_minus_own = offset.offset_ns if s == 1 else -offset.offset_ns
        traffic = _Traffic(self, log, peer_minus_own, watchdog)
        hand = _Operator(run, o.timeout, log) if operator is not None else None
        monitor = None if o.monitor_port is None else ("127.0.0.1", o.monitor_port)
        monitor_every = max(1, int(round(1.0 / (MONITOR_HZ * dt))))
        fault: str | None = None
        fault_step: int | None = None
        safe_until = steps
        interrupted = None
        k = 0
        gc.disable()  # a collection inside the loop is a missed deadline
        switch = sys.getswitchinterval()
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        try:
            for k in range(steps + 1):
                self.begin_step(k)
                if k % CHUNK == 0:
                    log.enter(k // CHUNK)
                now = pacer.wait(k)
                for packet, arrival in link.receive():
                    traffic.take(packet, arrival, k, link)
                if hand is not None and operator is not None:
                    hand.apply(operator, now, k)
                if fault_step is None and not traffic.peer_done:
                    fault = traffic.fault or watchdog.check(k, _refused(link))
                    if fault is not None:
                        fault_step = k
                        log.fault(k)
                        safe_until = min(steps, k + int(round(o.safe_duration / dt)))
                        run.enter_safe_state(o.on_fault)
                        log.transition(k, o.on_fault, fault)
                run.step(k)
                if fault_step is None:
                    sent, counter = time.monotonic_ns(), link.next_counter()
                    link.send(writer.write(k, counter, sent, **{self.layout.sent: y_own}))
                    if monitor is not None and k % monitor_every == 0:
                        if view_writer is not writer:
                            view_writer.write(k, counter, sent, y=joints)
                        link.send_to(view_writer.buffer, monitor)
                log.step(k, now - pacer.deadline(k), time.monotonic_ns() - now)
                if k == 1:  # two steps logged: what a run cut from now on is merged from
                    print(
                        f"iiobs serve: {o.role} running, session {link.session}, offset "
                        f"{offset.offset_ns * 1e-3:.1f} us",
                        file=sys.stderr,
                        flush=True,
                    )
                if not run.running:
                    break
                if fault_step is not None and k >= safe_until:
                    log.transition(k, "stopped", f"{o.safe_duration:g} s in the safe state")
                    break
        except KeyboardInterrupt:
            interrupted = f"t = {k * dt:.4f} s"
        finally:
            sys.setswitchinterval(switch)
            gc.enable()
        finished = run.done and fault is None
        for _ in range(3):
            link.send_message(Kind.BYE, 0, [k], 0 if finished else FAULT)
        if fault is None:
            traffic.linger(link, k + 1)
        if realtime is not None:
            leave_realtime(realtime)
            realtime_report: dict | None = realtime.as_dict()
        else:
            realtime_report = None
        ran = k + 1
        timing = {
            "role": o.role,
            "pacing": o.pacing,
            "control_rate_hz": 1.0 / dt,
            "steps_planned": steps + 1,
            "steps_run": ran,
            "clock": offset.as_dict(),
            "session": link.session,
            "authenticated": link.keys is not None,
            "realtime": realtime_report,
            "kernel_stamps": link.kernel_stamps,
            "drops": link.drop_counts(),
            "send_errors": link.send_errors,
            "packets": traffic.counts(ran if fault_step is None else fault_step),
            "operator": None if hand is None or operator is None else hand.report(operator),
            "watchdog": {
                "timeout_steps": watchdog.timeout_steps,
                "stale_steps": watchdog.stale_steps,
            },
            "fault": fault,
            "fault_step": fault_step,
            "safe_state": None if fault_step is None else o.on_fault,
            "interrupted": interrupted,
            # its high-water mark so far (Linux gives KiB): a long run's memory, which the
            # streamed log keeps from growing with its duration
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        }
        result = run.result(ran * dt, "live", interrupted is not None, 1)
        log.finish(ran)
        # the engine's log and the timing log were written as the side ran
        files = [
            *log.write(out, result, timing, o),
            out / f"{o.role}{SUFFIX}",
            out / f"{timing_stem(o.role)}{SUFFIX}",
        ]
        report = files[0]
        if interrupted:
            return SideOutcome(130, f"the {o.role} was interrupted at {interrupted}", files)
        if fault_step is not None:
            action = (
                "held its position with damping" if o.on_fault == "hold" else "applied zero torque"
            )
            return SideOutcome(
                3,
                f"{fault} (t = {fault_step * dt:.3f} s): the {o.role} {action} for "
                f"{(safe_until - fault_step) * dt:.2f} s and wrote {report}",
                files,
            )
        if result.diverged:
            return SideOutcome(1, f"the {o.role} diverged: {result.diverged}", files)
        return SideOutcome(0, f"the {o.role} ran {ran} steps; wrote {report}", files)


def _refused(link: Link) -> int:
    """The peer's datagrams refused for their MAC or counter so far."""
    drops = link.drops
    return drops["unauthenticated"] + drops["forged"] + drops["unverifiable"] + drops["replayed"]


class _Traffic:
    """The peer's datagrams as they come: each STATE into the incoming channel (at its send
    step's time, delay and random numbers) and into the side's log (when it was heard, how
    late), and the packet counts."""

    def __init__(
        self, side: LiveSide, log: SideLog, peer_minus_own: float, watchdog: Watchdog
    ) -> None:
        self.side, self.log = side, log
        self.peer_minus_own, self.watchdog = peer_minus_own, watchdog
        self.steps = side.plan.steps + 1
        self.peer = SLAVE if side.s == 0 else MASTER
        # the peer's: its joints are this side's in joint mode, its pose's size this side's
        self.layout = side.layout
        self.reordered = self.reordered_dropped = 0
        self.peer_done = False
        self.fault: str | None = None

    def take(self, packet: Packet, arrival: int, k: int, link: Link) -> None:
        if packet.role != self.peer:
            link.drops["unexpected"] += 1
            return
        self.watchdog.heard(k, _refused(link))
        if packet.kind == Kind.STATE:
            self._state(packet, arrival, k, link)
        elif packet.kind == Kind.BYE:
            last = int(packet.payload[0]) if packet.payload.size == 1 else -1
            if packet.flags & FAULT or last < self.side.plan.steps:
                if self.fault is None:
                    self.fault = f"the {ROLES[1 - self.side.s]} stopped at its step {last}"
            else:
                self.peer_done = True
        elif packet.kind not in (Kind.READY, Kind.PING, Kind.PONG, Kind.START):
            link.drops["unexpected"] += 1  # (the start-up's repeats, still in flight, are not)

    def _refusal(self, seq: int, k: int) -> str | None:
        """Why a STATE of the peer's step ``seq``, heard at step k, is not taken (None: it
        is): a step outside the run or ahead of the chunks kept (``out_of_range``), one older
        than they (``expired``: its draws forgotten), or one heard already (``duplicate``)."""
        if not 0 <= seq < self.steps:
            return "out_of_range"
        if not self.log.kept(seq):
            return "expired" if seq < k else "out_of_range"
        return "duplicate" if self.log.heard(seq) else None

    def _state(self, packet: Packet, arrival: int, k: int, link: Link) -> None:
        if packet.payload.size != self.layout.size:
            link.drops["malformed"] += 1
            return
        seq = packet.seq
        refusal = self._refusal(seq, k)
        if refusal is not None:
            link.drops[refusal] += 1
            return
        self._record(packet, arrival, k)
        if seq < self.watchdog.newest:
            self.reordered += 1
        self.watchdog.sample(seq)
        y = self.layout.field(packet.payload, self.layout.sent)
        self.reordered_dropped += int(not self.side.take(seq, y))

    def linger(self, link: Link, k: int) -> None:
        """The peer's last datagrams, sent as this loop ended: received, not counted lost."""
        until = time.monotonic_ns() + LINGER_NS
        while not self.peer_done and time.monotonic_ns() < until:
            for packet, arrival in link.receive(timeout=0.005):
                if packet.kind == Kind.BYE:
                    self.peer_done = True
                elif packet.kind == Kind.STATE and packet.role == self.peer:
                    if self._refusal(packet.seq, k) is None:
                        self._record(packet, arrival, k)

    def _record(self, packet: Packet, arrival: int, k: int) -> None:
        """A STATE first heard at step k: its one-way latency on this side's clock."""
        seq = packet.seq
        needed = self.side.tables.needed(seq)
        latency = arrival - (packet.sent_ns - self.peer_minus_own)
        self.log.packet(seq, latency, k, k if needed is None else needed)

    def counts(self, expected: int) -> dict:
        """Received, lost (of the ``expected`` first steps), reordered, late: arrived after
        the step at which the simulation uses them."""
        counts = self.log.counts(expected)
        return {
            **{key: counts[key] for key in ("received", "lost")},
            "reordered": self.reordered,
            "reordered_dropped": self.reordered_dropped,
            "late": counts["late"],
        }


class _Operator:
    """The master's human force from an operator stream: the newest OPERATOR datagram's
    force, written into the engine's human table for the step; zero while the stream is
    silent longer than the timeout (a disconnected device pushes nothing), each change said
    in the side's log."""

    def __init__(self, run: EngineRun, timeout: float, log: SideLog) -> None:
        self.run, self.log = run, log
        self.force = np.zeros(3)
        self.heard: int | None = None
        self.timeout_ns = int(timeout * 1e9)
        self.packets = 0
        self.streaming = False

    def apply(self, link: Link, now: int, k: int) -> None:
        for packet, arrival in link.receive():
            if (
                packet.kind != Kind.OPERATOR
                or packet.role != OPERATOR_ROLE
                or packet.payload.size != 3
            ):
                link.drops["unexpected"] += 1
                continue
            self.force[:] = packet.payload
            self.heard = arrival
            self.packets += 1
        quiet_ns = None if self.heard is None else now - self.heard
        silent = quiet_ns is None or quiet_ns > self.timeout_ns
        if silent:
            self.force[:] = 0.0
        if self.streaming == silent:  # (a stream never heard is no change)
            self.streaming = not silent
            self.log.transition(
                k,
                "operator force" if self.streaming else "no operator force",
                "the operator stream came"
                if self.streaming
                else f"the operator stream was silent for {(quiet_ns or 0) * 1e-6:.0f} ms",
            )
        self.run.hold_force(k, self.force)

    def report(self, link: Link) -> dict:
        return {"packets": self.packets, "drops": link.drop_counts()}


def serve(prepared: PreparedRun, options: LiveOptions, out: str | Path) -> SideOutcome:
    """Run one side of ``prepared`` live (see the module docstring)."""
    return LiveSide(prepared, options).serve(Path(out))
