"""Observer against state feedback and finite differences on real arms: one table, figures.

Each arm (or master/slave pair) runs its default scenario (see :func:`iiobs.scenario.arm_scenario`)
three times, with state feedback, the augmented I&I observer and finite difference + low-pass.
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import numpy as np

from .errors import IiobsError
from .scenario import FEEDBACKS, arm_scenario, resolve, simulate
from .teleop import TeleopResult

COLUMNS = ("robot", "nv", "estimator", "rate_hz", "lam1", "lam2", "c", "kx_min", "kx_max",
           "ks_max", "sync_error_rms", "sync_error_max", "est_error_rms",
           "est_error_max_after_0p5s", "torque_peak", "contact_time", "released",
           "max_joint_motion", "stable", "wall_s", "realtime_factor")


def parse_pairs(sources: list[str], pairs: list[str]) -> list[tuple[str, str | None]]:
    """Arms as (master, slave or None); ``MASTER=SLAVE`` entries add a pair."""
    entries: list[tuple[str, str | None]] = [(s, None) for s in sources]
    for pair in pairs:
        master, sep, slave = pair.partition("=")
        if not sep or not master or not slave:
            raise IiobsError(f"--slave-of takes MASTER=SLAVE, got {pair!r}")
        entries.append((master, slave))
    if not entries:
        raise IiobsError("compare needs at least one robot")
    return entries


def _row(label: str, res: TeleopResult, rate_hz: float) -> dict:
    m, b = res.metrics, res.info["bounds_master"]
    return {
        "robot": label, "nv": res.info["nv"], "estimator": res.info["feedback"],
        "rate_hz": rate_hz, "lam1": b["lam1"], "lam2": b["lam2"], "c": b["c"],
        "kx_min": m.get("kx_min"), "kx_max": m.get("kx_max"), "ks_max": m.get("ks_max"),
        "sync_error_rms": m["sync_error_rms"], "sync_error_max": m["sync_error_max"],
        "est_error_rms": m.get("est_error_rms"),
        "est_error_max_after_0p5s": m.get("est_error_max_after_0p5s"),
        "torque_peak": m["torque_peak"], "contact_time": m["contact_time"],
        "released": m["released"], "max_joint_motion": m["max_joint_motion"],
        "stable": m["stable"], "wall_s": m["wall_s"], "realtime_factor": m["realtime_factor"],
    }


def _fmt(value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def write_tables(rows: list[dict], out: Path) -> tuple[Path, Path]:
    out.mkdir(parents=True, exist_ok=True)
    csv_path, md_path = out / "comparison.csv", out / "comparison.md"
    with csv_path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(_fmt(r[c]) for c in COLUMNS) + " |" for r in rows]
    md_path.write_text("\n".join(lines) + "\n")
    return csv_path, md_path


def compare(entries: list[tuple[str, str | None]], out: str | Path, duration: float | None = None,
            rate_hz: float | None = None, kx_cap: bool = False, progress: bool = True) -> list[dict]:
    """Run every arm with every estimator; write comparison.csv/.md and figures to ``out``."""
    from .plots import compare_figures

    out = Path(out)
    rows, per_arm = [], {}
    for master, slave in entries:
        scenario = arm_scenario(master)
        if rate_hz is not None:
            scenario.values["control"]["rate_hz"] = float(rate_hz)
        if kx_cap:
            scenario.values["observer"]["kx_max"] = "rate"
        label = master if slave is None else f"{master}->{slave}"
        if progress:
            print(f"[{label}] resolving (bounds from the model)...", file=sys.stderr, flush=True)
        setup = resolve(scenario, slave_override=slave)
        runs = {}
        for fb in FEEDBACKS:
            runs[fb] = simulate(setup, fb, duration=duration, progress=progress)
            rows.append(_row(label, runs[fb], setup.scenario["control"]["rate_hz"]))
        per_arm[label] = runs
    write_tables(rows, out)
    compare_figures(per_arm, rows, out)
    return rows
