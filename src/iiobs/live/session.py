"""``iiobs live``: both sides as two processes on this machine, each started on a settings file
(:mod:`.settings`), their logs merged into the result a simulated run gives (info, metrics,
logs, figures)."""

from __future__ import annotations

import json
import shutil
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import ConfigError, DivergedError
from ..logs.store import SUFFIX, StoredLog, aligned
from ..scenario import Setup, scenario_data
from ..teleop import PreparedRun, TeleopResult
from ..teleop.engine import LogSink, coupling_info, coupling_of, layout_of, run_info
from ..teleop.metrics import RunningMetrics
from ..teleop.result import StoredResult
from .auth import write_key
from .options import ROLES, LiveOptions
from .report import side_timing
from .settings import SideSettings
from .sidelog import timing_stem

if TYPE_CHECKING:
    from .relay import NetworkSpec
    from .view import LiveView

#: Seconds a side has, after Ctrl-C, to write what it logged.
INTERRUPT_WAIT_S = 10.0


def free_ports(count: int, host: str = "127.0.0.1") -> list[int]:
    """Ports the system gives as free now (UDP) on ``host``."""
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(count)]
    try:
        for s in socks:
            s.bind((host, 0))
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


@dataclass
class SideFiles:
    """What one side wrote: its log (ROLE.parquet, or a log in memory: ``t`` and the series
    by name), its report (ROLE.json) and its timing log (ROLE.timing.parquet: its step times
    and the peer's packets, :data:`~iiobs.live.sidelog.TIMING_SERIES`)."""

    log: StoredLog | dict[str, np.ndarray]
    doc: dict
    timing: StoredLog | None = None

    @classmethod
    def read(cls, folder: Path, role: str) -> SideFiles | None:
        """The side's files in ``folder`` (None: it wrote no report, or no timing log)."""
        doc, timing = folder / f"{role}.json", folder / f"{timing_stem(role)}{SUFFIX}"
        if not doc.is_file() or not timing.exists():
            return None
        log = StoredLog(folder / f"{role}{SUFFIX}")
        return cls(log, json.loads(doc.read_text()), StoredLog(timing))

    def report(self) -> dict:
        """Its timing report (:func:`~iiobs.live.report.side_timing`)."""
        assert self.timing is not None
        return side_timing(self.doc["timing"], self.timing.chunks())

    @property
    def rows(self) -> int:
        """The rows its log holds."""
        return self.log.rows if isinstance(self.log, StoredLog) else self.log["t"].size

    def parts(self, names: list[str] | None = None) -> Iterator[dict[str, np.ndarray]]:
        """Its log a part at a time: ``t`` and the series ``names`` (default: all)."""
        if isinstance(self.log, StoredLog):
            return self.log.chunks(names)
        return iter([{k: self.log[k] for k in ["t", *names]} if names else self.log])


