"""The observer's bounds kept per model: computed once for the same model (file, locks,
armature, limits) and search settings, read back in milliseconds."""

from __future__ import annotations

import functools
import hashlib
import json
import os
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..errors import IiobsError
from .bounds import Bounds, estimate_bounds
from .robot import Robot


def cache_dir() -> Path:
    """Where computed bounds are kept: $IIOBS_CACHE_DIR, else $XDG_CACHE_HOME/iiobs/bounds,
    else ~/.cache/iiobs/bounds."""
    if os.environ.get("IIOBS_CACHE_DIR"):
        return Path(os.environ["IIOBS_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "iiobs" / "bounds"


@functools.cache
def _code_digest() -> bytes:
    """The search's code, read once: a change to it invalidates the cache."""
    here = Path(__file__).parent
    return hashlib.sha256(
        b"".join((here / f).read_bytes() for f in ("bounds.py", "coriolis.py"))
    ).digest()


def _cache_key(robot: Robot, settings: dict) -> str:
    """A hash of everything the bounds depend on: the model as Pinocchio holds it (bodies,
    joints, limits, armature: so locking, chains and file edits all count), the search
    settings and this module's code."""
    h = hashlib.sha256()
    h.update(robot.model.saveToString().encode())
    for arr in (robot.model.armature, robot.lower_limits, robot.upper_limits):
        h.update(np.ascontiguousarray(arr, float).tobytes())
    h.update(json.dumps(settings, sort_keys=True).encode())
    h.update(_code_digest())
    return h.hexdigest()[:32]


def cached_bounds(
    robot: Robot,
    margin: float = 0.05,
    samples: int | None = None,
    budget: float | None = None,
    progress: bool = False,
    cache: bool = True,
) -> Bounds:
    """:func:`estimate_bounds` with its default search, kept in :func:`cache_dir` per model
    hash, so the same model (file, locks, armature) is computed once. A cache that cannot be
    read or written is skipped, never an error."""
    settings = {"margin": margin, "samples": samples, "budget": budget}
    path = cache_dir() / f"{_cache_key(robot, settings)}.json" if cache else None
    if path is not None and path.is_file():
        try:
            bounds = Bounds.from_dict(json.loads(path.read_text()))
            if bounds.search is not None:
                return replace(bounds, search=replace(bounds.search, cached=True))
        except (OSError, ValueError, KeyError, TypeError, IiobsError):
            pass
    bounds = estimate_bounds(
        robot, margin=margin, samples=samples, budget=budget, progress=progress
    )
    if path is not None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_text(json.dumps(bounds.as_dict()))
            os.replace(tmp, path)
        except OSError:
            pass
    return bounds
