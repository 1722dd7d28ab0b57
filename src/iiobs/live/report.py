"""The timing report of a live run: per side, the loop's achieved rate, step times, deadline
misses and the network's one-way latency and packet counts; and the live run against the
simulated run of the same scenario."""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from ..logs.store import aligned
from ..teleop import TeleopResult
from ..teleop.exact import ExactSquares, ExactSum, Percentile
from .options import ROLES

#: Percentiles the report gives.
PERCENTILES = (50, 90, 99, 99.9)


class _Spread:
    """Values added a part at a time (ns; NaN ones skipped), summed up in microseconds as
    the report gives them: percentiles (numpy's, bit for bit), maximum, mean (correctly
    rounded), count."""

    def __init__(self) -> None:
        self.values = Percentile()
        self.total = ExactSum()
        self.max = -math.inf

    def add(self, ns: np.ndarray) -> None:
        x = ns[np.isfinite(ns)] * 1e-3
        if x.size:
            self.values.add(x)
            self.total.add(x)
            self.max = max(self.max, float(x.max()))

    def summary(self) -> dict:
        n = self.values.count
        if n == 0:
            return {"n": 0}
        out = {f"p{p:g}": self.values.percentile(p) for p in PERCENTILES}
        out.update(max=self.max, mean=self.total.mean()[0], n=n)
        self.values.close()
        return out


def side_timing(timing: dict, parts: Iterable[dict[str, np.ndarray]]) -> dict:
    """One side's report from what it wrote: its ROLE.json ``timing`` and its timing log a
    part at a time (ROLE.timing.parquet: :data:`~iiobs.live.sidelog.TIMING_SERIES`)."""
    period_ns = 1e9 / timing["control_rate_hz"]
    ran = timing["steps_run"]
    late_us, step_us, latency_us = _Spread(), _Spread(), _Spread()
    misses = 0
    lateness_max: int | None = None  # (negative when every packet beat the simulator's)
    # the first and last steps with times (a step cut short, Ctrl-C while waiting, has
    # none), and when each started (ns)
    first: tuple[int, float] | None = None
    last: tuple[int, float] | None = None
    row = 0
    for part in parts:
        late, compute = part["late_ns"], part["compute_ns"]
        stepped = np.flatnonzero(np.isfinite(late))
        if stepped.size:
            i, j = row + int(stepped[0]), row + int(stepped[-1])
            if first is None:
                first = (i, i * period_ns + float(late[stepped[0]]))
            last = (j, j * period_ns + float(late[stepped[-1]]))
        # a step misses its deadline when its work ends after the next step's deadline
        misses += int(np.count_nonzero(late[stepped] + compute[stepped] > period_ns))
        late_us.add(late)
        step_us.add(compute)
        latency_us.add(part["packet_latency_ns"])
        received = part["packet_arrived_step"] >= 0
        if received.any():
            most = int(part["packet_lateness_steps"][received].max())
            lateness_max = most if lateness_max is None else max(lateness_max, most)
        row += late.size
    rate = None
    if first is not None and last is not None and last[1] > first[1]:
        rate = (last[0] - first[0]) / ((last[1] - first[1]) * 1e-9)
    return {
        **{k: timing[k] for k in ("role", "pacing", "steps_run", "fault", "safe_state")},
        **{k: timing.get(k) for k in ("authenticated", "realtime", "transitions", "peak_rss_mb")},
        "control_rate_hz": timing["control_rate_hz"],
        "achieved_rate_hz": rate,
        "rate_error": None if rate is None else rate / timing["control_rate_hz"] - 1,
        "wake_late_us": late_us.summary(),
        "step_us": step_us.summary(),
        "deadline_misses": misses,
        "deadline_miss_fraction": misses / ran if ran else 0.0,
        "one_way_latency_us": latency_us.summary(),
        "packets": {**timing["packets"], "late_steps_max": lateness_max or 0},
        "drops": timing["drops"],
        "clock": timing["clock"],
    }


def versus_simulated(
    live: TeleopResult,
    simulated: TeleopResult,
    positions: Iterable[dict[str, np.ndarray]] | None = None,
) -> dict:
    """The live run against the simulated run of the same scenario: the RMS difference of
    both arms' positions over the time both ran (rad; read a part at a time from a stored
    log; the live run's from ``positions`` when given, ``t``, ``q_master`` and ``q_slave`` a
    part at a time), and their synchronisation errors and contact times side by side."""
    names = [f"q_{role}" for role in ROLES]
    squares = ExactSquares()
    ours = live.parts(names) if positions is None else positions
    for a, b in aligned(ours, simulated.parts(names)):
        squares.add(np.hstack([a[name] - b[name] for name in names]).ravel())
    out = comparison(live.metrics, simulated.metrics, squares.rms()[0])
    if "sync_unit" in simulated.metrics:  # a task coupling's, in metres
        out["sync_unit"] = simulated.metrics["sync_unit"]
    return out


