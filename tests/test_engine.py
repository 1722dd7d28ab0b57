"""The engine: its two drivers give the same numbers, batches are their single runs, Python
classes of your own run as written, and a diverged run says where."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import iiobs
from iiobs.errors import ConfigError, DivergedError, IiobsError, InputError
from iiobs.estimators import ESTIMATORS, FiniteDifference
from iiobs.realism import PRESET_NAMES
from iiobs.scenario import arm_scenario, paper_scenario, prepare_run, resolve, run_prepared
from iiobs.teleop import ConstantDelay, HumanForce, SinusoidalDelay, Wall, driver_for

URDF = Path(__file__).parent / "urdf"
POSITIONS = ("q_master", "q_slave")


def _run(setup, feedback, duration, engine):
    run = prepare_run(setup, feedback, duration)
    return run.tele.run(run.plan, run.tele.start(**run.initial), engine=engine)


def _assert_same(a, b, tol: float) -> None:
    assert a.t.size == b.t.size and list(a.series) == list(b.series)
    assert a.diverged == b.diverged
    for name in a.series:
        x, y = a[name], b[name]
        assert np.array_equal(np.isnan(x), np.isnan(y)), name
        scale = 1.0 + np.nanmax(np.abs(x), initial=0.0)
        assert np.nanmax(np.abs(x - y), initial=0.0) <= tol * scale, name


_SETUPS: dict = {}


def _setup(source: str, preset: str):
    if (source, preset) not in _SETUPS:
        scenario = paper_scenario() if source == "paper" else arm_scenario(source)
        _SETUPS[source, preset] = resolve(scenario.with_realism(preset, 5))
    return _SETUPS[source, preset]


@pytest.mark.parametrize("source", ["paper", "ur5", str(URDF / "continuous.urdf")])
@pytest.mark.parametrize("preset", PRESET_NAMES)
def test_every_builtin_estimator_gives_the_same_run_in_both_drivers(source, preset):
    setup = _setup(source, preset)
    for feedback in ("state",) + ESTIMATORS:
        compiled = _run(setup, feedback, 0.4, "compiled")
        python = _run(setup, feedback, 0.4, "python")
        assert compiled.info["engine"] == "compiled" and python.info["engine"] == "python"
        assert compiled.diverged == python.diverged
        for name in POSITIONS:
            scale = 1.0 + np.abs(compiled[name]).max()
            assert np.abs(compiled[name] - python[name]).max() <= 1e-12 * scale, (feedback, name)
        _assert_same(compiled, python, 1e-12)
        if preset != "ideal":
            assert "torque_residual_master" in compiled.series


def test_the_wall_branch_and_packet_channels_agree_across_drivers():
    """Contact within milliseconds (the wall through the slave's start) under harsh realism."""
    sc = paper_scenario().with_realism("harsh", 2).updated({"wall.point": [0.0, 0.0, 0.0]})
    setup = resolve(sc)
    for feedback in ("observer", "kinematic_kalman"):
        compiled = _run(setup, feedback, 0.5, "compiled")
        assert compiled["contact"][-100:].all() and np.abs(compiled["force_wall"]).max() > 0
        _assert_same(compiled, _run(setup, feedback, 0.5, "python"), 1e-12)
        stats = compiled.info["realism_stats"]["master"]["channel_in"]
        assert stats["sent"] == 501 and stats["lost"] > 0


def test_a_runs_draws_do_not_depend_on_its_length():
    setup = _setup("ur5", "harsh")
    short, long = _run(setup, "levant", 0.3, "compiled"), _run(setup, "levant", 2.5, "compiled")
    n = short.t.size
    for name in short.series:
        np.testing.assert_array_equal(short[name], long[name][:n], err_msg=name)


def test_batch_members_are_their_single_runs():
    """Runs of different arms, realism draws, gains, delays, human forces and estimators in
    one call of the engine: each is bit for bit what it is alone."""

    def prepared():
        runs = []
        for source, preset, seed, fb, delay, amplitude in (
            ("paper", "typical", 1, "observer", 0.05, 4.0),
            ("paper", "ideal", 0, "finite_difference_bw2", 0.02, 6.0),
            ("ur5", "harsh", 3, "model_kalman", 0.0, 2.0),
            (str(URDF / "continuous.urdf"), "typical", 4, "observer_dob", 0.08, 3.0),
        ):
            scenario = paper_scenario() if source == "paper" else arm_scenario(source)
            run = prepare_run(resolve(scenario.with_realism(preset, seed)), fb, 1.0)
            run.tele.delay_master = SinusoidalDelay(delay / 2, delay / 2, 0.5)
            run.tele.delay_slave = ConstantDelay(delay)
            if source == "paper":
                run.tele.human = HumanForce(amplitude=amplitude)
            runs.append(run)
        return runs

    batch = run_prepared(prepared())
    assert all(r.info["batch"]["runs"] == 4 for r in batch)
    for i, run in enumerate(prepared()):
        single = run_prepared([run])[0]
        assert "batch" not in single.info
        _assert_same(single, batch[i], 0.0)
        assert single.metrics == {
            **batch[i].metrics,
            "wall_s": single.metrics["wall_s"],
            "realtime_factor": single.metrics["realtime_factor"],
        }


def test_simulate_batch_is_simulate_per_run():
    setup = resolve(paper_scenario())
    teles = [prepare_run(setup, "observer", 1.0).tele for _ in range(2)]
    teles[1].p = np.full(2, 60.0)
    initial = [{"q0_master": [0.1, 0.2]}, {"v0_slave": [0.5, 0.0]}]
    batch = iiobs.simulate_batch(teles, 1.0, initial=initial, log_every=5)
    for tele, init, res in zip(teles, initial, batch):
        _assert_same(tele.simulate(1.0, log_every=5, **init), res, 0.0)
    with pytest.raises(ConfigError, match="2 runs but 1 initial"):
        iiobs.simulate_batch(teles, 1.0, initial=initial[:1])


class HalfDifference:
    """A user's estimator: half the backward difference (deliberately wrong)."""

    name = "half_difference"

    def __init__(self, nv: int) -> None:
        self.nv, self._xh, self._y = nv, np.zeros(nv), np.zeros(nv)

    def reset(self, y0, xh0=None) -> None:
        self._y = np.array(y0, float)

    def step(self, y, u, dt, x_true=None):
        self._xh = 0.5 * (y - self._y) / dt
        self._y = np.array(y, float)
        return self._xh

    @property
    def xh(self):
        return self._xh


def test_a_users_estimator_runs_as_written_in_the_python_driver():
    robot = iiobs.load_robot("planar_2dof")
    tele = iiobs.Teleoperator(
        robot,
        iiobs.load_robot("planar_2dof"),
        HalfDifference(2),
        HalfDifference(2),
        human=HumanForce(),
        wall=Wall(),
    )
    assert driver_for(tele) == (
        "python",
        "the master's estimator (HalfDifference) is a Python class",
    )
    res = tele.simulate(0.5)
    assert res.info["engine"] == "python" and res.diverged is None
    expected = 0.5 * np.diff(res["y_master"], axis=0) / 1e-3
    np.testing.assert_allclose(res["xh_master"][1:], expected, rtol=1e-12, atol=1e-12)
    assert np.isnan(res["r_master"]).all() and np.isnan(res["Vo"]).all()
    with pytest.raises(ConfigError, match="engine 'compiled' cannot run this: the master's"):
        tele.simulate(0.1, engine="compiled")


def test_a_subclass_of_a_builtin_estimator_is_never_replaced_by_it():
    class Doubled(FiniteDifference):
        def step(self, y, u, dt, x_true=None):
            return 2.0 * super().step(y, u, dt, x_true)

    robot = iiobs.load_robot("planar_2dof")
    plain = iiobs.Teleoperator(
        robot,
        robot,
        FiniteDifference(2, None),
        FiniteDifference(2, None),
        human=HumanForce(),
        wall=Wall(),
    ).simulate(0.3)
    doubled_est = Doubled(2, None)
    tele = iiobs.Teleoperator(
        robot, robot, doubled_est, FiniteDifference(2, None), human=HumanForce(), wall=Wall()
    )
    assert driver_for(tele)[0] == "python"
    doubled = tele.simulate(0.3)
    assert doubled.info["engine"] == "python"
    np.testing.assert_allclose(
        doubled["xh_master"][1:], 2 * np.diff(doubled["y_master"], axis=0) / 1e-3, rtol=1e-9
    )
    assert not np.allclose(doubled["q_master"], plain["q_master"])


def test_a_users_human_force_is_honoured_by_the_compiled_driver():
    class Push(HumanForce):
        def force(self, t):
            return np.array([0.0, 3.0 if t >= 0.2 else 0.0, 0.0])

    robot = iiobs.load_robot("planar_2dof")
    bounds = iiobs.Bounds(lam1=0.3, lam2=20.0, c=5.0)
    tele = iiobs.Teleoperator(
        robot,
        robot,
        iiobs.AugmentedIIObserver(robot, bounds),
        iiobs.AugmentedIIObserver(robot, bounds),
        human=Push(),
        wall=Wall(),
    )
    res = tele.simulate(0.5)
    assert res.info["engine"] == "compiled"
    expected = np.where(res.t >= 0.2, 3.0, 0.0)
    np.testing.assert_array_equal(res["force_human"][:, 1], expected)
    assert np.all(res["q_master"][res.t < 0.2] == 0.0)  # no gravity in the plane, no push yet


def test_a_wall_subclass_with_its_own_force_is_refused():
    class Sticky(Wall):
        def force(self, position, velocity):
            return np.zeros(3)

    with pytest.raises(ConfigError, match="a subclass cannot replace force"):
        Sticky()


def test_a_diverged_run_says_when_where_and_which_joint():
    setup = resolve(paper_scenario())
    runs = [prepare_run(setup, "state", 2.0) for _ in range(3)]
    runs[1].tele.p = np.full(2, 1e7)  # far beyond what a 1 kHz held torque can stabilise
    results = run_prepared(runs)
    assert results[0].diverged is None and results[2].diverged is None
    bad = results[1].divergence
    assert isinstance(bad, DivergedError) and not isinstance(bad, InputError)
    assert bad.side in ("master", "slave") and bad.joint in (0, 1)
    assert bad.quantity in ("position", "velocity") and 0 < bad.time < 2.0
    assert f"t = {bad.time:.4f} s" in str(bad) and "joint" in str(bad)
    with pytest.raises(DivergedError):
        results[1].raise_if_diverged()
    alone = prepare_run(setup, "state", 2.0)
    alone.tele.p = np.full(2, 1e7)
    python = alone.tele.run(alone.plan, alone.tele.start(**alone.initial), engine="python")
    assert python.diverged == results[1].diverged and python.t.size == results[1].t.size
    _assert_same(results[0], results[2], 0.0)


def test_errors_are_categories_of_one_base():
    assert issubclass(ConfigError, InputError) and issubclass(InputError, IiobsError)
    assert issubclass(DivergedError, IiobsError) and not issubclass(DivergedError, InputError)
    with pytest.raises(iiobs.ModelError):
        iiobs.load_robot("no_such_robot_anywhere")
    with pytest.raises(ConfigError):
        iiobs.PDGains(alpha_master=0.5)


def test_a_model_changed_after_a_run_is_not_run_from_a_stale_copy():
    setup = resolve(paper_scenario())
    before = _run(setup, "state", 0.5, "compiled")
    setup.master.model.armature = setup.master.model.armature + 0.5
    try:
        after = _run(setup, "state", 0.5, "compiled")
        assert not np.allclose(before["q_master"], after["q_master"])
        _assert_same(_run(setup, "state", 0.5, "python"), after, 0.0)
    finally:
        setup.master.model.armature = setup.master.model.armature - 0.5
