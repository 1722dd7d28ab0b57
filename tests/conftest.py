"""Shared, session-cached robots: loading is cheap, but bounds estimation is not."""

from __future__ import annotations

import functools

import numpy as np
import pytest

import iiobs

PANDA_FINGERS = ("panda_finger_joint1", "panda_finger_joint2")


@functools.lru_cache(maxsize=None)
def robot(name: str) -> iiobs.Robot:
    locked = PANDA_FINGERS if name == "panda" else ()
    return iiobs.load_robot(name, locked_joints=locked)


@functools.lru_cache(maxsize=None)
def estimated_bounds(name: str) -> iiobs.Bounds:
    return iiobs.estimate_bounds(robot(name), samples=1024, refine=2)


def random_state(r: iiobs.Robot, rng: np.random.Generator, speed: float = 1.0):
    lo = np.where(np.isfinite(r.lower_limits), r.lower_limits, -np.pi)
    hi = np.where(np.isfinite(r.upper_limits), r.upper_limits, np.pi)
    return rng.uniform(lo, hi), speed * rng.standard_normal(r.nv)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture
def planar() -> iiobs.Robot:
    return robot("planar_2dof")


PAPER_BOUNDS = iiobs.Bounds(lam1=0.3, lam2=20.0, c=5.0)
