"""Runs of a resolved scenario: built and checked (:func:`prepare_run`), then run in shared
calls of the engine (:func:`run_prepared`, :func:`simulate`) with their metrics."""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from ..estimators import KINDS, build
from ..model.robot import Robot
from ..teleop import RunPlan, Teleoperator, TeleopResult
from ..teleop.metrics import run_metrics
from .setup import Setup, model_friction, observer_parameters, resolve, vector_or_default
from .spec import FEEDBACKS, Scenario, arm_scenario, load_scenario


def _estimator(name: str, robot: Robot, setup: Setup, side: str, knobs: dict | None):
    kind = KINDS.get(name)
    if kind is None:
        raise ConfigError(f"unknown feedback '{name}' (choose from {', '.join(FEEDBACKS)})")
    sc = setup.scenario
    observer = observer_parameters(setup, side) if kind.observer else None
    est = build(
        name,
        robot,
        sc.knobs.get(name, {}) if knobs is None else knobs,
        observer,
        rate_hz=sc.control.rate_hz,
        friction=model_friction(sc.realism, robot, f"{side} {robot.name}"),
    )
    if observer is None:
        return est, {}
    ob = sc.observer
    given = ob.xh0_master if side == "master" else ob.xh0_slave
    xh0 = vector_or_default(given, np.zeros(robot.nv), f"observer xh0_{side}", robot.nv)
    return est, {"xh0": xh0, "r0": ob.r0}


@dataclass
class PreparedRun:
    """One run of a resolved scenario, built and checked, not yet run: its Teleoperator, the
    timing :meth:`Teleoperator.plan` checked, and the keyword arguments of its start."""

    setup: Setup
    feedback: str
    tele: Teleoperator
    plan: RunPlan
    initial: dict
    label: str

    def finish(self, result: TeleopResult) -> TeleopResult:
        """``result`` of this run (however it was run) with what it was (scenario, feedback,
        bounds) in its info and its metrics."""
        setup = self.setup
        result.info.update(
            scenario=setup.scenario.name,
            feedback=self.feedback,
            bounds_master=setup.bounds_master.as_dict(),
            bounds_slave=setup.bounds_slave.as_dict(),
        )
        result.metrics = run_metrics(result)
        return result


def prepare_run(
    setup: Setup, feedback: str, duration: float | None = None, knobs: dict | None = None
) -> PreparedRun:
    """The run of ``setup`` with ``feedback`` velocity (state, observer, finite_difference,
    ...), ``duration`` s (default: the scenario's), the estimator's ``knobs`` (default: the
    scenario's [knobs.NAME]); warns if its gains violate Eq. 14."""
    sc = setup.scenario
    est_m, init_m = _estimator(feedback, setup.master, setup, "master", knobs)
    est_s, init_s = _estimator(feedback, setup.slave, setup, "slave", knobs)
    tele = Teleoperator(
        setup.master,
        setup.slave,
        est_m,
        est_s,
        setup.gains,
        setup.delay_master,
        setup.delay_slave,
        setup.human,
        setup.wall,
        measure_interaction=sc.observer.measure_interaction,
        realism=sc.realism,
    )
    if not tele.gain_check.satisfied:
        warnings.warn(
            f"{sc.name}: gains violate Eq. 14 ({tele.gain_check.describe()}); "
            "stability is not guaranteed",
            stacklevel=2,
        )
    ctl = sc.control
    plan = tele.plan(
        duration if duration is not None else sc.duration,
        1.0 / ctl.rate_hz,
        None if ctl.plant_dt == "auto" else ctl.plant_dt,
        ctl.log_every,
        ctl.integrator,
    )
    initial = {
        "q0_master": setup.q0_master,
        "q0_slave": setup.q0_slave,
        "v0_master": setup.v0_master,
        "v0_slave": setup.v0_slave,
        "init_master": init_m,
        "init_slave": init_s,
    }
    return PreparedRun(setup, feedback, tele, plan, initial, f"{sc.name} [{feedback}]")


#: The logs of one call of the engine stay under this many bytes: a larger group of runs is
#: split into several calls.
BATCH_LOG_BYTES = 1 << 29


def run_prepared(runs: list[PreparedRun], progress: bool = False) -> list[TeleopResult]:
    """Run ``runs``: those of one timing in shared calls of the engine (each with the result
    it gets alone). Results in the order of ``runs``."""
    from ..teleop.engine import log_bytes
    from ..teleop.engine import simulate as run_engine

    results: list[TeleopResult | None] = [None] * len(runs)
    groups: dict[RunPlan, list[int]] = {}
    for i, run in enumerate(runs):
        groups.setdefault(run.plan, []).append(i)
    for plan, members in groups.items():
        size = max(1, BATCH_LOG_BYTES // log_bytes(plan, max(runs[i].tele.nv for i in members)))
        for first in range(0, len(members), size):
            batch = members[first : first + size]
            starts = [runs[i].tele.start(**runs[i].initial) for i in batch]
            label = runs[batch[0]].label if len(batch) == 1 else f"{len(batch)} runs"
            done = run_engine([runs[i].tele for i in batch], plan, starts, progress, label)
            for i, result in zip(batch, done):
                results[i] = result
    done_results = [r for r in results if r is not None]
    assert len(done_results) == len(runs)  # every group ran
    for run, result in zip(runs, done_results):
        run.finish(result)
    return done_results


def simulate(
    setup: Setup, feedback: str, duration: float | None = None, progress: bool = False
) -> TeleopResult:
    """One run of the scenario with ``feedback`` velocity (state, observer, finite_difference)."""
    return run_prepared([prepare_run(setup, feedback, duration)], progress)[0]


def run_scenario(
    scenario: Scenario | str, feedback: str = "observer", duration: float | None = None
) -> TeleopResult:
    """Run a scenario: a :class:`Scenario`, a scenario file's path or a robot's name (its
    default scenario), with ``feedback`` velocity for both arms (``state`` for the baseline,
    ``observer`` for the paper's, or any estimator name), for ``duration`` s (default: the
    scenario's). The result holds every time series and the run's ``metrics``."""
    if isinstance(scenario, str):
        scenario = load_scenario(scenario) if scenario.endswith(".toml") else arm_scenario(scenario)
    return simulate(resolve(scenario), feedback, duration)
