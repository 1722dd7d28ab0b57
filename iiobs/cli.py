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
    from .scenario import arm_scenario, load_scenario, paper_scenario, resolve, simulate

    _require_positive("--duration", args.duration, "seconds")
    if args.scenario:
        scenario = load_scenario(args.scenario)
    elif args.source:
        scenario = arm_scenario(args.source)
    else:
        scenario = paper_scenario()
    if args.realism is not None or args.seed is not None:
        scenario = scenario.with_realism(args.realism, args.seed)
    setup = resolve(scenario, slave_override=args.slave)
    feedbacks = ["state", "observer"] if args.feedback == "both" else [args.feedback]
    out = Path(args.out)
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
                       estimators=tuple(args.estimators))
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
    p.add_argument("--out", default="out", help="output folder (default: out/)")
    p.set_defaults(func=_cmd_run)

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
