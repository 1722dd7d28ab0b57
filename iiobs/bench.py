"""Per-step cost against Pinocchio's own floor, scaling with n, real-time factor and memory.

``iiobs bench`` (or ``python benchmarks/run.py``) measures everything in one process and one
run, medians over repetitions, and writes ``benchmarks/RESULTS.md`` and ``cost_vs_n.png``.
Ratios to the bare ``pinocchio.aba`` call of the same run are what to quote; absolute times
belong to the machine printed with them.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import tempfile
import textwrap
import time
import timeit
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from .bounds import Bounds, cached_bounds
from .chains import write_chain
from .estimators import FiniteDifference
from .estimators import AugmentedIIObserver
from .realism.config import plant_only_table
from .robot import BUNDLED_ROBOTS_DIR, load_robot
from .scenario import arm_scenario, paper_scenario, resolve, simulate

PANDA_FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]
ARMS = [("planar_2dof", []), ("ur5", []), ("talos_arm", []), ("panda", PANDA_FINGERS),
        ("baxter", [])]
CHAINS = [2, 5, 10, 20, 35, 50]


def _median_us(fn, number: int, repeat: int) -> float:
    return float(np.median(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e6)


def _quick_bounds(robot, q) -> Bounds:
    """Constants for cost measurements only: M's eigenvalues at q and c = 1 (a step's cost
    does not depend on them)."""
    eig = np.linalg.eigvalsh(robot.mass_matrix(q))
    return Bounds(lam1=float(eig[0]), lam2=float(eig[-1]), c=1.0)


def step_costs(name: str, locked, number: int, repeat: int, teleop_seconds: float) -> dict:
    robot = load_robot(name, locked_joints=locked)
    rng = np.random.default_rng(0)
    y = robot.q_reference + 0.05 * rng.standard_normal(robot.nv)
    # non-zero torque: with u = 0 on a gravity-free arm the estimate decays into denormals,
    # which cost far more than normal floats and say nothing about a real step
    u = robot.gravity(y) + 0.1
    cfg = robot.configuration(y)
    m, d, v = robot.model, robot.data, 0.05 * np.ones(robot.nv)
    obs = AugmentedIIObserver(robot, _quick_bounds(robot, y))
    obs.reset(y, xh0=v)
    fd = FiniteDifference(robot.nv, 50.0)
    fd.reset(y)
    row = {
        "robot": name, "nv": robot.nv,
        "aba": _median_us(lambda: pin.aba(m, d, cfg, v, u), number, repeat),
        "observer": _median_us(lambda: obs.step(y, u, 1e-3), number, repeat),
        "fd": _median_us(lambda: fd.step(y, u, 1e-3), number, repeat),
    }
    row["teleop"], row["teleop_default_plant"], row["teleop_euler"] = teleop_step_us(
        name, locked, teleop_seconds)
    return row


def _arm_setup(name: str, locked):
    sc = arm_scenario(name)
    sc.values["robots"]["locked_joints"] = list(locked)
    robot = load_robot(name, locked_joints=locked)
    b = _quick_bounds(robot, robot.q_reference)
    sc.values["observer"]["bounds"] = {"lam1": b.lam1, "lam2": b.lam2, "c": b.c}
    # One scalar p (and Eq. 14's k = 0.2 p, with omega = p / 2) scaled to the lightest mode
    # keeps even a 50-link chain's sampled loop stable at 1 kHz (per-joint inertia scaling does
    # not: M_jj can exceed lam1 by 1e4 there); a step's cost does not depend on the gains.
    sc.values["control"]["p"] = 100.0 * b.lam1
    sc.values["control"]["omega_master"] = sc.values["control"]["omega_slave"] = 50.0 * b.lam1
    # Held gravity compensation destabilises the lightest links of long chains at 1 kHz; the
    # gravity term is computed all the same, so gravity off costs the same.
    sc.values["robots"]["gravity"] = False
    sc.values["control"]["log_every"] = 100
    return sc


def teleop_step_us(name: str, locked, seconds: float) -> tuple[float, float, float]:
    """Wall time per 1 kHz control step (two observers, two P+d controllers, two delay
    lookups, human and wall forces, both plants): RK4 plant at the control rate, RK4 at the
    default plant step, semi-implicit Euler at the control rate."""
    sc = _arm_setup(name, locked)
    out = []
    for plant_dt, integrator in ((1e-3, "rk4"), ("auto", "rk4"), (1e-3, "semi_implicit_euler")):
        sc.values["control"]["plant_dt"] = plant_dt
        sc.values["control"]["integrator"] = integrator
        setup = resolve(sc)
        runs = [simulate(setup, "observer", duration=seconds) for _ in range(3)]
        for r in runs:
            if r.diverged:
                raise RuntimeError(f"{name}: benchmark scenario diverged at {r.diverged}")
        out.append(float(np.median([r.info["wall_clock_s"] / r.info["duration"]
                                    for r in runs])) * 1e3)  # us per 1 ms control step
    return out[0], out[1], out[2]


def realism_costs(seconds: float) -> list[dict]:
    """Wall time per 1 kHz control step (observer feedback) under each realism preset, with
    logging every 100 steps and at every step (where the torque-residual log costs an ABA and
    an RNEA per side), and its ratio to the ideal step of the same logging: all in the Python
    loop, which is where joint sensors and packet channels run; and the compiled loop's ideal
    step beside it."""
    from .realism import PRESET_NAMES
    from .scenario import prepare_run

    rows = []
    for label, make in (("paper (planar_2dof)", paper_scenario),
                        ("panda (7 DOF)", lambda: arm_scenario("panda"))):
        for log_every in (100, 1):
            ideal = None
            for preset in PRESET_NAMES:
                sc = make().with_realism(preset)
                sc.values["control"]["log_every"] = log_every
                setup = resolve(sc)
                walls = []
                for _ in range(3):
                    run = prepare_run(setup, "observer", seconds)
                    walls.append(run.tele.run(run.plan, run.tele.start(run.plan, **run.initial),
                                              engine="python").info["wall_clock_s"])
                us = float(np.median(walls)) / seconds * 1e3
                ideal = us if preset == "ideal" else ideal
                row = {"scenario": label, "log_every": log_every, "realism": preset,
                       "step_us": us, "ratio": us / ideal}
                if preset == "ideal":
                    row["compiled_us"] = float(np.median([
                        simulate(setup, "observer", duration=seconds).info["wall_clock_s"]
                        for _ in range(3)])) / seconds * 1e3
                rows.append(row)
    return rows


def estimator_costs(names, number: int, repeat: int) -> list[dict]:
    """Per-step cost of every estimator at its default knobs, against one Python ABA call."""
    from .estimators import ESTIMATORS, build

    rows = []
    for name, locked in names:
        robot = load_robot(name, locked_joints=locked)
        rng = np.random.default_rng(0)
        y = robot.q_reference + 0.05 * rng.standard_normal(robot.nv)
        u = robot.gravity(y) + 0.1  # non-zero: see step_costs
        cfg, v = robot.configuration(y), 0.05 * np.ones(robot.nv)
        m, d = robot.model, robot.data
        row = {"robot": name, "nv": robot.nv,
               "aba": _median_us(lambda: pin.aba(m, d, cfg, v, u), number, repeat)}
        observer = {"bounds": _quick_bounds(robot, y)}
        for kind in ESTIMATORS:
            est = build(kind, robot, {}, observer, rate_hz=1000.0)
            est.reset(y, xh0=v)
            row[kind] = _median_us(lambda: est.step(y, u, 1e-3), number, repeat)
        rows.append(row)
    return rows


def bounds_times(names) -> list[dict]:
    """Seconds of the default bounds search per robot, and of a second, cached call."""
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        cache = os.environ.get("IIOBS_CACHE_DIR")
        os.environ["IIOBS_CACHE_DIR"] = tmp
        try:
            for name, locked in names:
                robot = load_robot(name, locked_joints=locked)
                start = time.perf_counter()
                b = cached_bounds(robot)
                seconds = time.perf_counter() - start
                start = time.perf_counter()
                cached_bounds(load_robot(name, locked_joints=locked))
                rows.append({"robot": Path(name).stem, "nv": robot.nv, "seconds": seconds,
                             "cached_seconds": time.perf_counter() - start,
                             "samples": b.search.samples,
                             "coriolis_samples": b.search.coriolis_samples,
                             "evaluations": b.search.evaluations})
        finally:
            if cache is None:
                del os.environ["IIOBS_CACHE_DIR"]
            else:
                os.environ["IIOBS_CACHE_DIR"] = cache
    return rows


def sweep_throughput(points: int = 8, seconds: float = 2.0) -> list[dict]:
    """Points per minute of one grid (the paper's scenario, ``seconds`` per run, realism
    typical, one seed per point) on 1 and 2 local processes and a 2-process Dask
    LocalCluster; each executor's start-up included, as a user pays it."""
    from .sweep import parse_sweep, run_sweep

    sweep = parse_sweep({"duration": seconds, "base": {"control": {"log_every": 10}},
                         "axes": {"realism": ["typical"], "seed": list(range(points))}},
                        "bench sweep")
    from distributed import LocalCluster

    rows = []

    def timed(label: str, workers: int, dask: str | None) -> None:
        with tempfile.TemporaryDirectory() as tmp:
            start = time.perf_counter()
            run_sweep(sweep, tmp, workers=workers, dask=dask, progress=False)
            wall = time.perf_counter() - start
        rows.append({"executor": label, "points": points, "seconds": wall,
                     "per_minute": 60 * points / wall})

    timed("local, 1 process", 1, None)
    timed("local, 2 processes", 2, None)
    timed("Dask LocalCluster, 2 processes (started by the sweep)", 2, "local")
    # a cluster that is already up, as a user's cluster is: its address, no start-up timed
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        timed("Dask cluster already running, 2 workers", 2, cluster.scheduler_address)
    for row in rows[2:]:
        row["overhead"] = row["seconds"] / rows[1]["seconds"] - 1
    return rows


