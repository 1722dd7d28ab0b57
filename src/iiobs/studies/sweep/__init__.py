"""Sweeps: a grid of teleoperation runs from a TOML file, run on a process pool or a Dask
cluster, resumable, aggregated over seeds."""

from .grid import Point, Sweep, load_sweep, parse_sweep
from .runner import run_sweep, simulate_points
from .summary import aggregate, write_summary

__all__ = [
    "Point",
    "Sweep",
    "aggregate",
    "load_sweep",
    "parse_sweep",
    "run_sweep",
    "simulate_points",
    "write_summary",
]