def merge(
    prepared: PreparedRun,
    master: SideFiles,
    slave: SideFiles,
    wall: float,
    sink: LogSink | None = None,
    part_rows: int | None = None,
) -> TeleopResult:
    """The run's result from the two sides' logs, merged by the engine (each column from
    the side that computed it) over the steps both logged (they may end a step apart), with
    the info and metrics the engine gives a run, computed as the merge goes. The logs are
    merged a part at a time (at most ``part_rows`` rows), into ``sink`` when one is given
    (the result's series are then read from it: memory does not grow with the run's length),
    else in memory."""
    tele = prepared.tele
    sides = {"master": master, "slave": slave}
    layout, coupling = layout_of(tele), coupling_of(prepared)
    metrics = RunningMetrics(coupling=coupling_info(prepared))
    kept: list[tuple[np.ndarray, np.ndarray]] = []
    last = np.zeros(0)  # the last time, all run_info reads of the times
    for m, s in aligned(master.parts(), slave.parts(), part_rows):
        t = m["t"]
        table = layout.merge(tele.p, layout.join(m, t.size), layout.join(s, t.size), coupling)
        metrics.add(t, layout.split(table))
        if sink is None:
            kept.append((t, table))
        else:
            sink.append(t, table)
        last = t[-1:]
    extra: dict = {"live": {role: f.doc["timing"] for role, f in sides.items()}}
    if tele.realism is not None:
        extra["realism_stats"] = {
            role: f.doc["info"]["realism_stats"][role] for role, f in sides.items()
        }
    message = master.doc["info"]["divergence"] or slave.doc["info"]["divergence"]
    info = run_info(prepared, last, wall, "live", **extra)
    divergence = DivergedError(message) if message else None
    result: TeleopResult
    if sink is None:
        t = np.concatenate([t for t, _ in kept]) if kept else np.zeros(0)
        whole = np.concatenate([x for _, x in kept]) if kept else np.zeros((0, layout.width))
        result = TeleopResult(t, layout.split(whole), info, divergence=divergence)
    else:
        sink.close()
        times, series = sink.stored()
        result = StoredResult(times, series, info, divergence=divergence)  # type: ignore[arg-type]
    result.metrics = metrics.finish(info, result.diverged)
    return result


@dataclass
class LiveRun:
    """One feedback's live run: the merged result (None when a side wrote nothing), each
    side's report and exit, what the emulated network did (None without one) and the files
    each side wrote."""

    feedback: str
    result: TeleopResult | None
    sides: dict[str, dict]
    codes: dict[str, int]
    messages: dict[str, str]
    network: dict | None = None
    logs: dict[str, SideFiles] = field(default_factory=dict)

    def positions(self) -> Iterator[dict[str, np.ndarray]]:
        """``t`` and both arms' positions (rad) at every step both sides logged, each from its
        own side's log (the run folder's may keep fewer rows), a part at a time."""
        master, slave = self.logs["master"], self.logs["slave"]
        for m, s in aligned(master.parts(["q_master"]), slave.parts(["q_slave"])):
            yield {"t": m["t"], "q_master": m["q_master"], "q_slave": s["q_slave"]}