#: Arm pairs of the control-step table: (label, scenario maker).
PAIRS = (("paper (planar_2dof)", paper_scenario), ("ur5 (6 DOF)", lambda: arm_scenario("ur5")),
         ("panda (7 DOF)", lambda: arm_scenario("panda")))
#: (label, plant_dt, integrator) of the control-step table.
PLANTS = (("RK4, plant at 0.5 ms (default)", "auto", "rk4"), ("RK4, plant at 1 ms", 1e-3, "rk4"),
          ("semi-implicit Euler, plant at 1 ms", 1e-3, "semi_implicit_euler"))


def calls_per_step(tele, plan) -> dict[str, dict[str, float]]:
    """Pinocchio calls per control step, per side ("master", "slave"), as the loop makes them:
    the plant's ABA at each integrator stage and the interaction frame's Jacobian at each but
    the first (which reuses the control instant's), the observer's ABA, gravity compensation,
    and what logging adds every ``log_every`` steps (CRBA for the energies, a frame placement
    without an interaction frame, the torque residual's ABA and RNEA under realism)."""
    stages = (4 if plan.integrator == "rk4" else 1) * plan.substeps
    out = {}
    for role, side, force in (("master", tele.master, tele.human), ("slave", tele.slave, tele.wall)):
        log = 1.0 / plan.log_every
        residual = log if tele.realism is not None else 0.0
        out[role] = {
            "aba": stages + (side.estimator.name == "observer") + residual,
            "frame_jacobian": stages if force is not None else 0.0,
            "gravity": 1.0 if tele.gravity_compensation else 0.0,
            "crba": log, "frame_position": 0.0 if force is not None else log,
            "rnea": residual,
        }
    return out


