"""The compiled loop (iiobs.lockstep) against the Python loop, and batches against single runs."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from iiobs import lockstep, native
from iiobs.delay import ConstantDelay, SinusoidalDelay
from iiobs.environment import HumanForce
from iiobs.errors import IiobsError
from iiobs.realism.config import plant_only_table
from iiobs.scenario import arm_scenario, paper_scenario, prepare_run, resolve, run_prepared

pytestmark = pytest.mark.skipif(not native.load(), reason=f"no compiled library: "
                                f"{native.unavailable_reason()}")

URDF = Path(__file__).parent / "urdf"
POSITIONS = ("q_master", "q_slave", "qd_master", "qd_slave", "xh_master", "xh_slave")


def _run(setup, feedback, duration, engine):
    run = prepare_run(setup, feedback, duration)
    return run.tele.run(run.plan, run.tele.start(run.plan, **run.initial), engine=engine)


def _assert_same(a, b, tol: float) -> None:
    assert a.t.size == b.t.size and list(a.series) == list(b.series)
    assert a.diverged == b.diverged
    for name in a.series:
        x, y = a[name], b[name]
        assert np.array_equal(np.isnan(x), np.isnan(y)), name
        scale = 1.0 if name in POSITIONS else 1.0 + np.nanmax(np.abs(x), initial=0.0)
        assert np.nanmax(np.abs(x - y), initial=0.0) <= tol * scale, name


def _plant_only(scenario, preset: str, seed: int):
    return dataclasses.replace(scenario, realism_table=plant_only_table(preset, seed))


def test_paper_run_is_the_python_loops_to_1e9_rad():
    setup = resolve(paper_scenario())
    for feedback in ("observer", "state", "finite_difference"):
        py = _run(setup, feedback, 3.0, "python")
        c = _run(setup, feedback, 3.0, "compiled")
        assert py.info["engine"] == "python" and c.info["engine"] == "compiled"
        _assert_same(py, c, 1e-9)
    # contact happened: the wall branch is exercised
    assert c["contact"].any() or _run(setup, "observer", 8.0, "compiled")["contact"].any()


@pytest.mark.parametrize("source, preset", [("ur5", "harsh"), (str(URDF / "continuous.urdf"),
                                                                 "typical")])
def test_plant_errors_friction_and_continuous_joints_match_the_python_loop(source, preset):
    setup = resolve(_plant_only(arm_scenario(source), preset, 7))
    assert setup.scenario.realism.plant.inertia_error > 0
    for feedback in ("observer", "finite_difference"):
        py = _run(setup, feedback, 0.6, "python")
        c = _run(setup, feedback, 0.6, "compiled")
        assert "torque_residual_master" in c.series
        _assert_same(py, c, 1e-9)


def test_batch_members_are_their_single_runs():
    """Runs differing in realism draw, gains, delays, human force and estimator knobs, in one
    lockstep batch: each is bit for bit what it is alone."""
    variants = []
    for seed, p, delay, amplitude, kr in (
            (1, 100.0, 0.05, 4.0, 5.0), (2, 80.0, 0.02, 6.0, 3.0), (3, 90.0, 0.0, 2.0, 8.0),
            (4, 100.0, 0.08, 4.0, 5.0)):
        sc = _plant_only(paper_scenario(), "typical", seed)
        sc.values["control"]["p"] = p
        sc.values["observer"]["kr"] = kr
        variants.append((resolve(sc), delay, amplitude))
    feedbacks = ["observer", "state", "observer", "finite_difference"]

    def prepared():
        runs = []
        for (setup, delay, amplitude), fb in zip(variants, feedbacks):
            run = prepare_run(setup, fb, 2.0)
            run.tele.delay_master = SinusoidalDelay(delay / 2, delay / 2, 0.5)
            run.tele.delay_slave = ConstantDelay(delay)
            run.tele.human = HumanForce(amplitude=amplitude)
            runs.append(run)
        return runs

    batch = run_prepared(prepared())
    assert all(r.info["lockstep"]["runs"] == 4 for r in batch)
    for i, run in enumerate(prepared()):
        single = run_prepared([run])[0]
        assert "lockstep" not in single.info
        _assert_same(single, batch[i], 1e-12)
        assert single.metrics == {**batch[i].metrics, "wall_s": single.metrics["wall_s"],
                                  "realtime_factor": single.metrics["realtime_factor"]}
    # and the first one through the Python loop
    run = prepared()[0]
    py = run.tele.run(run.plan, run.tele.start(run.plan, **run.initial), engine="python")
    _assert_same(py, batch[0], 1e-9)


def test_a_run_that_blows_up_stops_alone_with_the_python_loops_message():
    setup = resolve(paper_scenario())
    runs = [prepare_run(setup, "state", 2.0) for _ in range(3)]
    runs[1].tele.p = np.full(2, 1e7)  # far beyond what a 1 kHz held torque can stabilise
    results = run_prepared(runs)
    assert results[0].diverged is None and results[2].diverged is None
    assert "blow-up" in results[1].diverged or "not finite" in results[1].diverged
    alone = prepare_run(setup, "state", 2.0)
    alone.tele.p = np.full(2, 1e7)
    py = alone.tele.run(alone.plan, alone.tele.start(alone.plan, **alone.initial),
                        engine="python")
    assert py.diverged == results[1].diverged and py.t.size == results[1].t.size
    _assert_same(results[0], results[2], 0.0)


def test_what_the_compiled_loop_does_not_run_goes_to_the_python_loop():
    sc = paper_scenario().with_realism("typical")
    setup = resolve(sc)
    run = prepare_run(setup, "observer", 0.2)
    assert "sensors" in lockstep.unsupported(run.tele)
    assert run_prepared([run])[0].info["engine"] == "python"
    with pytest.raises(IiobsError, match="engine 'compiled' cannot run this: joint sensors"):
        run.tele.run(run.plan, run.tele.start(run.plan, **run.initial), engine="compiled")
    levant = prepare_run(resolve(paper_scenario()), "levant", 0.2)
    assert "levant" in lockstep.unsupported(levant.tele)


def test_a_batch_is_one_arm_pair():
    a = prepare_run(resolve(paper_scenario()), "observer", 0.1)
    b = prepare_run(resolve(arm_scenario(str(URDF / "continuous.urdf"))), "observer", 0.1)
    with pytest.raises(IiobsError, match="one arm pair"):
        lockstep.run_planned([a.tele, b.tele], a.plan,
                             [a.tele.start(a.plan, **a.initial), b.tele.start(a.plan, **b.initial)])
    # run_prepared sorts them into separate batches instead
    results = run_prepared([a, b])
    assert all("lockstep" not in r.info and r.diverged is None for r in results)


def test_simulate_lockstep_is_simulate_per_run():
    import iiobs

    setup = resolve(paper_scenario())
    teles = [prepare_run(setup, "observer", 1.0).tele for _ in range(2)]
    teles[1].p = np.full(2, 60.0)
    initial = [{"q0_master": [0.1, 0.2]}, {"v0_slave": [0.5, 0.0]}]
    batch = iiobs.simulate_lockstep(teles, 1.0, initial=initial, log_every=5)
    for tele, init, res in zip(teles, initial, batch):
        _assert_same(tele.simulate(1.0, log_every=5, **init), res, 1e-12)
    with pytest.raises(IiobsError, match="2 runs but 1 initial"):
        iiobs.simulate_lockstep(teles, 1.0, initial=initial[:1])


def test_a_model_changed_after_a_run_is_not_run_from_a_stale_copy():
    setup = resolve(paper_scenario())
    before = _run(setup, "state", 0.5, "compiled")
    setup.master.model.armature = setup.master.model.armature + 0.5
    try:
        after = _run(setup, "state", 0.5, "compiled")
        assert not np.allclose(before["q_master"], after["q_master"])
        _assert_same(_run(setup, "state", 0.5, "python"), after, 1e-9)
    finally:
        setup.master.model.armature = setup.master.model.armature - 0.5
