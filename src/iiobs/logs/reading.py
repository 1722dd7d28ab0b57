"""Recorded logs of a real arm: joint positions, torques and (optionally) velocities over time,
from a CSV file with a header row or an NPZ file, checked row by row."""

from __future__ import annotations

import csv
import fnmatch
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import LogError


@dataclass(frozen=True)
class LogData:
    """``t`` (s, N), ``q`` (rad, N x nv), ``tau`` (N m, N x nv), ``dq`` (rad/s or None);
    ``dt``: for a simulated run's log, the interval each sample's estimator was told (NaN for
    a dropped sample), so that a replay sees exactly what the in-loop estimator saw."""

    t: np.ndarray
    q: np.ndarray
    tau: np.ndarray
    dq: np.ndarray | None
    source: str
    skipped_rows: int = 0
    dt: np.ndarray | None = None

    @property
    def nv(self) -> int:
        return int(self.q.shape[1])


def _natural(name: str):
    return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", name)]


def _columns(header: list[str], pattern: str, option: str, path: Path, required: bool) -> list[int]:
    names = [h for h in header if fnmatch.fnmatchcase(h, pattern)]
    if not names:
        if required:
            raise LogError(
                f"{path}: no column matches {option} '{pattern}' (columns: {', '.join(header)})"
            )
        return []
    return [header.index(n) for n in sorted(names, key=_natural)]


def _read_csv(
    path: Path, time: str, q: str, tau: str, velocity: str, skip_bad: bool
) -> tuple[dict, int]:
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    rows = [r for r in rows if r and not r[0].lstrip().startswith("#")]
    if not rows:
        raise LogError(f"{path}: empty file")
    header = [h.strip() for h in rows[0]]
    cols = {
        "t": _columns(header, time, "--time", path, True),
        "q": _columns(header, q, "--q", path, True),
        "tau": _columns(header, tau, "--tau", path, True),
        "dq": _columns(header, velocity, "--velocity", path, False),
    }
    if len(cols["t"]) != 1:
        raise LogError(f"{path}: --time '{time}' matches {len(cols['t'])} columns, needs one")
    used = sorted({i for c in cols.values() for i in c})
    values, skipped = [], 0
    for line, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise LogError(f"{path}: row {line} has {len(row)} fields, the header {len(header)}")
        numbers = np.full(len(header), np.nan)
        try:
            numbers[used] = [float(row[i]) for i in used]
        except ValueError:
            pass  # left NaN: refused or skipped below
        if not np.all(np.isfinite(numbers[used])):
            if skip_bad:
                skipped += 1
                continue
            raise LogError(
                f"{path}: row {line} has a value that is not a finite number "
                "(--skip-bad skips such rows)"
            )
        values.append(numbers)
    if not values:
        raise LogError(f"{path}: no data rows")
    table = np.array(values)
    data = {k: table[:, c] for k, c in cols.items() if c}
    data["t"] = data["t"][:, 0]
    return data, skipped


#: A run's NPZ (``iiobs run``): what one side's estimator saw, as a log.
RUN_ARRAYS = {"q": "y_{side}", "tau": "u_{side}", "dq": "qd_{side}", "dt": "dt_{side}"}


def _read_npz(path: Path, skip_bad: bool, side: str) -> tuple[dict, int]:
    try:
        with np.load(path) as npz:
            if "y_master" in npz.files:  # a run of iiobs
                data = {"t": np.asarray(npz["t"], float)}
                data.update(
                    {k: np.asarray(npz[v.format(side=side)], float) for k, v in RUN_ARRAYS.items()}
                )
            else:
                data = {
                    k: np.asarray(npz[k], float) for k in npz.files if k in ("t", "q", "tau", "dq")
                }
    except (OSError, ValueError, KeyError) as exc:
        raise LogError(f"{path}: not an NPZ log ({exc})") from None
    for key in ("t", "q", "tau"):
        if key not in data:
            raise LogError(f"{path}: no array '{key}' (a log needs t, q, tau; dq optional)")
    n = data["t"].size
    if data["t"].ndim != 1 or n == 0:
        raise LogError(f"{path}: 't' must be a non-empty 1-D array")
    for key in ("q", "tau", "dq"):
        if key in data and (data[key].ndim != 2 or data[key].shape[0] != n):
            raise LogError(
                f"{path}: '{key}' must be {n} rows (one per time stamp), got shape "
                f"{data[key].shape}"
            )
    finite = np.all(
        [np.all(np.isfinite(v.reshape(n, -1)), axis=1) for k, v in data.items() if k != "dt"],
        axis=0,
    )
    skipped = int((~finite).sum())
    if skipped and not skip_bad:
        raise LogError(
            f"{path}: row {int(np.flatnonzero(~finite)[0])} has a value that is "
            "not finite (--skip-bad skips such rows)"
        )
    return {k: v[finite] for k, v in data.items()}, skipped


def load_log(
    path: str | Path,
    time: str = "t",
    q: str = "q*",
    tau: str = "tau*",
    velocity: str = "dq*",
    skip_bad: bool = False,
    side: str = "master",
) -> LogData:
    """A log from CSV (columns chosen by glob patterns, sorted naturally: q1, q2, ..., q10) or
    NPZ (arrays t, q, tau, optional dq; or a run's NPZ of ``iiobs run``, whose ``side``
    estimator's inputs it takes). Rows with non-finite values are refused with their row
    number, or skipped with ``skip_bad``; time must increase."""
    path = Path(path)
    if not path.is_file():
        raise LogError(f"{path}: no such log file")
    if path.stat().st_size == 0:
        raise LogError(f"{path}: empty file")
    if path.suffix.lower() == ".npz":
        data, skipped = _read_npz(path, skip_bad, side)
        first_row = 0
    else:
        data, skipped = _read_csv(path, time, q, tau, velocity, skip_bad)
        first_row = 2
    if data["q"].shape[1] != data["tau"].shape[1]:
        raise LogError(
            f"{path}: {data['q'].shape[1]} position columns but "
            f"{data['tau'].shape[1]} torque columns"
        )
    if "dq" in data and data["dq"].shape[1] != data["q"].shape[1]:
        raise LogError(
            f"{path}: {data['dq'].shape[1]} velocity columns but "
            f"{data['q'].shape[1]} position columns"
        )
    back = np.flatnonzero(np.diff(data["t"]) <= 0)
    if back.size:
        raise LogError(f"{path}: time does not increase at row {int(back[0]) + 1 + first_row}")
    return LogData(
        data["t"], data["q"], data["tau"], data.get("dq"), str(path), skipped, data.get("dt")
    )


def check_width(log: LogData, robot) -> None:
    if log.nv != robot.nv:
        raise LogError(f"{log.source}: q has {log.nv} columns, {robot.name} has nv = {robot.nv}")