def floor_us(tele, plan) -> float:
    """The C++ time (us) of one control step's Pinocchio calls (:func:`calls_per_step`)."""
    from . import native

    total = 0.0
    for role, counts in calls_per_step(tele, plan).items():
        side = getattr(tele, role)
        r = side.robot
        q = r.configuration(r.q_reference)
        v, tau = np.full(r.nv, 0.05), np.full(r.nv, 0.1)
        per_call = native.floor(side.model, q, v, tau, side.frame_id)
        total += sum(counts[name] * per_call[name] for name in counts)
    return total


def control_step_costs(seconds: float, python_seconds: float) -> list[dict]:
    """Per arm pair and plant integrator: the control step (us) of a whole run of ``seconds``
    with the scenario's logging (the compiled loop), its real-time factor, the C++ floor of its
    calls and the ratio; and the Python loop's step on a ``python_seconds`` run."""
    from .scenario import prepare_run

    rows = []
    for label, make in PAIRS:
        for plant, plant_dt, integrator in PLANTS:
            sc = make()
            sc.values["control"]["plant_dt"] = plant_dt
            sc.values["control"]["integrator"] = integrator
            setup = resolve(sc)
            simulate(setup, "observer", duration=0.01)  # compiled code and handles loaded
            res = simulate(setup, "observer", duration=seconds)
            if res.diverged:
                raise RuntimeError(f"{label}: benchmark run diverged at {res.diverged}")
            run = prepare_run(setup, "observer", seconds)
            step = res.info["wall_clock_s"] / run.plan.steps * 1e6
            floor = floor_us(run.tele, run.plan)
            row = {"pair": label, "plant": plant, "log_every": sc["control"]["log_every"],
                   "engine": res.info["engine"], "step_us": step, "floor_us": floor,
                   "ratio": step / floor, "realtime_factor": res.info["realtime_factor"],
                   "seconds": seconds}
            if plant_dt == "auto":
                short = prepare_run(setup, "observer", python_seconds)
                py = short.tele.run(short.plan, short.tele.start(short.plan, **short.initial),
                                    engine="python")
                row["python_step_us"] = py.info["wall_clock_s"] / short.plan.steps * 1e6
            rows.append(row)
    return rows


