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

from .errors import ConfigError, IiobsError, LogError
from .paths import output_file, output_folder, prepare
from .estimators import KINDS
from .schema import json_default


def _cmd_bounds(args: argparse.Namespace) -> int:
    from .model.bounds import cached_bounds

    _require_positive("--budget", args.budget, "seconds")
    robot = _load(args, args.source)
    bounds = cached_bounds(robot, margin=args.margin, samples=args.samples, budget=args.budget,
                           progress=True, cache=not args.no_cache)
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
    when = "read from the cache" if s.cached else f"{s.seconds:.2f} s"
    if s.budget is not None:
        when += f" (budget {s.budget:g} s: {'complete' if s.complete else 'cut short'})"
    print(
        f"  margin {s.margin:g}; {s.samples} samples of M and {s.coriolis_samples} of the "
        f"Coriolis tensor, {s.refinements} local refinements, {s.evaluations} evaluations, "
        f"{when}; largest certified Coriolis bound at a sample {s.c_unfolding_max:.4g}"
    )
    return 0


def _load(args: argparse.Namespace, source: str):
    """The robot of a command's robot options (see :func:`_robot_options`)."""
    from .model.robot import load_robot

    return load_robot(source, locked_joints=args.lock, chain=args.chain, armature=args.armature,
                      frame=args.frame)


def _robot_options(p: argparse.ArgumentParser, lock_help: str = "joints to lock") -> None:
    p.add_argument("--lock", nargs="*", default=[], metavar="JOINT", help=lock_help)
    p.add_argument("--chain", metavar="ROOT:TIP",
                   help="keep only the joints from link ROOT to frame TIP (one arm of a tree); "
                        "lock the rest")
    p.add_argument("--armature", nargs="+", type=float, metavar="KG_M2",
                   help="rotor inertia added to M's diagonal: one value or one per joint")
    p.add_argument("--frame", help="the frame the human and the wall act at (default: the "
                                   "chain's last)")


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (the usage itself is in --help)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _require_positive(option: str, value: float | None, unit: str) -> None:
    if value is not None and not value > 0:
        raise ConfigError(f"{option} must be a positive number of {unit}, got {value}")


