"""iiobs estimate: every estimator run over a recorded log and scored."""

from __future__ import annotations

import argparse

from ..errors import LogError
from ..estimators.kinds import KINDS
from ..paths import output_folder
from .common import checked_knobs, log_options, log_setup, log_summary, require_positive


def add_parser(sub) -> None:
    p = sub.add_parser("estimate", help="run every estimator over a recorded log and score it")
    p.add_argument("log", help="CSV (header row) or NPZ (t, q, tau, optional dq) log")
    log_options(p)
    p.add_argument(
        "--estimators",
        nargs="+",
        choices=list(KINDS),
        default=list(KINDS),
        metavar="NAME",
        help="which (default: all)",
    )
    p.add_argument("--tuned", help="knobs from a tuned.json of 'iiobs tune'")
    p.add_argument(
        "--train-until", type=float, help="tune the knobs on t < T and score on t >= T only"
    )
    p.add_argument(
        "--friction", help="a friction file (of 'iiobs identify') for the model-based estimators"
    )
    p.add_argument("--settle", type=float, default=0.5, help="seconds not scored at the start")
    p.add_argument("--out", default="out/estimate", help="output folder")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..model.friction import load_friction
    from ..studies.estimate import evaluate, tune_knobs, write_report

    out = output_folder(args.out)
    require_positive("--settle", args.settle, "seconds")
    log, robot, traj, n_stale, refs, observer = log_setup(args)
    friction = offset = None
    if args.friction:
        friction, offset = load_friction(args.friction, robot.nv)
    names = [n for n in args.estimators if n != "state"]
    start = traj.t[0] + args.settle
    knobs: dict = {}
    note = "knobs at their defaults"
    if args.tuned:
        from ..scenario import load_tuned

        knobs = checked_knobs(load_tuned(args.tuned)["knobs"], args.tuned)
        note = f"knobs from {args.tuned}"
    if args.train_until is not None:
        tuned = tune_knobs(
            traj, robot, names, observer, args.train_until, friction, offset, settle=args.settle
        )
        knobs = {n: t.knobs for n, t in tuned.items()}
        start = max(start, args.train_until)
        note = f"knobs tuned on t < {args.train_until:g} s, scored on t >= {args.train_until:g} s"
    mask = traj.t >= start
    if not mask.any():
        raise LogError(f"{log.source}: no samples to score after t = {start:g} s")
    rows, estimates = evaluate(
        traj, robot, names, knobs, observer, refs, mask, friction, offset, progress=True
    )
    header = [
        log_summary(log, robot, traj, n_stale, args, refs),
        f"Scored after t = {start:g} s; {note}"
        + (
            f"; model-based estimators told the friction of {args.friction}"
            if args.friction
            else ""
        )
        + ".",
    ]
    write_report(out, rows, estimates, traj, refs, mask, header)
    print((out / "estimate.md").read_text(), end="")
    print(f"wrote {out}/estimate.md, estimate.csv, estimates.npz and 2 figures")
    return 0
