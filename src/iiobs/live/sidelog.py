"""What a live side records besides the engine's log, and its writing: each step's wake-up
lateness and work time and each of the peer's STATEs (its one-way latency, the step that took
it, how late that was), streamed to ``ROLE.timing.parquet`` a chunk at a time as the side runs
(a chunk once no datagram can change it: memory does not grow with the run's length); the
safe-state transitions (each with its time and cause, said on stderr as it happens); and at the
end ``ROLE.json`` (the timing report, the run's info, the options). The engine's log is
``ROLE.parquet``, appended as the side runs too."""

from __future__ import annotations

import json
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from ..files import json_default
from ..logs.store import Background, RunLog
from ..teleop import TeleopResult
from ..teleop.engine import CHUNK
from .options import LiveOptions

#: The timing log's series, one row per control step k: this side's wake-up after its
#: deadline and its work (ns; NaN for a step not run), and of the peer's STATE of its step k
#: the one-way latency (ns, NaN: never heard), the step that took it (-1: never) and by how
#: many steps after the one that first uses it (0 when never heard).
TIMING_SERIES = (
    ("late_ns", 1, False),
    ("compute_ns", 1, False),
    ("packet_latency_ns", 1, False),
    ("packet_arrived_step", 1, False),
    ("packet_lateness_steps", 1, False),
)
_LATE, _COMPUTE, _LATENCY, _ARRIVED, _LATENESS = range(len(TIMING_SERIES))


def timing_stem(role: str) -> str:
    """The timing log's name in a side's folder, without its suffix."""
    return f"{role}.timing"


class SideLog:
    """One side's record of a run of ``steps`` + 1 control steps of ``dt`` s, kept for the
    chunks around the one stepped (``behind`` chunks behind, as the side's tables keep the
    peer's steps, one ahead) and written to ``out``'s timing log (or nowhere, ``out`` None) as
    older ones are done."""

    def __init__(self, role: str, steps: int, dt: float, out: Path | None, behind: int) -> None:
        self.role, self.dt, self.steps, self.behind = role, dt, steps + 1, behind
        self.transitions: list[dict] = []
        self.chunks: dict[int, np.ndarray] = {}
        self.chunk = 0
        self.written = 0  # chunks written
        self.newest = -1  # the newest of the peer's steps heard
        self.received = self.late = 0
        self._counted = 0  # of them, of the steps before the fault (all of them without one)
        self._counted_below: int | None = None
        about = {"control_dt": dt}
        self.sink = (
            None
            if out is None
            else Background(
                RunLog(out, timing_stem(role), TIMING_SERIES, about=about, part_rows=CHUNK)
            )
        )

    def _rows(self, c: int) -> np.ndarray:
        rows = self.chunks.get(c)
        if rows is None:
            rows = self.chunks[c] = self._blank(c)
        return rows

    def _blank(self, c: int) -> np.ndarray:
        rows = np.full((min(CHUNK, self.steps - c * CHUNK), len(TIMING_SERIES)), np.nan)
        rows[:, _ARRIVED] = -1
        rows[:, _LATENESS] = 0
        return rows

    def enter(self, c: int) -> None:
        """Chunk c begins: the chunks more than ``behind`` before it written."""
        self.chunk = c
        while self.written < c - self.behind:
            self._write(self.written)

    def _write(self, c: int, rows: int | None = None) -> None:
        table = self.chunks.pop(c, None)
        table = (self._blank(c) if table is None else table)[:rows]
        if self.sink is not None and table.shape[0]:
            self.sink.append((c * CHUNK + np.arange(table.shape[0])) * self.dt, table)
        self.written = c + 1

    def step(self, k: int, late_ns: int, compute_ns: int) -> None:
        row = self._rows(k // CHUNK)[k % CHUNK]
        row[_LATE], row[_COMPUTE] = late_ns, compute_ns

    def kept(self, seq: int) -> bool:
        """The peer's step ``seq`` is in the chunks kept (0 <= seq assumed)."""
        return self.written <= seq // CHUNK <= self.chunk + 1 and seq < self.steps

    def heard(self, seq: int) -> bool:
        """The peer's STATE of its step ``seq`` (a kept step) was heard."""
        return bool(self._rows(seq // CHUNK)[seq % CHUNK, _ARRIVED] >= 0)

    def packet(self, seq: int, latency_ns: float, k: int, needed: int) -> None:
        """The peer's STATE of its step ``seq`` (a kept one) first heard at step k, its
        one-way latency ``latency_ns``, first used by the simulator at step ``needed``."""
        row = self._rows(seq // CHUNK)[seq % CHUNK]
        row[_LATENCY], row[_ARRIVED], row[_LATENESS] = latency_ns, k, k - needed
        self.newest = max(self.newest, seq)
        self.received += 1
        self.late += int(k > needed)
        if self._counted_below is None or seq < self._counted_below:
            self._counted += 1

    def fault(self, k: int) -> None:
        """A fault at step k: the packets lost are counted over the steps before it."""
        self._counted -= self._heard_from(k)
        self._counted_below = k

    def _heard_from(self, k: int) -> int:
        """The peer's steps from k on heard and counted (all in the chunks kept: k is this
        side's step or later)."""
        below = self.steps if self._counted_below is None else self._counted_below
        heard = 0
        for c, rows in self.chunks.items():
            seqs = c * CHUNK + np.flatnonzero(rows[:, _ARRIVED] >= 0)
            heard += int(np.count_nonzero((seqs >= k) & (seqs < below)))
        return heard

    def counts(self, expected: int) -> dict:
        """Received, lost (of the ``expected`` first steps: those this side ran, or those
        before its fault) and late (heard after the step that first uses them)."""
        counted = self._counted - self._heard_from(expected)
        return {
            "received": self.received,
            "lost": max(expected - counted, 0),
            "late": self.late,
        }

    def finish(self, ran: int) -> None:
        """The rest written (the steps run, and any of the peer's heard after them)."""
        rows = max(ran, self.newest + 1)
        while self.written * CHUNK < rows:
            c = self.written
            self._write(c, rows - c * CHUNK)
        if self.sink is not None:
            self.sink.close()

    def transition(self, k: int, state: str, cause: str) -> None:
        """The side went to ``state`` at step k because of ``cause`` (one line): kept with the
        scenario time, the wall clock (UTC) and the monotonic clock, and said on stderr."""
        now = time.time_ns()
        entry = {
            "step": k,
            "t": k * self.dt,
            "state": state,
            "cause": cause,
            "utc": time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(now // 10**9))
            + f".{now % 10**9 // 10**6:03d}Z",
            "monotonic_ns": time.monotonic_ns(),
        }
        self.transitions.append(entry)
        print(
            f"iiobs serve: {self.role} at t = {entry['t']:.3f} s ({entry['utc']}): {state}: "
            f"{cause}",
            file=sys.stderr,
            flush=True,
        )

    def write(
        self, out: Path, result: TeleopResult, timing: dict, options: LiveOptions
    ) -> list[Path]:
        """ROLE.json in ``out``: the ``timing`` report with the transitions, the run's info,
        the options."""
        out.mkdir(parents=True, exist_ok=True)
        doc = out / f"{self.role}.json"
        info = {**result.info.as_dict(), "divergence": result.diverged}
        document = {
            "timing": {**timing, "transitions": self.transitions},
            "info": info,
            "options": asdict(options),
        }
        doc.write_text(json.dumps(document, indent=1, default=json_default))
        return [doc]