def batched_costs(ks=(1, 16, 64, 256), seconds: float = 0.5, python_seconds: float = 0.5) -> list[dict]:
    """Per-run control step (us) of K panda pairs in one lockstep batch (each its own draw
    of typical realism's plant errors and friction, sensors and channels ideal), against the
    compiled single run (K = 1) and the Python loop's single run of the same point."""
    from .scenario import prepare_run, run_prepared

    def setup_of(seed: int):
        sc = arm_scenario("panda")
        sc.values["control"]["log_every"] = 10
        return resolve(replace(sc, realism_table=plant_only_table("typical", seed)))

    setups = [setup_of(seed) for seed in range(max(ks))]
    run_prepared([prepare_run(setups[0], "observer", 0.01)])  # compiled code loaded
    one = prepare_run(setups[0], "observer", python_seconds)
    py = one.tele.run(one.plan, one.tele.start(one.plan, **one.initial), engine="python")
    python_us = py.info["wall_clock_s"] / one.plan.steps * 1e6
    rows = []
    for k in ks:
        runs = [prepare_run(setups[i], "observer", seconds) for i in range(k)]
        start = time.perf_counter()
        results = run_prepared(runs)
        wall = time.perf_counter() - start
        if any(r.diverged for r in results):
            raise RuntimeError("a batched benchmark run diverged")
        per_run = wall / k / runs[0].plan.steps * 1e6
        rows.append({"k": k, "per_run_us": per_run, "python_us": python_us})
    for row in rows:
        row["vs_single"] = row["per_run_us"] / rows[0]["per_run_us"]
        row["vs_python"] = row["per_run_us"] / python_us
    return rows


_MEMORY_SCRIPT = textwrap.dedent("""
    import json, sys
    from iiobs.scenario import paper_scenario, resolve, simulate

    def peak_mb():
        # VmHWM, not ru_maxrss: Linux carries ru_maxrss over from the parent across fork
        for line in open("/proc/self/status"):
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
        raise RuntimeError("no VmHWM in /proc/self/status")

    sc = paper_scenario()
    sc.values["control"]["plant_dt"] = 1e-3
    sc.values["control"]["log_every"] = int(sys.argv[2])
    setup = resolve(sc)
    simulate(setup, "observer", duration=0.01)  # imports and compiled kernels loaded
    before = peak_mb()
    res = simulate(setup, "observer", duration=float(sys.argv[1]))
    peak = peak_mb()
    size = sum(a.nbytes for a in res.series.values()) + res.t.nbytes
    print(json.dumps({"peak_rss_mb": peak, "growth_mb": peak - before,
                      "log_mb": size / 2**20,
                      "samples": int(res.t.size), "stable": res.diverged is None}))
""")


