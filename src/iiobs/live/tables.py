"""A live side's tables, a few chunks of them whatever the run's length: each chunk's random
numbers, delays and human forces, the simulator's own (the same seeded streams, drawn in the
same order by a second engine run of the same prepared run, in a thread of its own, while the
side steps the chunks before); and, for the channel bringing the peer's readings, each send
step's delay and draws and the step that first uses it (the engine's arrival rule), for the
chunks a datagram can still be taken for (at least :data:`KEEP_S` behind the one stepped, one
ahead)."""

from __future__ import annotations

import math
import queue
import threading
from dataclasses import dataclass

import numpy as np

from ..teleop import PacketChannel
from ..teleop.engine import CHUNK, EngineRun, PreparedRun
from .options import ROLES

#: The peer's send steps kept behind the chunk this side steps (s, at least): a datagram of
#: an older step is not taken, its draws forgotten.
KEEP_S = 4.0
#: How long the drawing thread waits to hand over a chunk before it looks whether it should
#: stop (s).
_HANDOVER_S = 0.1


@dataclass
class Incoming:
    """One chunk of the incoming channel, per send step: its delay (s), the loss and jitter
    uniforms, and the step that first uses it (known once the chunks after are drawn)."""

    delay: np.ndarray
    loss: np.ndarray
    jitter: np.ndarray
    needed: np.ndarray | None = None


class SideTables:
    """The tables of side ``s`` of ``prepared``, handed to ``run`` (begun: its chunk 0 is in
    it) a chunk at a time by :meth:`enter`; :meth:`draws` and :meth:`needed` per send step of
    the peer, kept for ``behind`` chunks back: :data:`KEEP_S`, or the ``stale`` s a watchdog
    allows beyond the largest delay, whichever is longer; :meth:`close` stops the drawing."""

    def __init__(self, prepared: PreparedRun, run: EngineRun, s: int, stale: float = 0.0) -> None:
        self.run = run
        self.dt = prepared.plan.control_dt
        self.steps = prepared.plan.steps + 1
        self.last = (self.steps - 1) // CHUNK
        self.channel = channel = run.channels[1 - s]
        self.prefix = f"channel_{ROLES[1 - s]}."
        profile = (prepared.tele.delay_master, prepared.tele.delay_slave)[1 - s]
        if isinstance(channel, PacketChannel):
            self.ahead = 0  # a packet's arrival is its own send step's
        else:
            # an ideal channel's rule reads the delays of the steps after, up to the largest
            self.ahead = math.ceil((math.ceil(profile.dbar / self.dt) + 2) / CHUNK)
        keep = max(KEEP_S, stale + profile.dbar)
        self.behind = max(1, math.ceil(keep / (CHUNK * self.dt)))
        self.incoming: dict[int, Incoming] = {}
        self.drawn: dict[int, dict[str, np.ndarray]] = {}  # drawn, not yet in the engine
        self._through = -1  # the last chunk taken from the drawing thread
        self.chunk = -1  # the chunk entered last
        self._handed: queue.Queue = queue.Queue(maxsize=self.ahead + 2)
        self._stop = threading.Event()
        self._thread = threading.Thread(
            target=self._draw, args=(EngineRun(prepared),), name="iiobs-tables", daemon=True
        )
        self._thread.start()
        try:
            self.enter(0)
        except BaseException:
            self.close()
            raise

    def _draw(self, drawer: EngineRun) -> None:
        """Every chunk in order, each handed over when there is room (the drawer never
        steps: its estimators, shared with the run, are not touched)."""
        try:
            for c in range(self.last + 1):
                k0 = c * CHUNK
                drawer.fill(k0, min(k0 + CHUNK, self.steps))
                item: object = (c, {name: v.copy() for name, v in drawer.row_buffers().items()})
                while not self._hand(item):
                    if self._stop.is_set():
                        return
        except BaseException as exc:  # raised in the side's thread, by enter
            while not self._hand(exc) and not self._stop.is_set():
                pass

    def _hand(self, item: object) -> bool:
        try:
            self._handed.put(item, timeout=_HANDOVER_S)
        except queue.Full:
            return False
        return True

    def _take(self) -> None:
        item = self._handed.get()
        if isinstance(item, BaseException):
            raise item
        c, tables = item
        rows = min(CHUNK, self.steps - c * CHUNK)

        def column(name: str) -> np.ndarray:
            key = self.prefix + name
            return tables[key][:rows].copy() if key in tables else np.zeros(rows)

        self.drawn[c] = tables
        self.incoming[c] = Incoming(column("delay"), column("loss_u"), column("jitter_u"))
        self._through = c

    def enter(self, c: int) -> None:
        """Chunk c begins: its tables into the engine (chunk 0's are there from the run's
        start), the incoming channel known through chunk c + 1, chunks more than
        ``behind`` before c forgotten. Drawn ahead, this waits only at the start."""
        if c == self.chunk:
            return
        while self._through < min(c + 1 + self.ahead, self.last):
            self._take()
        for j in range(max(c - self.behind, 0), min(c + 1, self.last) + 1):
            if self.incoming[j].needed is None:
                self._needed(j)
        tables = self.drawn.pop(c)
        if c > 0:
            for name, view in self.run.row_buffers().items():
                view[:] = tables[name]
            self.run.native.set(chunk_start=c * CHUNK)
        for j in [j for j in self.incoming if j < c - self.behind]:
            del self.incoming[j]
        self.chunk = c

    def _needed(self, j: int) -> None:
        chunks = [self.incoming[i] for i in range(j, min(j + self.ahead, self.last) + 1)]
        needed = self.channel.needed_steps(
            self.dt,
            np.concatenate([x.delay for x in chunks]),
            np.concatenate([x.jitter for x in chunks]),
            j * CHUNK,
        )
        self.incoming[j].needed = needed[: chunks[0].delay.size]

    def draws(self, seq: int) -> tuple[float, float, float] | None:
        """The delay (s), loss and jitter uniforms the simulator gives the peer's reading of
        its step ``seq`` (None: a step not kept)."""
        entry = self.incoming.get(seq // CHUNK)
        if entry is None:
            return None
        i = seq % CHUNK
        return float(entry.delay[i]), float(entry.loss[i]), float(entry.jitter[i])

    def needed(self, seq: int) -> int | None:
        """The step that first uses the peer's reading of its step ``seq`` (None: a step not
        kept, or not known yet)."""
        entry = self.incoming.get(seq // CHUNK)
        if entry is None or entry.needed is None or not 0 <= seq < self.steps:
            return None
        return int(entry.needed[seq % CHUNK])

    def close(self) -> None:
        """Stop the drawing thread."""
        self._stop.set()
        self._thread.join()
