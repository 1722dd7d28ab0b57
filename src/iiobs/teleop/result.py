"""A run's timing (:class:`RunPlan`) and what it gives (:class:`TeleopResult`)."""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import DivergedError


@dataclass(frozen=True)
class RunPlan:
    """A run's timing: ``steps`` control steps of ``control_dt`` (s), each ``substeps`` plant
    steps of ``h`` (s) with ``integrator``, logging every ``log_every``-th step."""

    duration: float
    control_dt: float
    h: float
    substeps: int
    steps: int
    log_every: int
    integrator: str

    @property
    def n_log(self) -> int:
        return self.steps // self.log_every + 1


@dataclass
class TeleopResult:
    """Time series of a run (arrays with first axis time), its metrics, and how it was run.

    ``divergence`` is the :class:`~iiobs.errors.DivergedError` of a run that diverged (its
    time, side, joint and quantity), None otherwise; ``diverged`` its message."""

    t: np.ndarray
    series: dict[str, np.ndarray]
    info: dict
    metrics: dict = field(default_factory=dict)
    divergence: DivergedError | None = None
    #: where Ctrl-C stopped the run ("t = ... s"); the series hold what was computed
    interrupted: str | None = None

    def __getitem__(self, name: str) -> np.ndarray:
        return self.series[name]

    @property
    def diverged(self) -> str | None:
        return None if self.divergence is None else str(self.divergence)

    def raise_if_diverged(self) -> TeleopResult:
        """This result, or its :class:`~iiobs.errors.DivergedError` raised."""
        if self.divergence is not None:
            raise self.divergence
        return self

    def save(self, directory: str | Path, stem: str) -> tuple[Path, Path]:
        """Write ``stem.npz`` (all arrays) and ``stem.csv`` (one column per scalar) to directory."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        npz = directory / f"{stem}.npz"
        arrays: dict[str, Any] = {"t": self.t, **self.series}
        np.savez_compressed(npz, **arrays)
        columns, data = ["t"], [self.t[:, None]]
        for name, arr in self.series.items():
            arr2 = arr.reshape(arr.shape[0], -1)
            columns += (
                [name] if arr2.shape[1] == 1 else [f"{name}_{i}" for i in range(arr2.shape[1])]
            )
            data.append(arr2)
        table = np.hstack(data)
        path = directory / f"{stem}.csv"
        with path.open("w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(columns)
            writer.writerows(np.round(table, 10).tolist())
        return npz, path