def memory(seconds: float, log_every: int) -> dict:
    """Peak RSS growth of a long observer run of the paper's scenario, in a fresh process."""
    out = subprocess.run([sys.executable, "-c", _MEMORY_SCRIPT, str(seconds), str(log_every)],
                         capture_output=True, text=True, check=True)
    row = json.loads(out.stdout)
    row.update(seconds=seconds, log_every=log_every)
    return row


def cpp_aba_floor(robots: dict) -> tuple[dict[str, float], str]:
    """One ABA in C++ per robot (its model as Python has it, locked joints included), timed by
    iiobs.native's loop. Returns ({robot: us}, note); empty when the library is unavailable."""
    from . import native

    if not native.load():
        return {}, f"C++ floor not measured: {native.unavailable_reason()}"
    times = {}
    for name, robot in robots.items():
        q = robot.configuration(robot.q_reference)
        times[name] = native.floor(robot.model, q, np.full(robot.nv, 0.05),
                                   np.full(robot.nv, 0.1), robot.frame_index)["aba"]
    return times, ("C++ column: iiobs.native's timing loop (g++ -O3 against the pin wheel's "
                   "libpinocchio), median of 7 x 20000 calls")


def _plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    chains = [r for r in rows if r["robot"].startswith("chain_")]
    n = [r["nv"] for r in chains]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4))
    for key, label in (("aba", "pinocchio.aba (Python)"), ("observer", "observer step"),
                       ("fd", "finite-difference step"), ("cpp_aba", "ABA in C++"),
                       ("teleop", "teleop control step / 10")):
        vals = [r.get(key) for r in chains]
        if all(v is not None for v in vals):
            scale = 0.1 if key == "teleop" else 1.0
            a1.plot(n, np.array(vals) * scale, "o-", label=label)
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


