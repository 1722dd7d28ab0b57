"""Per-step cost against Pinocchio's own floor, scaling with n, real-time factor and memory.

``iiobs bench`` (or ``python benchmarks/run.py``) measures everything in one process and one
run, medians (or minima, for whole runs) over repetitions, and writes ``RESULTS.md`` and
``cost_vs_n.png`` (default: the ``benchmarks/`` folder of the working directory). Ratios to the
C++ time of the same Pinocchio calls, or to the bare ``pinocchio.aba`` call, in the same run are
what to quote; absolute times belong to the machine printed with them.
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
from pathlib import Path

import numpy as np
import pinocchio as pin

from . import native
from .model.bounds import Bounds, cached_bounds
from .model.chains import write_chain
from .estimators import ESTIMATORS, AugmentedIIObserver, FiniteDifference, build
from .realism import PRESET_NAMES
from .model.robot import load_robot
from .scenario import arm_scenario, paper_scenario, prepare_run, resolve, run_prepared

PANDA_FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]
ARMS = [("planar_2dof", []), ("ur5", []), ("talos_arm", []), ("panda", PANDA_FINGERS),
        ("baxter", [])]
CHAINS = [2, 5, 10, 20, 35, 50]
#: Arm pairs of the control-step tables: (label, scenario maker).
PAIRS = (("paper (planar_2dof)", paper_scenario), ("ur5 (6 DOF)", lambda: arm_scenario("ur5")),
         ("panda (7 DOF)", lambda: arm_scenario("panda")))
#: (label, plant_dt, integrator) of the plant table.
PLANTS = (("RK4, plant at 0.5 ms (default)", "auto", "rk4"), ("RK4, plant at 1 ms", 1e-3, "rk4"),
          ("semi-implicit Euler, plant at 1 ms", 1e-3, "semi_implicit_euler"))
#: The heading of benchmarks/first_contact.py's section of RESULTS.md, which bench keeps.
FIRST_CONTACT = "## First contact"
#: Pinocchio calls of one step of each estimator: (ABA, CRBA).
ESTIMATOR_CALLS = {"observer": (1, 0), "observer_dob": (1, 1), "model_kalman": (1, 0)}


def _median_us(fn, number: int, repeat: int) -> float:
    return float(np.median(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e6)


def _quick_bounds(robot, q) -> Bounds:
    """Constants for cost measurements only: M's eigenvalues at q and c = 1 (a step's cost
    does not depend on them)."""
    eig = np.linalg.eigvalsh(robot.mass_matrix(q))
    return Bounds(lam1=float(eig[0]), lam2=float(eig[-1]), c=1.0)


def step_costs(name: str, locked, number: int, repeat: int) -> dict:
    """One observer and one finite-difference step through the Python API against one
    ``pinocchio.aba`` Python call and one ABA in C++, on the same model (us)."""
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
    return {
        "robot": name, "nv": robot.nv,
        "aba": _median_us(lambda: pin.aba(m, d, cfg, v, u), number, repeat),
        "observer": _median_us(lambda: obs.step(y, u, 1e-3), number, repeat),
        "fd": _median_us(lambda: fd.step(y, u, 1e-3), number, repeat),
        "cpp_aba": native.floor(robot.model, y, v, u, robot.frame_index)["aba"],
    }


def estimator_costs(names, number: int, repeat: int) -> list[dict]:
    """Per-step cost of every estimator at its default knobs through the Python API, against
    one Python ABA call."""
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


def calls_per_step(tele, plan) -> dict[str, dict[str, float]]:
    """Pinocchio calls per control step, per side ("master", "slave"), as the engine makes
    them: the plant's ABA at each integrator stage and the interaction frame's Jacobian at each
    but the first (which reuses the control instant's), the estimator's own (the observers'
    and the model Kalman filter's ABA, the disturbance option's CRBA), gravity compensation,
    and what logging adds every ``log_every`` steps (CRBA for the energies, a frame placement
    without an interaction frame, the torque residual's RNEA under realism: its ABA is the
    plant's first one, which the step then reuses)."""
    stages = (4 if plan.integrator == "rk4" else 1) * plan.substeps
    out = {}
    for side, force in ((tele.master, tele.human), (tele.slave, tele.wall)):
        log = 1.0 / plan.log_every
        residual = log if tele.realism is not None else 0.0
        est_aba, est_crba = ESTIMATOR_CALLS.get(_kind(side.estimator), (0, 0))
        out[side.role] = {
            "aba": stages + est_aba,
            "frame_jacobian": stages if force is not None else 0.0,
            "gravity": 1.0 if tele.gravity_compensation else 0.0,
            "crba": log + est_crba, "frame_position": 0.0 if force is not None else log,
            "rnea": residual,
        }
    return out


def _kind(estimator) -> str:
    """The registry's name of an estimator (observer_dob: the observer with a disturbance
    estimate)."""
    if getattr(estimator, "disturbance_hz", None):
        return "observer_dob"
    return estimator.name


def floor_us(tele, plan) -> float:
    """The C++ time (us) of one control step's Pinocchio calls (:func:`calls_per_step`), each
    timed by :func:`iiobs.native.floor` on the run's own models."""
    total = 0.0
    for side in tele.sides:
        counts = calls_per_step(tele, plan)[side.role]
        r = side.plant
        v, tau = np.full(r.nv, 0.05), np.full(r.nv, 0.1)
        per_call = native.floor(r.model, r.q_reference, v, tau, side.frame_id, calls=5000)
        total += sum(counts[name] * per_call[name] for name in counts)
    return total


def _best_step_us(setup, feedback: str, seconds: float, repeat: int = 2,
                  engine: str = "auto") -> tuple[float, object]:
    """The control step (us) of a whole run, the best of ``repeat``; and the run."""
    best, run = np.inf, None
    for _ in range(repeat):
        prepared = prepare_run(setup, feedback, seconds)
        res = prepared.tele.run(prepared.plan, prepared.tele.start(**prepared.initial),
                                engine=engine)
        if res.diverged:
            raise RuntimeError(f"{setup.scenario.name} [{feedback}]: benchmark run diverged: "
                               f"{res.diverged}")
        best = min(best, res.info["wall_clock_s"] / prepared.plan.steps * 1e6)
        run = prepared
    return best, run


def realism_step_costs(seconds: float) -> list[dict]:
    """Per arm pair, realism preset and estimator (default knobs): the control step (us) of a
    whole run in the compiled driver with the scenario's logging, the C++ floor of its calls,
    and the ratios to the floor and to the ideal step of the same pair and estimator."""
    rows = []
    for label, make in PAIRS:
        for preset in PRESET_NAMES:
            setup = resolve(make().with_realism(preset, 1))
            for feedback in ("state",) + ESTIMATORS:
                step, run = _best_step_us(setup, feedback, seconds)
                floor = floor_us(run.tele, run.plan)
                rows.append({"pair": label, "realism": preset, "estimator": feedback,
                             "step_us": step, "floor_us": floor, "vs_floor": step / floor})
    ideal = {(r["pair"], r["estimator"]): r["step_us"] for r in rows if r["realism"] == "ideal"}
    for r in rows:
        r["vs_ideal"] = r["step_us"] / ideal[r["pair"], r["estimator"]]
    return rows


class _PythonObserver:
    """The observer behind a class of the user's own, as the Python driver runs it."""

    name = "observer"

    def __init__(self, inner) -> None:
        self.inner, self.nv = inner, inner.nv

    def reset(self, y0, xh0=None, **kwargs) -> None:
        self.inner.reset(y0, xh0, **kwargs)

    def step(self, y, u, dt, x_true=None):
        return self.inner.step(y, u, dt, x_true)

    @property
    def xh(self):
        return self.inner.xh


def python_driver_costs(seconds: float) -> list[dict]:
    """Per arm pair: the observer's ideal control step in the compiled driver, in the Python
    driver (the same C++ functions called step by step), and with the observer behind a
    Python class of one's own (what a user's estimator costs)."""
    rows = []
    for label, make in PAIRS:
        setup = resolve(make())
        compiled, _ = _best_step_us(setup, "observer", seconds)
        python, _ = _best_step_us(setup, "observer", seconds, engine="python")
        prepared = prepare_run(setup, "observer", seconds)
        for side in prepared.tele.sides:
            side.estimator = _PythonObserver(side.estimator)
        res = prepared.tele.run(prepared.plan, prepared.tele.start(**prepared.initial))
        own = res.info["wall_clock_s"] / prepared.plan.steps * 1e6
        rows.append({"pair": label, "compiled_us": compiled, "python_us": python,
                     "own_class_us": own, "engine_own": res.info["engine"]})
    return rows


def plant_costs(seconds: float) -> list[dict]:
    """Per arm pair and plant integrator: the observer's ideal control step (us) of a whole run
    of ``seconds`` with the scenario's logging, its real-time factor, the C++ floor of its calls
    and the ratio."""
    rows = []
    for label, make in PAIRS:
        for plant, plant_dt, integrator in PLANTS:
            sc = make()
            sc.values["control"]["plant_dt"] = plant_dt
            sc.values["control"]["integrator"] = integrator
            step, run = _best_step_us(resolve(sc), "observer", seconds)
            floor = floor_us(run.tele, run.plan)
            rows.append({"pair": label, "plant": plant, "log_every": sc["control"]["log_every"],
                         "step_us": step, "floor_us": floor, "ratio": step / floor,
                         "realtime_factor": 1e6 * run.plan.control_dt / step,
                         "seconds": seconds})
    return rows


def batched_costs(ks=(1, 16, 64, 256), seconds: float = 0.5) -> list[dict]:
    """Per-run control step (us) of K panda pairs in one call of the engine (each its own
    draw of typical realism: plant errors, friction, sensors, channels), against K = 1."""
    def setup_of(seed: int):
        sc = arm_scenario("panda").with_realism("typical", seed)
        sc.values["control"]["log_every"] = 10
        return resolve(sc)

    setups = [setup_of(seed) for seed in range(max(ks))]
    rows = []
    for k in ks:
        runs = [prepare_run(setups[i], "observer", seconds) for i in range(k)]
        start = time.perf_counter()
        results = run_prepared(runs)
        wall = time.perf_counter() - start
        if any(r.diverged for r in results):
            raise RuntimeError("a batched benchmark run diverged")
        rows.append({"k": k, "per_run_us": wall / k / runs[0].plan.steps * 1e6})
    for row in rows:
        row["vs_single"] = row["per_run_us"] / rows[0]["per_run_us"]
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
    from .studies.sweep import parse_sweep, run_sweep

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
    simulate(setup, "observer", duration=0.01)  # imports and the engine loaded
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


def _plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    chains = [r for r in rows if r["robot"].startswith("chain_")]
    n = [r["nv"] for r in chains]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4))
    for key, label in (("aba", "pinocchio.aba (Python)"), ("observer", "observer step"),
                       ("fd", "finite-difference step"), ("cpp_aba", "ABA in C++")):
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