def run_live(
    setup: Setup,
    prepared: PreparedRun,
    folder: Path,
    options: LiveOptions,
    view: LiveView | None = None,
    network: NetworkSpec | None = None,
    sink: Callable[[], LogSink] | None = None,
) -> LiveRun:
    """Both sides of ``prepared`` (a run of ``setup``) live on this machine, each an ``iiobs
    serve --side`` process reading its settings from ``folder`` and writing there, with
    ``options``' key, watchdogs, safe state, pacing, scheduling and operator stream (the
    addresses, ports and session chosen here; without a key, one made for the run in
    ``folder``); waits for both (the run's duration, plus their start-up), saying on stderr
    when each runs and showing them in ``view`` meanwhile, through an emulated ``network``
    when one is given; the sides' logs merged into the log ``sink`` gives (see
    :func:`merge`), else in memory."""
    folder.mkdir(parents=True, exist_ok=True)
    if options.key is None:
        options = replace(options, key=str(write_key(folder / "live.key", replace=True)))
    for role in ROLES:
        (folder / f"{role}.json").unlink(missing_ok=True)
        for stem in (role, timing_stem(role)):
            shutil.rmtree(folder / f"{stem}{SUFFIX}", ignore_errors=True)
    host = options.bind
    master_port, slave_port = free_ports(2, host)
    from .handshake import new_session

    # each side binds its own port and sends to its peer's, or to the relay's stand-in for it
    own_ports = {"master": (master_port, slave_port), "slave": (master_port, slave_port)}
    relay = None
    if network is not None:
        from .relay import Relay

        relay = Relay(network, (host, master_port), (host, slave_port), host)
        own_ports = {"master": (master_port, relay.ports[1]), "slave": (relay.ports[0], slave_port)}
    feedback = prepared.about["feedback"]
    session = new_session()
    files = {}
    for role in ROLES:
        side_options = replace(
            options,
            role=role,
            peer=host,
            master_port=own_ports[role][0],
            slave_port=own_ports[role][1],
            session=session,
            monitor_port=None if view is None else view.port,
            operator_port=options.operator_port if role == "master" else None,
            # one core given: the master's, the slave on the next
            cpu=None if options.cpu is None else options.cpu + ROLES.index(role),
        )
        settings = SideSettings(
            scenario_data(setup.scenario),
            setup.scenario.source,
            feedback,
            prepared.plan.duration,
            side_options,
            (setup.bounds_master.as_dict(), setup.bounds_slave.as_dict()),
        )
        files[role] = settings.write(folder / f"{role}.side.json")
    procs = {
        role: subprocess.Popen(
            [sys.executable, "-m", "iiobs.cli", "serve", "--side", str(files[role])],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        for role in ROLES
    }
    said = {role: _Said(proc, f"live [{feedback}]") for role, proc in procs.items()}
    started = time.perf_counter()
    limit = prepared.plan.duration + options.start_timeout + 60.0
    codes, messages = {}, {}
    try:
        try:
            while any(p.poll() is None for p in procs.values()):
                if time.perf_counter() - started > limit:
                    break
                if view is not None:
                    view.poll(0.02)
                else:
                    time.sleep(0.05)
        except KeyboardInterrupt:
            # Ctrl-C reached the sides too: each writes what it logged and exits 130
            for proc in procs.values():
                try:
                    proc.wait(timeout=INTERRUPT_WAIT_S)
                except subprocess.TimeoutExpired:
                    pass
        for role, proc in procs.items():
            late = proc.poll() is None
            if late:
                proc.kill()
            proc.wait()
            lines = said[role].lines()
            if late:
                lines.append(f"the {role} did not finish within {limit:.0f} s and was stopped")
            codes[role] = proc.returncode
            # its outcome: the last line that is not a warning (those come after it)
            outcome = [line for line in lines if not line.startswith("iiobs: warning:")]
            messages[role] = outcome[-1] if outcome else ""
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
        relayed = relay.close() if relay is not None else None
    wall = time.perf_counter() - started
    sides_files = {role: SideFiles.read(folder, role) for role in ROLES}
    sides = {role: f.report() for role, f in sides_files.items() if f is not None}
    master, slave = sides_files["master"], sides_files["slave"]
    logged = [f.rows for f in (master, slave) if f is not None]
    # a run stopped before two steps on both sides has nothing to merge
    result = None
    if master is not None and slave is not None and min(logged) >= 2:
        result = merge(prepared, master, slave, wall, None if sink is None else sink())
    if result is None and all(code == 2 for code in codes.values()):
        raise ConfigError(messages["master"].removeprefix("iiobs: error: "))
    logs = {role: f for role, f in sides_files.items() if f is not None}
    return LiveRun(feedback, result, sides, codes, messages, relayed, logs)


class _Said:
    """What a side prints (stdout and stderr as one stream), read as it comes: the line that
    says its loop runs is passed on to this process's stderr, under ``label``."""

    def __init__(self, proc: subprocess.Popen, label: str) -> None:
        self._lines: list[str] = []
        self._thread = threading.Thread(target=self._read, args=(proc, label), daemon=True)
        self._thread.start()

    def _read(self, proc: subprocess.Popen, label: str) -> None:
        assert proc.stdout is not None
        with proc.stdout:
            for line in proc.stdout:
                line = line.rstrip()
                if line:
                    self._lines.append(line)
                if line.startswith("iiobs serve: ") and " running" in line:
                    said = line.removeprefix("iiobs serve: ")
                    print(f"{label}: {said}", file=sys.stderr, flush=True)

    def lines(self) -> list[str]:
        """Every line, once the side has exited."""
        self._thread.join(timeout=5.0)
        return list(self._lines)