def run(out: Path, quick: bool = False) -> str:
    number, repeat = (2000, 5) if quick else (20000, 7)
    teleop_s = 0.3 if quick else 1.0
    names = ARMS + [(f"chain_{n}", []) for n in CHAINS]
    print(f"per-step costs ({len(names)} robots)...", file=sys.stderr, flush=True)
    rows = [step_costs(name, locked, number, repeat, teleop_s) for name, locked in names]
    print("C++ floor...", file=sys.stderr, flush=True)
    cpp, cpp_note = cpp_aba_floor({name: load_robot(name, locked_joints=locked)
                                   for name, locked in names})
    for r in rows:
        r["cpp_aba"] = cpp.get(r["robot"])
    print("bounds estimation...", file=sys.stderr, flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        chains = [(str(write_chain(n, tmp)), []) for n in (2, 5, 10, 20, 30, 40, 50)]
        btimes = bounds_times([("planar_2dof", []), ("ur5", []), ("panda", PANDA_FINGERS),
                               ("talos_arm", [])] + chains)
    print("control step against its C++ floor (40 s runs)...", file=sys.stderr, flush=True)
    control = control_step_costs(4.0 if quick else 40.0, 0.5 if quick else 2.0)
    print("lockstep batches...", file=sys.stderr, flush=True)
    batched = batched_costs((1, 4, 16) if quick else (1, 16, 64, 256), 0.2 if quick else 0.5)
    print("estimators...", file=sys.stderr, flush=True)
    est = estimator_costs([("planar_2dof", []), ("panda", PANDA_FINGERS), ("chain_20", [])],
                          number // 4, repeat)
    print("realism layer...", file=sys.stderr, flush=True)
    real = realism_costs(0.5 if quick else 3.0)
    print("memory of a long run...", file=sys.stderr, flush=True)
    mem = memory(60.0 if quick else 600.0, 10)
    print("sweep throughput...", file=sys.stderr, flush=True)
    sweeps = sweep_throughput(4 if quick else 8, 1.0 if quick else 3.0)
    text = report(rows, btimes, control, batched, mem, cpp_note, real, est, sweeps)
    out.mkdir(parents=True, exist_ok=True)
    (out / "RESULTS.md").write_text(text)
    _plot(rows, out / "cost_vs_n.png")
    return text


def _f(x, fmt="{:.2f}") -> str:
    return "n/a" if x is None else fmt.format(x)


def report(rows, btimes, control, batched, mem, cpp_note, real, est=(), sweeps=()) -> str:
    cpu = platform.processor() or platform.machine()
    try:
        model = next(line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                     if line.startswith("model name"))
    except (OSError, StopIteration):
        model = cpu
    import numba
    import scipy

    lines = [
        "# iiobs benchmarks",
        "",
        f"Machine: {model}, {os.cpu_count()} cores; {platform.system()} {platform.release()}.",
        f"Python {platform.python_version()}, pinocchio {pin.__version__}, numpy {np.__version__}, "
        f"scipy {scipy.__version__}, numba {numba.__version__}.",
        f"Made by `iiobs bench` on {time.strftime('%Y-%m-%d')}; every figure is a median over "
        "repetitions in this one run. Ratios are to the bare `pinocchio.aba` Python call on the "
        "same model in the same run; absolute times are this machine's.",
        "",
        "## Per-step cost",
        "",
        "| robot | nv | aba C++ (us) | aba Python (us) | observer step (us) | observer / aba | "
        "FD step (us) | FD / aba | teleop step, RK4 plant at 1 kHz (us) | teleop / aba | "
        "teleop step, RK4 at 0.5 ms (us) | teleop step, Euler at 1 kHz (us) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['robot']} | {r['nv']} | {_f(r['cpp_aba'])} | {r['aba']:.2f} | "
            f"{r['observer']:.2f} | {r['observer'] / r['aba']:.2f} | {r['fd']:.2f} | "
            f"{r['fd'] / r['aba']:.2f} | {r['teleop']:.1f} | {r['teleop'] / r['aba']:.1f} | "
            f"{r['teleop_default_plant']:.1f} | {r['teleop_euler']:.1f} |"
        )
    lines += ["", cpp_note + ".", "",
              "The teleop step is one 1 kHz control step of a master/slave pair of the robot: two "
              "observer steps, two P+d torques with gravity compensation, two delay-channel "
              "lookups, the human and wall forces, and both plants integrated with RK4 over the "
              "step (one RK4 step when the plant runs at the control rate, two at the default "
              "0.5 ms; or one semi-implicit Euler step), with logging every 100 steps.", "",
              "## Bounds estimation", "",
              "Default search (no budget); the second call reads the bounds cache.", "",
              "| robot | nv | seconds | second call (s) | samples of M | samples of C | "
              "evaluations |", "|---|---|---|---|---|---|---|"]
    lines += [f"| {b['robot']} | {b['nv']} | {b['seconds']:.2f} | {b['cached_seconds']:.3f} | "
              f"{b['samples']} | {b['coriolis_samples']} | {b['evaluations']} |" for b in btimes]
    lines += ["", "## Control step against the C++ floor of its calls (observer feedback, 1 kHz)",
              "", "A whole run of each scenario with its default logging, in the compiled loop "
              "(`iiobs.lockstep`). Floor: the Pinocchio calls one control step makes (the "
              "plant's ABA at each integrator stage and the interaction frame's Jacobian, the "
              "observer's ABA, gravity compensation, logging's CRBA; `iiobs.bench.calls_per_step`), "
              "each timed in C++ by `iiobs.native.floor` on the same models in this run. Goals: "
              "ratio <= 2; >= 30x real time.", "",
              "| pair | plant | log every | step (us) | C++ floor (us) | ratio | real-time factor "
              "| Python loop step (us) |", "|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r['pair']} | {r['plant']} | {r['log_every']} | {r['step_us']:.1f} | "
              f"{r['floor_us']:.1f} | {r['ratio']:.2f} | {r['realtime_factor']:.1f} | "
              + (f"{r['python_step_us']:.0f} (x{r['python_step_us'] / r['step_us']:.1f})"
                 if "python_step_us" in r else "") + " |" for r in control]
    lines += ["", f"Real-time factor over a {control[0]['seconds']:.0f} s run; the Python loop "
              "(still the one for joint sensors, packet channels and the other estimators) on a "
              "short run of the same scenario, with its ratio to the compiled step.", "",
              "## Lockstep batches (panda pair, 1 kHz, RK4 at 0.5 ms, log every 10)", "",
              "K runs, each its own draw of the typical preset's plant errors and friction "
              "(sensors and channels ideal), advanced in one compiled loop; per-run cost of a "
              "control step. Goal: at K = 64, at most a fifth of the single-run step.", "",
              "| K | per-run step (us) | vs compiled single run (K = 1) | vs Python-loop single "
              "run |", "|---|---|---|---|"]
    lines += [f"| {r['k']} | {r['per_run_us']:.1f} | {r['vs_single']:.2f} | "
              f"{r['vs_python']:.3f} |" for r in batched]
    lines += ["", f"Python-loop single run of the same point: {batched[0]['python_us']:.0f} us "
              "per step."]
    if est:
        from .estimators import ESTIMATORS

        lines += ["", "## Per-step cost of every estimator (default knobs)", "",
                  "Microseconds per `step`, and in brackets the ratio to one `pinocchio.aba` "
                  "Python call on the same model in this run.", "",
                  "| robot | nv | aba (us) | " + " | ".join(ESTIMATORS) + " |",
                  "|---|---|---|" + "---|" * len(ESTIMATORS)]
        lines += [f"| {r['robot']} | {r['nv']} | {r['aba']:.2f} | "
                  + " | ".join(f"{r[k]:.2f} ({r[k] / r['aba']:.1f})" for k in ESTIMATORS) + " |"
                  for r in est]
    lines += ["", "## Cost of the realism layer (observer feedback, RK4 plant at 0.5 ms)", "",
              "Sensors (noise, quantization, jitter, stale and dropped samples, torque errors), "
              "perturbed plants with friction, and packet channels, against the ideal step of "
              "the same logging, all in the Python loop (where joint sensors and packet channels "
              "run); the compiled loop's ideal step beside it. Logging every step adds the "
              "torque model residual (one ABA and one RNEA per side).", "",
              "| scenario | log every | realism | control step, Python loop (us) | ratio to ideal "
              "| compiled loop, ideal (us) |", "|---|---|---|---|---|---|"]
    lines += [f"| {r['scenario']} | {r['log_every']} | {r['realism']} | {r['step_us']:.1f} | "
              f"{r['ratio']:.2f} | " + (f"{r['compiled_us']:.1f}" if "compiled_us" in r else "")
              + " |" for r in real]
    if sweeps:
        lines += ["", "## Sweep throughput", "",
                  f"One grid of {sweeps[0]['points']} points (the paper's scenario under typical "
                  "realism, one seed each), start-up of each executor included.", "",
                  "| executor | seconds | points per minute | vs the local pool |",
                  "|---|---|---|---|"]
        lines += [f"| {r['executor']} | {r['seconds']:.1f} | {r['per_minute']:.1f} | "
                  + (f"{100 * r['overhead']:+.0f} %" if "overhead" in r else "") + " |"
                  for r in sweeps]
    lines += ["", "## Memory", "",
              f"{mem['seconds']:.0f} s of the paper's scenario at 1 kHz, logging every "
              f"{mem['log_every']} steps ({mem['samples']} samples): the time series take "
              f"{mem['log_mb']:.1f} MB (budget: 64 MB; logging every step would take 10 times "
              f"that). The run raised the process's peak RSS by {mem['growth_mb']:.1f} MB, to "
              f"{mem['peak_rss_mb']:.0f} MB (Python, numpy, Pinocchio and numba included). "
              "Delay channels keep only dbar / dt + 2 samples.", "",
              "![cost against n](cost_vs_n.png)", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    import argparse

    parser = argparse.ArgumentParser(prog="iiobs bench", description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(BUNDLED_ROBOTS_DIR.parent / "benchmarks"))
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (a smoke run)")
    args = parser.parse_args(argv)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        print(f"iiobs bench: error: --out {out}: exists and is not a folder", file=sys.stderr)
        return 2
    print(run(out, quick=args.quick))
    return 0