@contextlib.contextmanager
def _warnings_to_stderr():
    """Run the body, then print each warning it raised as one 'iiobs: warning:' line; a
    command that fails prints its error line alone."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        yield
    seen = set()
    for w in caught:
        if str(w.message) not in seen:
            seen.add(str(w.message))
            print(f"iiobs: warning: {w.message}", file=sys.stderr)


def _cmd_run(args: argparse.Namespace) -> int:
    _require_positive("--duration", args.duration, "seconds")
    out = output_folder(args.out)
    scenario = _scenario_of(args)
    from .scenario import resolve, scenario_data, simulate

    if args.tuned:
        from .scenario import load_tuned, tuned_knobs

        scenario.knobs = tuned_knobs(load_tuned(args.tuned), args.tuned, scenario)
    setup = resolve(scenario, progress=True)
    from .teleop.metrics import compare_q1
    from .outputs.plots import run_figures

    feedbacks = ["state", "observer"] if args.feedback == "both" else [args.feedback]
    runs = {}
    for fb in feedbacks:
        runs[fb] = simulate(setup, fb, duration=args.duration, progress=True)
        if runs[fb].interrupted:
            break
    metrics: dict = {"scenario": scenario.name, "master": setup.master.name,
                     "slave": setup.slave.name, "nv": setup.master.nv}
    for fb, res in runs.items():
        res.save(out, fb)
        metrics[fb] = res.metrics
        metrics[f"{fb}_info"] = res.info
    if "state" in runs and "observer" in runs:
        metrics["state_vs_observer_q1_rms"] = compare_q1(runs["state"], runs["observer"])
    figures = run_figures(runs, out, f"{scenario.name}: {setup.master.name} / {setup.slave.name}")
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2, default=json_default))
    (out / "scenario.json").write_text(json.dumps(scenario_data(setup.scenario), indent=1))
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
    if args.replay:
        from .outputs.replay import write_replay

        try:  # the run's results are written: a replay that cannot be made only warns
            info = write_replay(out)
            print(_replay_line(info))
        except IiobsError as exc:
            warnings.warn(f"no replay: {exc}", stacklevel=1)
    stopped = [f"{fb} at {res.interrupted}" for fb, res in runs.items() if res.interrupted]
    if stopped:
        print(f"iiobs: interrupted ({stopped[0]}): the files hold the series computed so far",
              file=sys.stderr)
        return 130
    return 0 if all(res.diverged is None for res in runs.values()) else 1


def _cmd_compare(args: argparse.Namespace) -> int:
    from .studies.compare import compare, parse_pairs

    _require_positive("--duration", args.duration, "seconds")
    _require_positive("--rate", args.rate, "Hz")
    entries = parse_pairs(args.sources, args.slave_of)
    output_folder(args.out)
    rows = compare(entries, args.out, duration=args.duration, rate_hz=args.rate,
                   kx_cap=args.kx_cap, realism=tuple(args.realism), seed=args.seed,
                   estimators=tuple(args.estimators), tuned=args.tuned,
                   lock=tuple(args.lock))
    table = Path(args.out) / ("comparison.md" if args.realism == ["ideal"] else "realism.md")
    print(table.read_text(), end="")
    print(f"wrote {args.out}/comparison.csv, {table.name} and figures")
    return 0 if all(r["stable"] for r in rows if r["estimator"] in ("state", "observer")) else 1


def _cmd_replay(args: argparse.Namespace) -> int:
    from .outputs.replay import write_replay

    _require_positive("--fps", args.fps, "frames per second")
    _require_positive("--budget-mb", args.budget_mb, "MB")
    run_dir = Path(args.run)
    out = output_file(args.out or run_dir / "replay.html", suffix=".html", what="page")
    info = write_replay(run_dir, out, feedback=args.feedback, fps=args.fps,
                        budget_mb=args.budget_mb, shapes=args.shapes,
                        package_dirs=args.package_dir, start=args.start)
    print(_replay_line(info))
    return 0


def _replay_line(info) -> str:
    return (f"wrote {info.path} ({info.megabytes:.3g} MB, {info.frames} frames at "
            f"{info.fps:.3g} per second, {info.geometry}, {info.feedback} run) in "
            f"{info.seconds:.1f} s")


def _cmd_sweep(args: argparse.Namespace) -> int:
    from .studies.sweep import load_sweep, run_sweep, write_summary

    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {args.workers}")
    out = output_folder(args.out)
    sweep = load_sweep(args.sweep)
    results = run_sweep(sweep, out, workers=args.workers, dask=args.dask)
    paths = write_summary(sweep, results, out)
    diverged = sum(d["status"] == "diverged" for d in results)
    failed = sum(d["status"] == "failed" for d in results)
    print((out / "summary.md").read_text(), end="")
    print(f"wrote {len(results)} point results to {out}/runs/ ({diverged} diverged, {failed} "
          f"failed), {', '.join(p.name for p in paths)}")
    return 0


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
    from .scenario import tuned_document
    from .studies.tune import tunable, tune_on_run

    out = output_folder(args.out)
    names = args.estimators
    if args.log:
        return _tune_log(args, out, names)
    _require_positive("--duration", args.duration, "seconds")
    scenario = _scenario_of(args)
    seed = args.seed if args.seed is not None else scenario.realism.seed
    found, source = tune_on_run(scenario, names, seed=seed, duration=args.duration,
                                progress=True)
    doc = tuned_document(found, source)
    seeds = source["seeds"]
    lines = [f"Tuned on {source['scenario']} ({source['master']} / {source['slave']}), realism "
             f"{source['realism']}, seed{'s' if len(seeds) > 1 else ''} "
             f"{', '.join(map(str, seeds))}: each candidate setting a {source['duration']:g} s "
             "closed-loop run with that estimator per seed, scored by the worst of their RMS "
             "velocity errors of the master's estimate over joints after 0.5 s.", "",
             "| estimator | knobs | worst training RMS (rad/s) | evaluations |",
             "|---|---|---|---|"]
    lines += [f"| {n} | {_knobs(t.knobs)} | {t.rms:.4g} | {t.evaluations} |"
              for n, t in found.items()]
    skipped = [n for n in names if n not in tunable(names)]
    if skipped:
        lines += ["", f"No knobs to tune: {', '.join(skipped)}."]
    return _write_tuning(out, doc, lines)


def _log_setup(args: argparse.Namespace):
    """The log, its robot (width checked), trajectory, references and observer parameters."""
    from .model.bounds import cached_bounds
    from .studies.estimate import references, trajectory
    from .logs import check_width, load_log

    if not args.robot:
        raise ConfigError("a log needs --robot (the URDF or name of the logged arm)")
    log = load_log(args.log, time=args.time, q=args.q, tau=args.tau, velocity=args.velocity,
                   skip_bad=args.skip_bad, side=args.side)
    robot = _load(args, args.robot)
    check_width(log, robot)
    traj, n_stale = trajectory(log, args.stale)
    refs = references(traj, log.dq is not None)
    # the observer's own defaults (the paper's Section V constants) for everything but bounds
    observer = {"bounds": cached_bounds(robot, margin=args.margin, progress=True)}
    return log, robot, traj, n_stale, refs, observer


def _log_summary(log, robot, traj, n_stale, args, refs) -> str:
    from .studies.estimate import DEGREE, HALF_WINDOW

    stale = (f"{n_stale} stale samples dropped" if args.stale == "drop"
             else f"{n_stale} stale samples kept")
    if log.dt is not None:
        stale = "a simulated run, replayed with the intervals its estimator was told"
    names = {"logged": "the log's velocity columns",
             "local_polynomial": f"a local polynomial of degree {DEGREE} over +-{HALF_WINDOW} "
                                 "samples (non-causal)"}
    return (f"`{log.source}` on {robot.name} (nv = {robot.nv}): {log.t.size} rows"
            + (f" ({log.skipped_rows} bad rows skipped)" if log.skipped_rows else "")
            + f", {stale}, {traj.t.size} samples fed to each estimator causally. References: "
            + "; ".join(f"{k}: {names[k]}" for k in refs) + ". RMS over joints and samples, "
            "and the 99th percentile of |error| (rad/s).")


def _tune_log(args: argparse.Namespace, out: Path, names) -> int:
    from .studies.tune import tune_on_log

    log, robot, traj, n_stale, refs, observer = _log_setup(args)
    train_until = args.train_until
    if train_until is None:
        train_until = float(traj.t[0] + 0.7 * (traj.t[-1] - traj.t[0]))
    rows, doc = tune_on_log(traj, robot, [n for n in names if n != "state"], train_until,
                            observer, refs)
    lines = [_log_summary(log, robot, traj, n_stale, args, refs) + f" Tuned on t < "
             f"{train_until:g} s against {next(iter(refs))}, evaluated on t >= {train_until:g} s.",
             "", "| estimator | knobs | reference | training RMS | RMS | p99 |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        train = "" if r["train_rms"] is None else f"{r['train_rms']:.4g}"
        lines.append(f"| {r['estimator']} | {_knobs(r['knobs'])} | {r['reference']} | {train} | "
                     f"{r['rms']:.4g} | {r['p99']:.4g} |")
    doc["evaluation"] = rows
    return _write_tuning(out, doc, lines)


def _cmd_estimate(args: argparse.Namespace) -> int:
    from .studies.estimate import evaluate, tune_knobs, write_report
    from .model.friction import load_friction

    out = output_folder(args.out)
    _require_positive("--settle", args.settle, "seconds")
    log, robot, traj, n_stale, refs, observer = _log_setup(args)
    friction = offset = None
    if args.friction:
        friction, offset = load_friction(args.friction, robot.nv)
    names = [n for n in args.estimators if n != "state"]
    start = traj.t[0] + args.settle
    knobs: dict = {}
    note = "knobs at their defaults"
    if args.tuned:
        from .scenario import load_tuned

        knobs = _checked_knobs(load_tuned(args.tuned)["knobs"], args.tuned)
        note = f"knobs from {args.tuned}"
    if args.train_until is not None:
        tuned = tune_knobs(traj, robot, names, observer, args.train_until, friction, offset,
                           settle=args.settle)
        knobs = {n: t.knobs for n, t in tuned.items()}
        start = max(start, args.train_until)
        note = f"knobs tuned on t < {args.train_until:g} s, scored on t >= {args.train_until:g} s"
    mask = traj.t >= start
    if not mask.any():
        raise LogError(f"{log.source}: no samples to score after t = {start:g} s")
    rows, estimates = evaluate(traj, robot, names, knobs, observer, refs, mask, friction,
                               offset, progress=True)
    header = [_log_summary(log, robot, traj, n_stale, args, refs),
              f"Scored after t = {start:g} s; {note}"
              + (f"; model-based estimators told the friction of {args.friction}"
                 if args.friction else "") + "."]
    write_report(out, rows, estimates, traj, refs, mask, header)
    print((out / "estimate.md").read_text(), end="")
    print(f"wrote {out}/estimate.md, estimate.csv, estimates.npz and 2 figures")
    return 0


def _cmd_identify(args: argparse.Namespace) -> int:
    from .studies.estimate import trajectory
    from .model.friction import save_friction
    from .model.identify import identify, write_urdf
    from .logs import check_width, load_log

    out = output_file(args.out, suffix=".urdf", what="URDF file")
    friction_path = out.with_suffix(".friction.json")
    log = load_log(args.log, time=args.time, q=args.q, tau=args.tau, velocity=args.velocity,
                   skip_bad=args.skip_bad, side=args.side)
    robot = _load(args, args.robot)
    check_width(log, robot)
    traj, n_stale = trajectory(log, args.stale)
    result = identify(robot, traj, holdout=args.holdout, regularization=args.regularization,
                      progress=True)
    zeroed = write_urdf(result, prepare(out))
    save_friction(friction_path, result.friction, result.offset)
    lines = [f"`{log.source}` on {robot.name}: {traj.t.size} samples ({n_stale} stale "
             f"{'dropped' if args.stale == 'drop' else 'kept'}); fitted on the first "
             f"{100 * (1 - args.holdout):.0f} % ({result.samples_fit} samples used), torque RMS "
             f"per joint (N m) on the held-back {100 * args.holdout:.0f} % "
             f"({result.samples_held_back} samples); regularization {args.regularization:g}; "
             f"{result.cost_evaluations} evaluations.", "",
             "| joint | before (URDF) | after (identified) | fit part, after | viscous (N m s/rad) "
             "| Coulomb (N m) | offset (N m) |", "|---|---|---|---|---|---|---|"]
    for j, name in enumerate(robot.joint_names):
        lines.append(f"| {name} | {result.rms_before[j]:.3f} | {result.rms_after[j]:.3f} | "
                     f"{result.rms_fit[j]:.3f} | {result.friction.viscous[j]:.3g} | "
                     f"{result.friction.coulomb[j]:.3g} | {result.offset[j]:.3g} |")
    lines += ["", "| body | mass before (kg) | mass after (kg) |", "|---|---|---|"]
    for j in range(robot.nv):
        lines.append(f"| {robot.model.names[j + 1]} | {robot.model.inertias[j + 1].mass:.3f} | "
                     f"{result.pi[j, 0]:.3f} |")
    if zeroed:
        lines += ["", f"Merged into the bodies above (mass 0 in the new file: load it with the "
                      f"same --lock): {', '.join(zeroed)}."]
    report = out.with_suffix(".md")
    report.write_text("\n".join(lines) + "\n")
    out.with_suffix(".identify.json").write_text(json.dumps({
        "joints": robot.joint_names, "rms_before": result.rms_before.tolist(),
        "rms_after": result.rms_after.tolist(), "rms_fit": result.rms_fit.tolist(),
        "masses_before": [robot.model.inertias[j].mass for j in range(1, robot.model.njoints)],
        "masses_after": result.pi[:, 0].tolist(), "merged_links": zeroed,
        "holdout": args.holdout, "regularization": args.regularization}, indent=2))
    print("\n".join(lines))
    print(f"wrote {out}, {friction_path}, {report} and {out.with_suffix('.identify.json')}")
    return 0


def _checked_knobs(knobs: dict, where: str) -> dict:
    from .scenario import parse_knobs

    return parse_knobs(knobs, where)


def _knobs(knobs: dict) -> str:
    return ", ".join(f"{k} = {v:.4g}" for k, v in knobs.items()) or "(none)"


def _write_tuning(out: Path, doc: dict, lines: list[str]) -> int:
    out.mkdir(parents=True, exist_ok=True)
    (out / "tuned.json").write_text(json.dumps(doc, indent=2, default=json_default))
    (out / "tuning.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"wrote {out}/tuned.json and tuning.md")
    return 0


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
    robots = scenario.values["robots"]
    if args.slave:
        robots["slave"] = args.slave
    if args.lock:
        robots["locked_joints"] = list(args.lock)
    for key in ("chain", "armature", "frame"):
        if getattr(args, key) is not None:
            robots[key] = getattr(args, key)
    if args.budget is not None:
        _require_positive("--budget", args.budget, "seconds")
        scenario.values["observer"]["budget"] = args.budget
    return scenario


def _round(x: float | None) -> float | None:
    return None if x is None else round(x, 4)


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


def _budget_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--budget", type=float, metavar="S",
                   help="seconds the bounds' search may take (default: no limit; a 30-joint "
                        "arm takes about 3 s)")


def _seed(text: str) -> int:
    if not text.isdigit():
        raise argparse.ArgumentTypeError(f"a seed is an integer >= 0, got {text!r}")
    return int(text)


def _log_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--robot", help="the logged arm (URDF path or name)")
    _robot_options(p)
    p.add_argument("--margin", type=float, default=0.05, help="bounds safety margin")
    p.add_argument("--time", default="t", help="CSV time column (default: t)")
    p.add_argument("--q", default="q*", help="CSV position columns, a glob (default: q*)")
    p.add_argument("--tau", default="tau*", help="CSV torque columns, a glob (default: tau*)")
    p.add_argument("--velocity", default="dq*",
                   help="CSV velocity columns, a glob (default: dq*; optional)")
    p.add_argument("--stale", choices=["drop", "keep"], default="drop",
                   help="samples repeating the previous position exactly (default: drop)")
    p.add_argument("--skip-bad", action="store_true", help="skip rows with non-finite values")
    p.add_argument("--side", choices=["master", "slave"], default="master",
                   help="for a run's NPZ (of 'iiobs run'): whose estimator inputs to take")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="iiobs",
        description="Velocity observers and delayed teleoperation for any fixed-base URDF.",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("bounds", help="lam1, lam2, c of a robot, computed from its model")
    p.add_argument("source", help="URDF path, bundled name or example-robot-data name")
    p.add_argument("--margin", type=float, default=0.05, help="safety margin (fraction)")
    _robot_options(p)
    p.add_argument("--samples", type=int, default=None, help="quasi-random samples")
    _budget_option(p)
    p.add_argument("--no-cache", action="store_true",
                   help="compute even if the bounds of this model are in the cache")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.set_defaults(func=_cmd_bounds)

    p = sub.add_parser("run", help="delayed teleoperation (default: the paper's Section V)")
    p.add_argument("source", nargs="?", help="robot for master and slave (default: the paper's)")
    p.add_argument("--slave", help="a different slave robot (same nv)")
    _robot_options(p, "joints to lock (instead of the scenario's locked_joints)")
    _budget_option(p)
    p.add_argument("--scenario", help="scenario TOML file")
    p.add_argument("--feedback", choices=[*KINDS, "both"], default="both",
                   help="velocity for the controllers: an estimator, or 'both' (state feedback "
                        "and the paper's observer, the default)")
    p.add_argument("--duration", type=float, help="simulated seconds (default: the scenario's)")
    _realism_options(p, several=False)
    p.add_argument("--tuned", help="estimator knobs from a tuned.json of 'iiobs tune'")
    p.add_argument("--replay", action="store_true",
                   help="also write replay.html, the run in 3D (see 'iiobs replay')")
    p.add_argument("--out", default="out", help="output folder (default: out/)")
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("replay", help="a run folder of 'iiobs run' as one offline 3D page")
    p.add_argument("run", help="the run's output folder")
    p.add_argument("--feedback", help="which run of the folder (default: observer, else any)")
    p.add_argument("--fps", type=float, default=30.0, help="frames per second at most "
                                                          "(default 30; the log's rate if lower)")
    p.add_argument("--budget-mb", type=float, default=20.0,
                   help="largest page (MB); the frame rate is lowered to fit (default 20)")
    p.add_argument("--shapes", action="store_true",
                   help="shapes from the kinematic tree instead of the URDF's meshes")
    p.add_argument("--package-dir", action="append", default=[], metavar="DIR",
                   help="a folder where package:// meshes are looked for (repeatable)")
    p.add_argument("--from", dest="start", type=float, default=0.0, metavar="T",
                   help="replay from T seconds on (the page opens there)")
    p.add_argument("--out", help="the page to write (default: RUN/replay.html)")
    p.set_defaults(func=_cmd_replay)

    p = sub.add_parser("tune", help="tune every estimator's knobs on a training run or a log")
    p.add_argument("source", nargs="?", help="robot for master and slave (default: the paper's)")
    p.add_argument("--slave", help="a different slave robot (same nv)")
    p.add_argument("--scenario", help="scenario TOML file")
    p.add_argument("--duration", type=float,
                   help="training run length (s; default and at most 10)")
    _realism_options(p, several=False)
    p.add_argument("--log", help="a log (CSV or NPZ) to tune on instead of a run")
    _log_options(p)
    _budget_option(p)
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
    p.add_argument("--lock", nargs="*", default=[], metavar="JOINT",
                   help="joints to lock on every arm (instead of their scenarios' locked_joints)")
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

    p = sub.add_parser("sweep", help="a grid of runs from a TOML file: process pool or Dask, "
                                     "resumable, summarised over seeds")
    p.add_argument("sweep", help="the sweep TOML (axes, metrics; see docs/sweep.md)")
    p.add_argument("--out", required=True, help="output folder (runs/, summary.csv, summary.md)")
    p.add_argument("--workers", type=int, help="processes (default: all cores)")
    p.add_argument("--dask", metavar="ADDRESS",
                   help="run on a Dask cluster: a scheduler address (tcp://host:8786), or "
                        "'local' for a LocalCluster of --workers processes")
    p.set_defaults(func=_cmd_sweep)

    p = sub.add_parser("estimate", help="run every estimator over a recorded log and score it")
    p.add_argument("log", help="CSV (header row) or NPZ (t, q, tau, optional dq) log")
    _log_options(p)
    p.add_argument("--estimators", nargs="+", choices=list(KINDS), default=list(KINDS),
                   metavar="NAME", help="which (default: all)")
    p.add_argument("--tuned", help="knobs from a tuned.json of 'iiobs tune'")
    p.add_argument("--train-until", type=float,
                   help="tune the knobs on t < T and score on t >= T only")
    p.add_argument("--friction", help="a friction file (of 'iiobs identify') for the "
                                      "model-based estimators")
    p.add_argument("--settle", type=float, default=0.5, help="seconds not scored at the start")
    p.add_argument("--out", default="out/estimate", help="output folder")
    p.set_defaults(func=_cmd_estimate)

    p = sub.add_parser("identify", help="identify inertias, friction and torque offsets from a "
                                        "log; write a new URDF")
    p.add_argument("log", help="CSV (header row) or NPZ (t, q, tau) log")
    _log_options(p)
    p.add_argument("--out", required=True, help="the URDF to write (a friction file and a "
                                                "report are written beside it)")
    p.add_argument("--holdout", type=float, default=0.3,
                   help="fraction at the end of the log held back for the report")
    p.add_argument("--regularization", type=float, default=1e-2,
                   help="weight pulling toward the URDF's inertias (0: none)")
    p.set_defaults(func=_cmd_identify)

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
        with _warnings_to_stderr():
            return args.func(args)
    except IiobsError as exc:
        print(f"iiobs: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("iiobs: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
