"""Tuning every estimator of a scenario on a training run, and the tuned-settings file.

The training run is the scenario with its own realism seed; each estimator is tuned in its
loop (:func:`tune_on_run`). Settings tuned on one seed are evaluated on others:
:func:`tuned_knobs` refuses the same one. Logs are tuned open loop
(:func:`tune_on_log`).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from .errors import IiobsError
from .estimate import evaluate, tune_knobs
from .estimators import KINDS
from .estimators.tuning import Trajectory, Tuned, search
from .scenario import Scenario, parse_knobs, resolve, simulate
from .schema import read_json_object

#: Training runs are this long at most (s): each candidate setting is one such run, and the
#: default scenarios' first contact happens within it.
TRAINING_SECONDS = 6.0


def tunable(names) -> list[str]:
    """The estimators among ``names`` that have knobs."""
    return [n for n in names if KINDS[n].knobs]


def tune_on_run(scenario: Scenario, names, seed: int, duration: float | None = None,
                progress: bool = False) -> tuple[dict[str, Tuned], dict]:
    """Tune each of ``names`` in the loop of a training run of ``scenario`` with realism seed
    ``seed``: every candidate setting is a closed-loop run with that estimator, scored by the
    RMS velocity error of the master's estimate after 0.5 s (a diverged run is infinitely
    bad). Open-loop replay on a state-feedback run picks settings whose lag destabilises the
    delayed P+d loop (measured: ur5 and panda under typical realism), so it is not used here.
    Returns ({name: Tuned}, the training run's description)."""
    sc = scenario.with_realism(seed=seed)
    setup = resolve(sc)
    duration = min(duration or sc[""]["duration"], TRAINING_SECONDS)
    rate = sc["control"]["rate_hz"]
    out = {}
    for name in tunable(names):
        if progress:
            print(f"  tuning {name} in the loop of {sc.name} (seed {seed}, {duration:g} s)...",
                  file=sys.stderr, flush=True)

        def cost(knobs, name=name):
            setup.scenario.knobs = {name: knobs}
            run = simulate(setup, name, duration=duration)
            if run.diverged:
                return np.inf
            err = (run["xh_master"] - run["qd_master"])[run.t > 0.5]
            return float(np.sqrt(np.mean(err**2)))

        out[name] = search(name, cost, rate, grid=9, refine=12)
    source = {"kind": "run", "scenario": sc.name, "master": setup.master.name,
              "slave": setup.slave.name, "realism": sc.realism.preset, "seed": seed,
              "duration": duration, "in_loop": True}
    return out, source


def tuned_document(tuned: dict[str, Tuned], source: dict) -> dict:
    return {"source": source, "knobs": {n: t.knobs for n, t in tuned.items()},
            "train_rms": {n: t.rms for n, t in tuned.items()},
            "evaluations": {n: t.evaluations for n, t in tuned.items()}}


def load_tuned(path: str | Path) -> dict:
    """A tuned-settings file written by ``iiobs tune`` (its knobs checked by the scenario)."""
    doc = read_json_object(path, "tuned-settings file")
    if not (isinstance(doc.get("knobs"), dict)
            and isinstance(doc.get("source"), dict)):
        raise IiobsError(f"{path}: not a tuned-settings file (needs 'source' and 'knobs')")
    return doc


def tuned_knobs(doc: dict, where: str, scenario: Scenario) -> dict:
    """The knobs of a tuned-settings document for ``scenario``, refused if they were tuned on
    the run it is (same arm, realism preset and seed)."""
    src = doc["source"]
    realism = scenario.realism
    if (src.get("kind") == "run" and src.get("seed") == realism.seed
            and src.get("realism") == realism.preset
            and src.get("master") == Path(scenario["robots"]["master"]).stem):
        raise IiobsError(f"{where}: tuned on {src['master']} under {src['realism']} with seed "
                         f"{realism.seed}; evaluate on another --seed")
    return parse_knobs(doc["knobs"], where)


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
