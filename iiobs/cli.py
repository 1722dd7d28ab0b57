"""The ``iiobs`` command: a thin layer over the API. Bad input exits 2 with one readable line."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Sequence

import numpy as np

from .errors import IiobsError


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
    return parser


def main(argv: Sequence[str] | None = None) -> int:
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
