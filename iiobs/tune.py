"""Tuning every estimator of a scenario on a training run, and the tuned-settings file.

The training run is the scenario under state feedback (so its trajectory does not depend on
any estimator), logged at every control step, with its own realism seed; each estimator is
tuned on what the master's estimator saw there (:mod:`iiobs.estimators.tuning`). Settings
tuned on one seed are evaluated on others: :func:`check_not_tuned_on` refuses the same one.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from .errors import IiobsError
from .estimate import evaluate, tune_knobs
from .estimators import KINDS, FrictionCompensated
from .estimators.tuning import Trajectory, Tuned, tune
from .scenario import Scenario, model_friction, observer_parameters, resolve, simulate

#: Training runs are this long at most (s): contact and release happen within it on the
#: default scenarios.
TRAINING_SECONDS = 10.0


def tunable(names) -> list[str]:
    """The estimators among ``names`` that have knobs."""
    return [n for n in names if KINDS[n].knobs]


def tune_on_run(scenario: Scenario, names, seed: int, duration: float | None = None,
                progress: bool = False, slave: str | None = None) -> tuple[dict[str, Tuned], dict]:
    """Tune each of ``names`` on a training run of ``scenario`` with realism seed ``seed``.
    Returns ({name: Tuned}, the training run's description)."""
    sc = scenario.with_realism(seed=seed)
    sc.values["control"]["log_every"] = 1
    setup = resolve(sc, slave_override=slave)
    duration = min(duration or sc[""]["duration"], TRAINING_SECONDS)
    run = simulate(setup, "state", duration=duration)
    if run.diverged:
        raise IiobsError(f"{sc.name}: the training run diverged ({run.diverged})")
    traj = Trajectory.from_result(run, "master")
    robot = setup.master
    friction = model_friction(setup.realism, robot, f"master {robot.name}")
    out = {}
    for name in tunable(names):
        if progress:
            print(f"  tuning {name} on {sc.name} (seed {seed}, {duration:g} s)...",
                  file=sys.stderr, flush=True)
        wrap = ((lambda est: FrictionCompensated(est, friction))
                if friction is not None and KINDS[name].uses_model else None)
        observer = observer_parameters(setup, "master") if name.startswith("observer") else None
        out[name] = tune(name, robot, traj, observer, wrap=wrap)
    source = {"kind": "run", "scenario": sc.name, "master": setup.master.name,
              "slave": setup.slave.name, "realism": sc.realism.preset, "seed": seed,
              "duration": duration}
    return out, source


def tuned_document(tuned: dict[str, Tuned], source: dict) -> dict:
    return {"source": source, "knobs": {n: t.knobs for n, t in tuned.items()},
            "train_rms": {n: t.rms for n, t in tuned.items()},
            "evaluations": {n: t.evaluations for n, t in tuned.items()}}


def load_tuned(path: str | Path) -> dict:
    """A tuned-settings file written by ``iiobs tune`` (its knobs checked by the scenario)."""
    path = Path(path)
    if not path.is_file():
        raise IiobsError(f"{path}: no such tuned-settings file")
    try:
        doc = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise IiobsError(f"{path}: not JSON ({exc})") from None
    if not (isinstance(doc, dict) and isinstance(doc.get("knobs"), dict)
            and isinstance(doc.get("source"), dict)):
        raise IiobsError(f"{path}: not a tuned-settings file (needs 'source' and 'knobs')")
    return doc


def check_not_tuned_on(doc: dict, robots, presets, seed: int, where: str) -> None:
    """Refuse to evaluate settings on the run they were tuned on."""
    src = doc["source"]
    if src.get("kind") != "run":
        return
    if src.get("seed") == seed and src.get("realism") in presets and src.get("master") in robots:
        raise IiobsError(f"{where}: tuned on {src['master']} under {src['realism']} with seed "
                         f"{seed}; evaluate on another --seed")


def tune_on_log(traj: Trajectory, robot, names, train_until: float, observer: dict,
                refs: dict[str, np.ndarray], settle: float = 0.5) -> tuple[list[dict], dict]:
    """Tune each of ``names`` on the log's t < train_until, then run it causally over the whole
    log and score it on t >= train_until against each of ``refs`` (name -> N x nv). Returns
    (one row per estimator and reference, the tuned-settings document)."""
    test = traj.t >= max(train_until, traj.t[0] + settle)
    if not test.any():
        raise IiobsError(f"{traj.source}: no samples after --train-until {train_until} s")
    tuned = tune_knobs(traj, robot, names, observer, train_until, settle=settle)
    rows, _ = evaluate(traj, robot, names, {n: t.knobs for n, t in tuned.items()}, observer,
                       refs, test)
    for row in rows:
        row["train_rms"] = tuned[row["estimator"]].rms if row["estimator"] in tuned else None
    source = {"kind": "log", "file": traj.source, "train_until": train_until}
    return rows, tuned_document(tuned, source)
