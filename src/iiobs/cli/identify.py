"""iiobs identify: inertias, friction and torque offsets from a log, written as a new URDF."""

from __future__ import annotations

import argparse
import json

from ..paths import output_file, prepare
from .common import load_robot_of, log_options


def add_parser(sub) -> None:
    p = sub.add_parser(
        "identify",
        help="identify inertias, friction and torque offsets from a log; write a new URDF",
    )
    p.add_argument("log", help="CSV (header row) or NPZ (t, q, tau) log")
    log_options(p)
    p.add_argument(
        "--out",
        required=True,
        help="the URDF to write (a friction file and a report are written beside it)",
    )
    p.add_argument(
        "--holdout",
        type=float,
        default=0.3,
        help="fraction at the end of the log held back for the report",
    )
    p.add_argument(
        "--regularization",
        type=float,
        default=1e-2,
        help="weight pulling toward the URDF's inertias (0: none)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..logs import check_width, load_log
    from ..model.friction import save_friction
    from ..model.identify import identify, write_urdf
    from ..studies.estimate import trajectory

    out = output_file(args.out, suffix=".urdf", what="URDF file")
    friction_path = out.with_suffix(".friction.json")
    log = load_log(
        args.log,
        time=args.time,
        q=args.q,
        tau=args.tau,
        velocity=args.velocity,
        skip_bad=args.skip_bad,
        side=args.side,
    )
    robot = load_robot_of(args, args.robot)
    check_width(log, robot)
    traj, n_stale = trajectory(log, args.stale)
    result = identify(
        robot, traj, holdout=args.holdout, regularization=args.regularization, progress=True
    )
    zeroed = write_urdf(result, prepare(out))
    save_friction(friction_path, result.friction, result.offset)
    lines = [
        f"`{log.source}` on {robot.name}: {traj.t.size} samples ({n_stale} stale "
        f"{'dropped' if args.stale == 'drop' else 'kept'}); fitted on the first "
        f"{100 * (1 - args.holdout):.0f} % ({result.samples_fit} samples used), torque RMS "
        f"per joint (N m) on the held-back {100 * args.holdout:.0f} % "
        f"({result.samples_held_back} samples); regularization {args.regularization:g}; "
        f"{result.cost_evaluations} evaluations.",
        "",
        "| joint | before (URDF) | after (identified) | fit part, after | viscous (N m s/rad) "
        "| Coulomb (N m) | offset (N m) |",
        "|---|---|---|---|---|---|---|",
    ]
    for j, name in enumerate(robot.joint_names):
        lines.append(
            f"| {name} | {result.rms_before[j]:.3f} | {result.rms_after[j]:.3f} | "
            f"{result.rms_fit[j]:.3f} | {result.friction.viscous[j]:.3g} | "
            f"{result.friction.coulomb[j]:.3g} | {result.offset[j]:.3g} |"
        )
    lines += ["", "| body | mass before (kg) | mass after (kg) |", "|---|---|---|"]
    for j in range(robot.nv):
        lines.append(
            f"| {robot.model.names[j + 1]} | {robot.model.inertias[j + 1].mass:.3f} | "
            f"{result.pi[j, 0]:.3f} |"
        )
    if zeroed:
        lines += [
            "",
            f"Merged into the bodies above (mass 0 in the new file: load it with the "
            f"same --lock): {', '.join(zeroed)}.",
        ]
    report = out.with_suffix(".md")
    report.write_text("\n".join(lines) + "\n")
    out.with_suffix(".identify.json").write_text(
        json.dumps(
            {
                "joints": robot.joint_names,
                "rms_before": result.rms_before.tolist(),
                "rms_after": result.rms_after.tolist(),
                "rms_fit": result.rms_fit.tolist(),
                "masses_before": [
                    robot.model.inertias[j].mass for j in range(1, robot.model.njoints)
                ],
                "masses_after": result.pi[:, 0].tolist(),
                "merged_links": zeroed,
                "holdout": args.holdout,
                "regularization": args.regularization,
            },
            indent=2,
        )
    )
    print("\n".join(lines))
    print(f"wrote {out}, {friction_path}, {report} and {out.with_suffix('.identify.json')}")
    return 0
