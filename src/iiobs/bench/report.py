"""The report: RESULTS.md's tables from the measurements, and the cost-against-n figure."""

from __future__ import annotations

import os
import platform
import subprocess
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..estimators import ESTIMATORS


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    chains = [r for r in rows if r["robot"].startswith("chain_")]
    n = [r["nv"] for r in chains]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4))
    for key, label in (
        ("aba", "pinocchio.aba (Python)"),
        ("observer", "observer step"),
        ("fd", "finite-difference step"),
        ("cpp_aba", "ABA in C++"),
    ):
        a1.plot(n, [r[key] for r in chains], "o-", label=label)
    a1.set_xlabel("n (links)")
    a1.set_ylabel("time per call (us)")
    a1.grid(alpha=0.3)
    a1.legend(fontsize=8)
    a2.plot(n, [r["observer"] / r["aba"] for r in chains], "o-", label="observer step / aba")
    a2.axhline(2.0, color="k", ls=":", label="target 2x")
    a2.set_xlabel("n (links)")
    a2.set_ylabel("ratio")
    a2.set_ylim(0, 3)
    a2.grid(alpha=0.3)
    a2.legend(fontsize=8)
    fig.suptitle("per-step cost against n (generated chains)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _f(x, fmt="{:.2f}") -> str:
    return "n/a" if x is None else fmt.format(x)


#: The heading of the task-space coupling's section (``iiobs bench --only task`` replaces it).
TASK_SPACE = "## Task-space coupling"


def task_section(rows: list[dict]) -> list[str]:
    """The task-space coupling's section: its own work against its Pinocchio calls, and the
    whole control step against its floor, per pair."""
    lines = [
        f"{TASK_SPACE} (observer, ideal)",
        "",
        "Each shipped pair of unlike arms, and a like pair in task mode (positions, or pose: "
        "positions and orientations). Coupling: what the engine does for the coupling in a "
        "logged control step, both sides (each side's frame pose and Jacobian, one Pinocchio "
        "call; J J^T factored; the torque: spring, damping, null-space posture; the force "
        "clamp; the force at the frame the log shows), timed in C++ by "
        "`iiobs.native.coupling_floor` at the start poses against those Pinocchio calls alone "
        "(the fastest of 200 short runs each, interleaved). Step: the whole run's control "
        "step (compiled driver, logging every step) against the C++ floor of all its "
        "Pinocchio calls as above, which adds a frame pose and Jacobian per side and step and "
        "the logged frames' placements. Goal: within 1.3x.",
        "",
        "| pair | coupling (us) | its Pinocchio calls (us) | coupling / calls | step (us) | "
        "C++ floor (us) | step / floor |",
        "|---|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {r['pair']} | {r['coupling_us']:.2f} | {r['coupling_floor_us']:.2f} | "
        f"{r['coupling_vs_floor']:.2f} | {r['step_us']:.1f} | {r['floor_us']:.1f} | "
        f"{r['vs_floor']:.2f} |"
        for r in rows
    ]
    return lines


def report(
    rows, btimes, real, drivers, plants, batched, est, mem, sweeps, task=(), long=None
) -> str:
    cpu = platform.processor() or platform.machine()
    try:
        model = next(
            line.split(":", 1)[1].strip()
            for line in Path("/proc/cpuinfo").read_text().splitlines()
            if line.startswith("model name")
        )
    except (OSError, StopIteration):
        model = cpu
    import scipy

    lines = [
        "# iiobs benchmarks",
        "",
        f"Machine: {model}, {os.cpu_count()} cores; {platform.system()} {platform.release()}.",
        f"Python {platform.python_version()}, pinocchio {pin.__version__}, numpy {np.__version__}, "
        f"scipy {scipy.__version__}; the engine built with `{_compiler()}`.",
        f"Made by `iiobs bench` on {time.strftime('%Y-%m-%d')}; every figure is a median (a "
        "minimum, for whole runs) over repetitions in this one run. Ratios are to the C++ time "
        "of the same Pinocchio calls, or to the bare `pinocchio.aba` Python call, on the same "
        "models in the same run; absolute times are this machine's.",
        "",
        "## Control step per realism preset and estimator (1 kHz, RK4 plant at 0.5 ms)",
        "",
        "A whole run of each pair's default scenario with every estimator at its default knobs, "
        "in the compiled driver, logging every step (under realism the log adds the torque "
        "model residual, one RNEA per side). Floor: the Pinocchio calls the step "
        "makes (`iiobs.bench.calls_per_step`), each timed in C++ by `iiobs.native.floor` on the "
        "same models. Goals: each step within 2x its floor; each realism step within 1.3x the "
        "ideal step of the same pair and estimator.",
        "",
        "| pair | realism | estimator | step (us) | C++ floor (us) | step / floor | "
        "step / ideal step |",
        "|---|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {r['pair']} | {r['realism']} | {r['estimator']} | {r['step_us']:.1f} | "
        f"{r['floor_us']:.1f} | {r['vs_floor']:.2f} | {r['vs_ideal']:.2f} |"
        for r in real
    ]
    worst_floor = max(real, key=lambda r: r["vs_floor"])
    worst_ideal = max(real, key=lambda r: r["vs_ideal"])
    lines += [
        "",
        f"Worst step / floor: {worst_floor['vs_floor']:.2f} ({worst_floor['pair']}, "
        f"{worst_floor['realism']}, {worst_floor['estimator']}); worst realism step / "
        f"ideal step: {worst_ideal['vs_ideal']:.2f} ({worst_ideal['pair']}, "
        f"{worst_ideal['realism']}, {worst_ideal['estimator']}).",
        "",
    ]
    if task:
        lines += [*task_section(list(task)), ""]
    lines += [
        "## The Python driver (observer, ideal)",
        "",
        'The same run stepped from Python (`engine="python"`: the same C++ functions, '
        "called step by step), and with the observer behind a Python class of one's own "
        "(which always takes the Python driver).",
        "",
        "| pair | compiled driver (us) | Python driver (us) | a Python estimator class (us) |",
        "|---|---|---|---|",
    ]
    lines += [
        f"| {r['pair']} | {r['compiled_us']:.1f} | {r['python_us']:.1f} "
        f"(x{r['python_us'] / r['compiled_us']:.2f}) | {r['own_class_us']:.1f} "
        f"(x{r['own_class_us'] / r['compiled_us']:.2f}) |"
        for r in drivers
    ]
    lines += [
        "",
        "## Plant integrators (observer, ideal)",
        "",
        f"A whole {plants[0]['seconds']:.0f} s run per pair and integrator, with the "
        "scenario's logging; floor as above.",
        "",
        "| pair | plant | log every | step (us) | C++ floor (us) | ratio | real-time factor |",
        "|---|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {r['pair']} | {r['plant']} | {r['log_every']} | {r['step_us']:.1f} | "
        f"{r['floor_us']:.1f} | {r['ratio']:.2f} | {r['realtime_factor']:.1f} |"
        for r in plants
    ]
    lines += [
        "",
        "## Batches (panda pairs, typical realism, log every 10)",
        "",
        "K runs, each its own draw of the typical preset (plant errors, friction, sensors, "
        "channels), advanced in one call of the engine; per-run cost of a control step.",
        "",
        "| K | per-run step (us) | vs K = 1 |",
        "|---|---|---|",
    ]
    lines += [f"| {r['k']} | {r['per_run_us']:.1f} | {r['vs_single']:.2f} |" for r in batched]
    lines += [
        "",
        "## Per-step cost through the Python API",
        "",
        "One `step` call of the observer and of the first-order finite difference on a "
        "robot, against one `pinocchio.aba` Python call and one ABA in C++ on the same "
        "model (`iiobs.native.floor`, median of 7 x 20000 calls).",
        "",
        "| robot | nv | aba C++ (us) | aba Python (us) | observer step (us) | observer / aba | "
        "FD step (us) | FD / aba |",
        "|---|---|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {r['robot']} | {r['nv']} | {_f(r['cpp_aba'])} | {r['aba']:.2f} | "
        f"{r['observer']:.2f} | {r['observer'] / r['aba']:.2f} | {r['fd']:.2f} | "
        f"{r['fd'] / r['aba']:.2f} |"
        for r in rows
    ]
    if est:
        lines += [
            "",
            "Every estimator at its default knobs: microseconds per `step`, and in "
            "brackets the ratio to one `pinocchio.aba` Python call on the same model.",
            "",
            "| robot | nv | aba (us) | " + " | ".join(ESTIMATORS) + " |",
            "|---|---|---|" + "---|" * len(ESTIMATORS),
        ]
        lines += [
            f"| {r['robot']} | {r['nv']} | {r['aba']:.2f} | "
            + " | ".join(f"{r[k]:.2f} ({r[k] / r['aba']:.1f})" for k in ESTIMATORS)
            + " |"
            for r in est
        ]
    lines += [
        "",
        "## Bounds estimation",
        "",
        "Default search (no budget); the second call reads the bounds cache.",
        "",
        "| robot | nv | seconds | second call (s) | samples of M | samples of C | evaluations |",
        "|---|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {b['robot']} | {b['nv']} | {b['seconds']:.2f} | {b['cached_seconds']:.3f} | "
        f"{b['samples']} | {b['coriolis_samples']} | {b['evaluations']} |"
        for b in btimes
    ]
    if sweeps:
        lines += [
            "",
            "## Sweep throughput",
            "",
            f"One grid of {sweeps[0]['points']} points (the paper's scenario under typical "
            "realism, one seed each), start-up of each executor included.",
            "",
            "| executor | seconds | points per minute | vs the local pool |",
            "|---|---|---|---|",
        ]
        lines += [
            f"| {r['executor']} | {r['seconds']:.1f} | {r['per_minute']:.1f} | "
            + (f"{100 * r['overhead']:+.0f} %" if "overhead" in r else "")
            + " |"
            for r in sweeps
        ]
    lines += [
        "",
        "## Memory",
        "",
        f"{mem['seconds']:.0f} s of the paper's scenario at 1 kHz, logging every "
        f"{mem['log_every']} steps ({mem['samples']} samples): the time series take "
        f"{mem['log_mb']:.1f} MB (budget: 64 MB; logging every step would take 10 times "
        f"that). The run raised the process's peak RSS by {mem['growth_mb']:.1f} MB, to "
        f"{mem['peak_rss_mb']:.0f} MB (Python, numpy and Pinocchio included). Delay "
        "channels keep only the samples a later read can need.",
        "",
        *(["## Long runs", "", long_run_table(long), ""] if long else []),
        "![cost against n](cost_vs_n.png)",
        "",
    ]
    return "\n".join(lines)


def long_run_table(rows: list[dict]) -> str:
    """The table of :func:`iiobs.bench.long_run.long_run` rows: memory, wall time against the
    simulation's, bytes per simulated second of each format."""
    lines = [
        "`iiobs run panda --duration S` (both feedbacks, the logs streamed to disk) against "
        "the same two runs with their logs dropped, each in a fresh process on this machine "
        "at the same time of day; peak RSS is the process's high-water mark (Python, numpy, "
        "Pinocchio, Arrow and matplotlib included).",
        "",
        "| simulated s | run: wall s | peak RSS MB | simulation alone: wall s | peak RSS MB "
        "| wall ratio | Parquet B/s | CSV as written B/s | CSV full rate B/s | NPZ B/s |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        full, sim, size = r["full"], r["simulation"], r["bytes_per_s"]
        lines.append(
            f"| {r['seconds']:g} | {full['wall_s']:.1f} | {full['peak_rss_mb']:.0f} | "
            f"{sim['wall_s']:.1f} | {sim['peak_rss_mb']:.0f} | {r['wall_ratio']:.2f} | "
            f"{size['parquet'] / 1e3:.0f} k | {size['csv_written'] / 1e3:.0f} k | "
            f"{size['csv_full_rate'] / 1e3:.0f} k | {size['npz'] / 1e3:.0f} k |"
        )
    return "\n".join(lines)


def live_run_table(rows: list[dict]) -> str:
    """The table of :func:`iiobs.bench.live_run.live_run` rows: each side's memory, the
    session's, wall time against the simulated duration, bytes per simulated second of each
    side's files."""
    lines = [
        "`iiobs live panda --duration S --feedback observer` (two `iiobs serve` processes on "
        "loopback, each appending its log as it runs; then the session merges their logs, runs "
        "the simulated run it compares with and writes the run folder), in a fresh process, "
        "watchdogs at 0.2 s; peak RSS is each process's high-water mark.",
        "",
        "| simulated s | wall s | wall / simulated | master: peak RSS MB | slave: peak RSS MB "
        "| session: peak RSS MB | master log B/s | slave log B/s | timing logs B/s (each) "
        "| deadline misses (master / slave) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        m, s = r["sides"]["master"], r["sides"]["slave"]
        lines.append(
            f"| {r['seconds']:g} | {r['wall_s']:.1f} | {r['wall_ratio']:.3f} | "
            f"{m['peak_rss_mb']:.0f} | {s['peak_rss_mb']:.0f} | {r['session_peak_rss_mb']:.0f} | "
            f"{m['log_bytes_per_s'] / 1e3:.0f} k | {s['log_bytes_per_s'] / 1e3:.0f} k | "
            f"{m['timing_bytes_per_s'] / 1e3:.0f} k / {s['timing_bytes_per_s'] / 1e3:.0f} k | "
            f"{m['deadline_misses']} / {s['deadline_misses']} |"
        )
    return "\n".join(lines)


def _compiler() -> str:
    from ..native.build import compiler

    out = subprocess.run([compiler(), "--version"], capture_output=True, text=True).stdout
    return out.splitlines()[0] if out else compiler()
