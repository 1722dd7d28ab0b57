"""The ``iiobs`` command: a thin layer over the API. Bad input exits 2 with one readable line."""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import warnings
from pathlib import Path
from typing import Sequence

import numpy as np

from .errors import IiobsError
from .estimators import KINDS


def _cmd_bounds(args: argparse.Namespace) -> int:
    from .bounds import estimate_bounds
    from .robot import load_robot

    robot = load_robot(args.source, locked_joints=args.lock)
    bounds = estimate_bounds(robot, margin=args.margin, samples=args.samples)
    s = bounds.search
    if args.json:
        out = {"robot": robot.name, "nv": robot.nv, "joints": robot.joint_names}
        out.update(bounds.as_dict())
        print(json.dumps(out))
        return 0
    fmt = lambda q: np.array2string(np.asarray(q), precision=3, separator=", ")  # noqa: E731
    print(f"{robot.name}: nv = {robot.nv} ({', '.join(robot.joint_names)})")
    print(f"  lam1 = {bounds.lam1:.6g} kg m^2   (raw {s.lam1_raw:.6g} at q = {fmt(s.q_lam1)})")
    print(f"  lam2 = {bounds.lam2:.6g} kg m^2   (raw {s.lam2_raw:.6g} at q = {fmt(s.q_lam2)})")
    print(f"  c    = {bounds.c:.6g} kg m^2   (raw {s.c_raw:.6g} at q = {fmt(s.q_c)})")
    print(
        f"  margin {s.margin:g}; {s.samples} samples, {s.refinements} local refinements, "
        f"{s.evaluations} evaluations, {s.seconds:.2f} s; largest certified Coriolis bound at "
        f"a sample {s.c_unfolding_max:.4g}"
    )
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (the usage itself is in --help)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _require_positive(option: str, value: float | None, unit: str) -> None:
    if value is not None and not value > 0:
        raise IiobsError(f"{option} must be a positive number of {unit}, got {value}")


