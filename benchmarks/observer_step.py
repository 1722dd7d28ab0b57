"""Per-step cost of the observer against one bare pinocchio.aba call on the same model.

    python benchmarks/observer_step.py [--repeat N]

Prints a table of medians (us) measured in this one run, and the ratio step / aba.
"""

from __future__ import annotations

import argparse
import platform
import timeit

import numpy as np
import pinocchio as pin

import iiobs

ARMS = [("planar_2dof", ()), ("ur5", ()), ("talos_arm", ()),
        ("panda", ("panda_finger_joint1", "panda_finger_joint2")), ("baxter", ())]


def median_us(fn, number: int, repeat: int) -> float:
    return float(np.median(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e6)


def measure(name: str, locked, number: int, repeat: int) -> dict:
    robot = iiobs.load_robot(name, locked_joints=locked)
    bounds = iiobs.Bounds(lam1=0.01, lam2=5.0, c=3.0)  # cost does not depend on the values
    obs = iiobs.AugmentedIIObserver(robot, bounds)
    rng = np.random.default_rng(0)
    y = robot.q_reference + 0.1 * rng.standard_normal(robot.nv)
    obs.reset(y, xh0=0.1 * rng.standard_normal(robot.nv))
    u = robot.gravity(y)
    cfg = robot.configuration(y)
    m, d, v = robot.model, robot.data, 0.1 * np.ones(robot.nv)
    fd = iiobs.FiniteDifference(robot.nv, 50.0)
    fd.reset(y)
    aba = median_us(lambda: pin.aba(m, d, cfg, v, u), number, repeat)
    step = median_us(lambda: obs.step(y, u, 1e-3), number, repeat)
    fd_step = median_us(lambda: fd.step(y, u, 1e-3), number, repeat)
    return dict(robot=name, nv=robot.nv, aba=aba, step=step, fd=fd_step)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--number", type=int, default=20000)
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    print(f"# {platform.processor() or platform.machine()}, Python {platform.python_version()}, "
          f"pinocchio {pin.__version__}, numpy {np.__version__}")
    print(f"| robot | nv | aba (us) | observer step (us) | step / aba | FD step (us) |")
    print("|---|---|---|---|---|---|")
    for name, locked in ARMS:
        row = measure(name, locked, args.number, args.repeat)
        print(f"| {row['robot']} | {row['nv']} | {row['aba']:.2f} | {row['step']:.2f} | "
              f"{row['step'] / row['aba']:.2f} | {row['fd']:.2f} |")


if __name__ == "__main__":
    main()