def run(out: Path, quick: bool = False) -> str:
    number, repeat = (2000, 5) if quick else (20000, 7)
    names = ARMS + [(f"chain_{n}", []) for n in CHAINS]
    print(f"per-step costs ({len(names)} robots)...", file=sys.stderr, flush=True)
    rows = [step_costs(name, locked, number, repeat) for name, locked in names]
    print("bounds estimation...", file=sys.stderr, flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        chains = [(str(write_chain(n, tmp)), []) for n in (2, 5, 10, 20, 30, 40, 50)]
        btimes = bounds_times([("planar_2dof", []), ("ur5", []), ("panda", PANDA_FINGERS),
                               ("talos_arm", [])] + chains)
    print("control step per realism preset and estimator...", file=sys.stderr, flush=True)
    real = realism_step_costs(0.5 if quick else 4.0)
    print("the Python driver...", file=sys.stderr, flush=True)
    drivers = python_driver_costs(0.3 if quick else 2.0)
    print("plant integrators (40 s runs)...", file=sys.stderr, flush=True)
    plants = plant_costs(4.0 if quick else 40.0)
    print("batches...", file=sys.stderr, flush=True)
    batched = batched_costs((1, 4, 16) if quick else (1, 16, 64, 256), 0.2 if quick else 0.5)
    print("estimators...", file=sys.stderr, flush=True)
    est = estimator_costs([("planar_2dof", []), ("panda", PANDA_FINGERS), ("chain_20", [])],
                          number // 4, repeat)
    print("memory of a long run...", file=sys.stderr, flush=True)
    mem = memory(60.0 if quick else 600.0, 10)
    print("sweep throughput...", file=sys.stderr, flush=True)
    sweeps = sweep_throughput(4 if quick else 16, 1.0 if quick else 3.0)
    text = report(rows, btimes, real, drivers, plants, batched, est, mem, sweeps)
    out.mkdir(parents=True, exist_ok=True)
    results = out / "RESULTS.md"
    # benchmarks/first_contact.py's section (fresh-clone timings) is kept as it is
    kept = results.read_text().partition(FIRST_CONTACT)[1:] if results.is_file() else ("", "")
    results.write_text(text + ("\n" + "".join(kept) if kept[0] else ""))
    _plot(rows, out / "cost_vs_n.png")
    return text


def _f(x, fmt="{:.2f}") -> str:
    return "n/a" if x is None else fmt.format(x)


def report(rows, btimes, real, drivers, plants, batched, est, mem, sweeps) -> str:
    cpu = platform.processor() or platform.machine()
    try:
        model = next(line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                     if line.startswith("model name"))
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
    lines += [f"| {r['pair']} | {r['realism']} | {r['estimator']} | {r['step_us']:.1f} | "
              f"{r['floor_us']:.1f} | {r['vs_floor']:.2f} | {r['vs_ideal']:.2f} |" for r in real]
    worst_floor = max(real, key=lambda r: r["vs_floor"])
    worst_ideal = max(real, key=lambda r: r["vs_ideal"])
    lines += ["", f"Worst step / floor: {worst_floor['vs_floor']:.2f} ({worst_floor['pair']}, "
              f"{worst_floor['realism']}, {worst_floor['estimator']}); worst realism step / "
              f"ideal step: {worst_ideal['vs_ideal']:.2f} ({worst_ideal['pair']}, "
              f"{worst_ideal['realism']}, {worst_ideal['estimator']}).", "",
              "## The Python driver (observer, ideal)", "",
              "The same run stepped from Python (`engine=\"python\"`: the same C++ functions, "
              "called step by step), and with the observer behind a Python class of one's own "
              "(which always takes the Python driver).", "",
              "| pair | compiled driver (us) | Python driver (us) | a Python estimator class (us) "
              "|", "|---|---|---|---|"]
    lines += [f"| {r['pair']} | {r['compiled_us']:.1f} | {r['python_us']:.1f} "
              f"(x{r['python_us'] / r['compiled_us']:.2f}) | {r['own_class_us']:.1f} "
              f"(x{r['own_class_us'] / r['compiled_us']:.2f}) |" for r in drivers]
    lines += ["", "## Plant integrators (observer, ideal)", "",
              f"A whole {plants[0]['seconds']:.0f} s run per pair and integrator, with the "
              "scenario's logging; floor as above.", "",
              "| pair | plant | log every | step (us) | C++ floor (us) | ratio | real-time factor |",
              "|---|---|---|---|---|---|---|"]
    lines += [f"| {r['pair']} | {r['plant']} | {r['log_every']} | {r['step_us']:.1f} | "
              f"{r['floor_us']:.1f} | {r['ratio']:.2f} | {r['realtime_factor']:.1f} |"
              for r in plants]
    lines += ["", "## Batches (panda pairs, typical realism, log every 10)", "",
              "K runs, each its own draw of the typical preset (plant errors, friction, sensors, "
              "channels), advanced in one call of the engine; per-run cost of a control step.",
              "", "| K | per-run step (us) | vs K = 1 |", "|---|---|---|"]
    lines += [f"| {r['k']} | {r['per_run_us']:.1f} | {r['vs_single']:.2f} |" for r in batched]
    lines += ["", "## Per-step cost through the Python API", "",
              "One `step` call of the observer and of the first-order finite difference on a "
              "robot, against one `pinocchio.aba` Python call and one ABA in C++ on the same "
              "model (`iiobs.native.floor`, median of 7 x 20000 calls).", "",
              "| robot | nv | aba C++ (us) | aba Python (us) | observer step (us) | observer / aba | "
              "FD step (us) | FD / aba |", "|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r['robot']} | {r['nv']} | {_f(r['cpp_aba'])} | {r['aba']:.2f} | "
              f"{r['observer']:.2f} | {r['observer'] / r['aba']:.2f} | {r['fd']:.2f} | "
              f"{r['fd'] / r['aba']:.2f} |" for r in rows]
    if est:
        lines += ["", "Every estimator at its default knobs: microseconds per `step`, and in "
                  "brackets the ratio to one `pinocchio.aba` Python call on the same model.", "",
                  "| robot | nv | aba (us) | " + " | ".join(ESTIMATORS) + " |",
                  "|---|---|---|" + "---|" * len(ESTIMATORS)]
        lines += [f"| {r['robot']} | {r['nv']} | {r['aba']:.2f} | "
                  + " | ".join(f"{r[k]:.2f} ({r[k] / r['aba']:.1f})" for k in ESTIMATORS) + " |"
                  for r in est]
    lines += ["", "## Bounds estimation", "",
              "Default search (no budget); the second call reads the bounds cache.", "",
              "| robot | nv | seconds | second call (s) | samples of M | samples of C | "
              "evaluations |", "|---|---|---|---|---|---|---|"]
    lines += [f"| {b['robot']} | {b['nv']} | {b['seconds']:.2f} | {b['cached_seconds']:.3f} | "
              f"{b['samples']} | {b['coriolis_samples']} | {b['evaluations']} |" for b in btimes]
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
              f"{mem['peak_rss_mb']:.0f} MB (Python, numpy and Pinocchio included). Delay "
              "channels keep only the samples a later read can need.", "",
              "![cost against n](cost_vs_n.png)", ""]
    return "\n".join(lines)


def _compiler() -> str:
    from .native.build import compiler

    out = subprocess.run([compiler(), "--version"], capture_output=True, text=True).stdout
    return out.splitlines()[0] if out else compiler()


def main(argv=None) -> int:
    import argparse

    parser = argparse.ArgumentParser(prog="iiobs bench", description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="benchmarks",
                        help="folder for RESULTS.md and cost_vs_n.png (default: benchmarks)")
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (a smoke run)")
    args = parser.parse_args(argv)
    from .errors import IiobsError
    from .paths import output_folder

    try:
        out = output_folder(args.out)
    except IiobsError as exc:
        print(f"iiobs bench: error: {exc}", file=sys.stderr)
        return 2
    print(run(out, quick=args.quick))
    return 0