@contextlib.contextmanager
def _warnings_to_stderr():
    """Run the body, then print each warning it raised as one 'iiobs: warning:' line."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        yield
    for w in caught:
        print(f"iiobs: warning: {w.message}", file=sys.stderr)


def _cmd_run(args: argparse.Namespace) -> int:
    from .metrics import compare_q1
    from .plots import run_figures
    from .scenario import resolve, simulate

    _require_positive("--duration", args.duration, "seconds")
    out = _output_dir(args.out)
    scenario = _scenario_of(args)
    if args.tuned:
        from .scenario import parse_knobs
        from .tune import check_not_tuned_on, load_tuned

        doc = load_tuned(args.tuned)
        check_not_tuned_on(doc, {scenario["robots"]["master"]}, {scenario.realism.preset},
                           scenario.realism.seed, args.tuned)
        scenario.knobs = parse_knobs(doc["knobs"], args.tuned)
    setup = resolve(scenario, slave_override=args.slave)
    feedbacks = ["state", "observer"] if args.feedback == "both" else [args.feedback]
    runs = {}
    with _warnings_to_stderr():
        for fb in feedbacks:
            runs[fb] = simulate(setup, fb, duration=args.duration, progress=True)
    metrics: dict = {"scenario": scenario.name, "master": setup.master.name,
                     "slave": setup.slave.name, "nv": setup.master.nv}
    for fb, res in runs.items():
        res.save(out, fb)
        metrics[fb] = res.metrics
        metrics[f"{fb}_info"] = res.info
    if "state" in runs and "observer" in runs:
        metrics["state_vs_observer_q1_rms"] = compare_q1(runs["state"], runs["observer"])
    figures = run_figures(runs, out, f"{scenario.name}: {setup.master.name} / {setup.slave.name}")
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2, default=_json_default))
    for fb, res in runs.items():
        m = res.metrics
        line = (f"{fb:>17}: stable={m['stable']} sync_error_max={m['sync_error_max']:.4f} rad "
                f"contact_time={_round(m['contact_time'])} s wall={m['wall_s']:.1f} s")
        if "est_error_max_after_0p5s" in m and m["est_error_max_after_0p5s"] is not None:
            line += f" est_error_max_after_0p5s={m['est_error_max_after_0p5s']:.3g} rad/s"
        print(line)
        if res.diverged:
            print(f"{'':>19}diverged at {res.diverged}")
        if "realism" in m:
            print(f"{'':>19}{_realism_line(m['realism'])}")
    if "state_vs_observer_q1_rms" in metrics:
        print(f"state vs observer q_m1 RMS difference: {metrics['state_vs_observer_q1_rms']:.3g} rad")
    print(f"wrote {out}/metrics.json, logs (npz, csv) and {len(figures)} figures")
    return 0 if all(res.diverged is None for res in runs.values()) else 1


def _cmd_compare(args: argparse.Namespace) -> int:
    from .compare import compare, parse_pairs

    _require_positive("--duration", args.duration, "seconds")
    _require_positive("--rate", args.rate, "Hz")
    entries = parse_pairs(args.sources, args.slave_of)
    with _warnings_to_stderr():
        rows = compare(entries, args.out, duration=args.duration, rate_hz=args.rate,
                       kx_cap=args.kx_cap, realism=tuple(args.realism), seed=args.seed,
                       estimators=tuple(args.estimators), tuned=args.tuned)
    table = Path(args.out) / ("comparison.md" if args.realism == ["ideal"] else "realism.md")
    print(table.read_text(), end="")
    print(f"wrote {args.out}/comparison.csv, {table.name} and figures")
    return 0 if all(r["stable"] for r in rows if r["estimator"] in ("state", "observer")) else 1


def _realism_line(r: dict) -> str:
    parts = [f"realism {r['preset']} (seed {r['seed']}):"]
    for role in ("master", "slave"):
        side = r[role]
        text = f"{role} torque residual {side['torque_residual_rms_max']:.3g} N m RMS"
        if side["sensor"]:
            text += (f", {side['sensor']['stale']} stale and {side['sensor']['dropped']} "
                     "dropped samples")
        if side["channel_in"]:
            c = side["channel_in"]
            text += (f", incoming loss {100 * c['loss_fraction']:.2g} % (bursts of "
                     f"{c['mean_burst']:.2g}), a packet held up to {1e3 * c['hold_max_s']:.3g} ms")
        parts.append(text + ";")
    return " ".join(parts)[:-1]


def _cmd_tune(args: argparse.Namespace) -> int:
    from .tune import tunable, tune_on_run, tuned_document

    out = _output_dir(args.out)
    names = args.estimators
    if args.log:
        return _tune_log(args, out, names)
    _require_positive("--duration", args.duration, "seconds")
    scenario = _scenario_of(args)
    seed = args.seed if args.seed is not None else scenario.realism.seed
    with _warnings_to_stderr():
        found, source = tune_on_run(scenario, names, seed=seed, duration=args.duration,
                                    progress=True, slave=args.slave)
    doc = tuned_document(found, source)
    lines = [f"Tuned on {source['scenario']} ({source['master']} / {source['slave']}), realism "
             f"{source['realism']}, seed {seed}, {source['duration']:g} s of state feedback; "
             "RMS velocity error of the master's estimator over joints after 0.5 s.", "",
             "| estimator | knobs | training RMS (rad/s) | evaluations |", "|---|---|---|---|"]
    lines += [f"| {n} | {_knobs(t.knobs)} | {t.rms:.4g} | {t.evaluations} |"
              for n, t in found.items()]
    skipped = [n for n in names if n not in tunable(names)]
    if skipped:
        lines += ["", f"No knobs to tune: {', '.join(skipped)}."]
    return _write_tuning(out, doc, lines)


def _tune_log(args: argparse.Namespace, out: Path, names) -> int:
    from .bounds import estimate_bounds
    from .estimators.tuning import Trajectory, local_polynomial_derivative
    from .robot import load_robot
    from .tune import tune_on_log

    if not args.robot:
        raise IiobsError("--log needs --robot (the URDF or name of the logged arm)")
    data = _load_log(Path(args.log))
    robot = load_robot(args.robot, locked_joints=args.lock)
    if data["q"].shape[1] != robot.nv:
        raise IiobsError(f"{args.log}: q has {data['q'].shape[1]} columns, {robot.name} has "
                         f"nv = {robot.nv}")
    traj = Trajectory.from_log(data["t"], data["q"], data["tau"],
                               data.get("dq", np.zeros_like(data["q"])), str(args.log))
    train_until = args.train_until
    if train_until is None:
        train_until = float(traj.t[0] + 0.7 * (traj.t[-1] - traj.t[0]))
    references = {"zero_phase": local_polynomial_derivative(traj.t, traj.y)}
    if "dq" in data:
        references = {"logged_dq": traj.reference, **references}
    observer = {"bounds": estimate_bounds(robot), "cr": 1.0, "kr": 5.0, "eps": 0.1,
                "alpha": 4.0, "k": 20.0, "kx_max": None}
    with _warnings_to_stderr():
        rows, doc = tune_on_log(traj, robot, [n for n in names if n != "state"], train_until,
                                observer, references, progress=True)
    refs = list(references)
    lines = [f"`{args.log}` on {robot.name} (nv = {robot.nv}): {traj.t.size} samples after "
             f"dropping stale ones; tuned on t < {train_until:g} s, evaluated on "
             f"t >= {train_until:g} s (each estimator run causally over the whole log). RMS over "
             "joints and samples, and the 99th percentile of |error| (rad/s). References: "
             + ", ".join(refs) + " (zero_phase: local quadratic over +-10 samples).", "",
             "| estimator | knobs | training RMS | "
             + " | ".join(f"RMS vs {r} | p99 vs {r}" for r in refs) + " |",
             "|---|---|---|" + "---|---|" * len(refs)]
    for r in rows:
        lines.append(f"| {r['estimator']} | {_knobs(r['knobs'])} | {r['train_rms']:.4g} | "
                     + " | ".join(f"{r[f'rms_{x}']:.4g} | {r[f'p99_{x}']:.4g}" for x in refs)
                     + " |")
    doc["evaluation"] = rows
    return _write_tuning(out, doc, lines)


def _knobs(knobs: dict) -> str:
    return ", ".join(f"{k} = {v:.4g}" for k, v in knobs.items()) or "(none)"


def _write_tuning(out: Path, doc: dict, lines: list[str]) -> int:
    out.mkdir(parents=True, exist_ok=True)
    (out / "tuned.json").write_text(json.dumps(doc, indent=2, default=_json_default))
    (out / "tuning.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"wrote {out}/tuned.json and tuning.md")
    return 0


def _load_log(path: Path) -> dict:
    if not path.is_file():
        raise IiobsError(f"{path}: no such log file")
    try:
        with np.load(path) as npz:
            data = {k: np.asarray(npz[k], float) for k in npz.files}
    except (OSError, ValueError) as exc:
        raise IiobsError(f"{path}: not an NPZ log ({exc})") from None
    for key in ("t", "q", "tau"):
        if key not in data:
            raise IiobsError(f"{path}: no array '{key}' (a log needs t, q, tau; dq optional)")
    n = data["t"].size
    for key in ("q", "tau", "dq"):
        if key in data and (data[key].ndim != 2 or data[key].shape[0] != n):
            raise IiobsError(f"{path}: '{key}' must be {n} rows (one per time stamp), got shape "
                             f"{data[key].shape}")
    bad = [k for k, v in data.items() if not np.all(np.isfinite(v))]
    if bad:
        row = int(np.flatnonzero(~np.all(np.isfinite(data[bad[0]].reshape(n, -1)), axis=1))[0])
        raise IiobsError(f"{path}: '{bad[0]}' is not finite at row {row}")
    back = np.flatnonzero(np.diff(data["t"]) <= 0)
    if back.size:
        raise IiobsError(f"{path}: time does not increase at row {int(back[0]) + 1}")
    return data


def _output_dir(path: str) -> Path:
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise IiobsError(f"{out}: exists and is not a folder")
    return out


def _scenario_of(args: argparse.Namespace):
    from .scenario import arm_scenario, load_scenario, paper_scenario

    if args.scenario:
        scenario = load_scenario(args.scenario)
    elif args.source:
        scenario = arm_scenario(args.source)
    else:
        scenario = paper_scenario()
    if args.realism is not None or args.seed is not None:
        scenario = scenario.with_realism(args.realism, args.seed)
    return scenario


def _round(x: float | None) -> float | None:
    return None if x is None else round(x, 4)


def _json_default(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def _realism_options(p: argparse.ArgumentParser, several: bool) -> None:
    from .realism import PRESET_NAMES

    what = "sensors, model error, friction and lossy channels"
    if several:
        p.add_argument("--realism", nargs="+", choices=PRESET_NAMES, default=["ideal"],
                       metavar="PRESET", help=f"{what}: one or more of {', '.join(PRESET_NAMES)}")
    else:
        p.add_argument("--realism", choices=PRESET_NAMES, metavar="PRESET",
                       help=f"{what}: {', '.join(PRESET_NAMES)} (default: the scenario's "
                            "[realism], else ideal)")
    p.add_argument("--seed", type=_seed, help="seed of the realism draws (default: the "
                                              "scenario's, else 0)")


def _seed(text: str) -> int:
    if not text.isdigit():
        raise argparse.ArgumentTypeError(f"a seed is an integer >= 0, got {text!r}")
    return int(text)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="iiobs",
        description="Velocity observers and delayed teleoperation for any fixed-base URDF.",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("bounds", help="lam1, lam2, c of a robot, computed from its model")
    p.add_argument("source", help="URDF path, bundled name or example-robot-data name")
    p.add_argument("--margin", type=float, default=0.05, help="safety margin (fraction)")
    p.add_argument("--lock", nargs="*", default=[], metavar="JOINT", help="joints to lock")
    p.add_argument("--samples", type=int, default=None, help="quasi-random samples")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.set_defaults(func=_cmd_bounds)

    p = sub.add_parser("run", help="delayed teleoperation (default: the paper's Section V)")
    p.add_argument("source", nargs="?", help="robot for master and slave (default: the paper's)")
    p.add_argument("--slave", help="a different slave robot (same nv)")
    p.add_argument("--scenario", help="scenario TOML file")
    p.add_argument("--feedback", choices=[*KINDS, "both"], default="both",
                   help="velocity for the controllers: an estimator, or 'both' (state feedback "
                        "and the paper's observer, the default)")
    p.add_argument("--duration", type=float, help="simulated seconds (default: the scenario's)")
    _realism_options(p, several=False)
    p.add_argument("--tuned", help="estimator knobs from a tuned.json of 'iiobs tune'")
    p.add_argument("--out", default="out", help="output folder (default: out/)")
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("tune", help="tune every estimator's knobs on a training run or a log")
    p.add_argument("source", nargs="?", help="robot for master and slave (default: the paper's)")
    p.add_argument("--slave", help="a different slave robot (same nv)")
    p.add_argument("--scenario", help="scenario TOML file")
    p.add_argument("--duration", type=float,
                   help="training run length (s; default and at most 10)")
    _realism_options(p, several=False)
    p.add_argument("--log", help="an NPZ log (arrays t, q, tau, optional dq) to tune on instead")
    p.add_argument("--robot", help="with --log: the logged arm (URDF path or name)")
    p.add_argument("--lock", nargs="*", default=[], metavar="JOINT", help="with --log: joints "
                                                                            "to lock")
    p.add_argument("--train-until", type=float, help="with --log: tune on t < T, evaluate on "
                                                     "the rest (default: 70 %% of the log)")
    p.add_argument("--estimators", nargs="+", choices=list(KINDS), default=list(KINDS),
                   metavar="NAME", help="which (default: all)")
    p.add_argument("--out", default="out/tune", help="output folder (default: out/tune)")
    p.set_defaults(func=_cmd_tune)

    p = sub.add_parser("compare", help="observer vs state feedback vs finite differences on arms")
    p.add_argument("sources", nargs="*", help="robots, each as master and slave")
    p.add_argument("--slave-of", action="append", default=[], metavar="MASTER=SLAVE",
                   help="a master/slave pair of different models (same nv)")
    p.add_argument("--duration", type=float, help="simulated seconds (default: the scenario's)")
    p.add_argument("--rate", type=float, help="control rate in Hz (default: the scenario's)")
    p.add_argument("--kx-cap", action="store_true",
                   help="beyond the paper: cap the observer's kx at the control rate")
    _realism_options(p, several=True)
    p.add_argument("--estimators", nargs="+", choices=list(KINDS), default=list(KINDS),
                   metavar="NAME", help=f"which (default: all of {', '.join(KINDS)})")
    p.add_argument("--tuned", help="estimator knobs from a tuned.json of 'iiobs tune' (default: "
                                   "tune each arm on a training run with the next seed)")
    p.add_argument("--out", default="out/compare", help="output folder")
    p.set_defaults(func=_cmd_compare)

    # parsed by iiobs.bench itself (see main); listed here for --help
    sub.add_parser("bench", help="per-step cost benchmarks; writes benchmarks/RESULTS.md",
                   add_help=False)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["bench"]:
        from .bench import main as bench_main

        return bench_main(argv[1:])
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except IiobsError as exc:
        print(f"iiobs: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("iiobs: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