def comparison(live: dict, simulated: dict, q_rms: float) -> dict:
    """The live run's metrics against the simulated run's."""
    out: dict = {"q_rms_difference_rad": q_rms}
    for key in ("sync_error_max", "sync_error_rms", "contact_time"):
        a, b = live.get(key), simulated.get(key)
        out[key] = {
            "live": a,
            "simulated": b,
            "difference": None if a is None or b is None else a - b,
        }
    return out


#: The rows of a side's table: label, and how to read it from the side's report.
_ROWS = (
    ("steps run", lambda s: s["steps_run"]),
    (
        "control rate / achieved (Hz)",
        lambda s: f"{s['control_rate_hz']:g} / {s['achieved_rate_hz']:.3f}",
    ),
    ("wake-up late p50 / p99 / max (us)", lambda s: _trio(s["wake_late_us"])),
    ("step time p50 / p99 / max (us)", lambda s: _trio(s["step_us"])),
    (
        "deadline misses",
        lambda s: f"{s['deadline_misses']} ({100 * s['deadline_miss_fraction']:.3f} %)",
    ),
    ("one-way latency p50 / p99 / max (us)", lambda s: _trio(s["one_way_latency_us"])),
    ("packets received / lost", lambda s: f"{s['packets']['received']} / {s['packets']['lost']}"),
    (
        "reordered / late (most steps late)",
        lambda s: (
            f"{s['packets']['reordered']} / {s['packets']['late']} "
            f"({s['packets']['late_steps_max']})"
        ),
    ),
    ("dropped datagrams", lambda s: sum(s["drops"].values())),
    ("peak memory (MB, the process's)", lambda s: f"{s['peak_rss_mb']:.0f}"),
    (
        "of them unauthenticated / forged / replayed",
        lambda s: " / ".join(str(s["drops"][r]) for r in ("unauthenticated", "forged", "replayed")),
    ),
    (
        "real time",
        lambda s: (
            f"SCHED_FIFO {s['realtime']['priority']}, core {s['realtime']['cpu']}"
            if s["realtime"]
            else "no"
        ),
    ),
    (
        "clock offset (us, +- bound)",
        lambda s: (
            f"{s['clock']['offset_ns'] * 1e-3:.1f} +- {s['clock']['error_bound_ns'] * 1e-3:.1f}"
        ),
    ),
    ("fault", lambda s: s["fault"]),
    (
        "safe-state transitions",
        lambda s: "; ".join(f"{t['state']} at {t['t']:.3f} s" for t in s["transitions"]) or None,
    ),
)


def markdown(report: dict) -> list[str]:
    """The report as markdown lines: per feedback, a table of both sides and one of the live
    run against the simulated one."""
    lines = []
    for fb, entry in report["runs"].items():
        lines += [f"## {fb}", "", "| | master | slave |", "|---|---|---|"]
        sides = [entry["sides"].get(r) for r in ("master", "slave")]
        for label, get in _ROWS:
            cells = [_cell(get, side) for side in sides]
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
        cmp = entry.get("versus_simulated")
        if cmp:
            lines += ["", "| metric | live | simulated | difference |", "|---|---|---|---|"]
            for key in ("sync_error_max", "sync_error_rms", "contact_time"):
                c = cmp[key]
                lines.append(
                    f"| {key} | {_num(c['live'])} | {_num(c['simulated'])} | "
                    f"{_num(c['difference'])} |"
                )
            lines.append(f"| q RMS difference (rad) | {_num(cmp['q_rms_difference_rad'])} | | |")
        lines.append("")
    if report.get("session_peak_rss_mb") is not None:
        lines += [
            f"Peak memory of `iiobs live` itself (the sides' merge, the simulated run and the "
            f"run folder): {report['session_peak_rss_mb']:.0f} MB.",
            "",
        ]
    return lines


def _cell(get, side: dict | None) -> str:
    """A side's value in the table; a dash for what it did not measure (a side that wrote
    nothing, a run cut short before two steps)."""
    if side is None:
        return "—"
    try:
        value = get(side)
    except (KeyError, TypeError):
        return "—"
    return "—" if value is None else str(value)


def _trio(p: dict) -> str:
    if not p.get("n"):
        return "—"
    return f"{p['p50']:.1f} / {p['p99']:.1f} / {p['max']:.1f}"


def _num(x) -> str:
    return "—" if x is None else f"{x:.6g}"
