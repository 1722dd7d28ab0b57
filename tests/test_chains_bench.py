"""Generated chains and the benchmark plumbing (timings themselves are not asserted)."""

from __future__ import annotations

import numpy as np
import pytest

import iiobs
from iiobs.bench.measure import step_costs
from iiobs.bench.report import report
from iiobs.model.chains import serial_chain_urdf, write_chain
from iiobs.model.sources import BUNDLED_ROBOTS_DIR


@pytest.mark.parametrize("n", [1, 2, 7, 50])
def test_chain_is_a_realistic_arm(n, tmp_path):
    robot = iiobs.load_robot(write_chain(n, tmp_path))
    assert robot.nv == n and robot.frame == "tool"
    mass = sum(inertia.mass for inertia in robot.model.inertias)
    assert 10 < mass < 150  # kg: an arm, not a toy
    rng = np.random.default_rng(n)
    q = rng.uniform(-2.9, 2.9, n)
    assert np.linalg.eigvalsh(robot.mass_matrix(q))[0] > 0


def test_bundled_chains_match_the_generator():
    for n in (2, 5, 10, 20, 35, 50):
        assert (BUNDLED_ROBOTS_DIR / f"chain_{n}.urdf").read_text() == serial_chain_urdf(n)


def test_chain_length_is_validated():
    with pytest.raises(iiobs.IiobsError, match="chain length"):
        serial_chain_urdf(0)


def test_bench_measures_and_reports():
    row = step_costs("planar_2dof", [], number=50, repeat=1)
    assert {"aba", "observer", "fd", "cpp_aba"} <= set(row)
    assert all(row[k] > 0 for k in ("aba", "observer", "fd", "cpp_aba"))
    real = [
        {
            "pair": "paper",
            "realism": r,
            "estimator": "observer",
            "step_us": s,
            "floor_us": 25.0,
            "vs_floor": s / 25.0,
            "vs_ideal": s / 40.0,
        }
        for r, s in (("ideal", 40.0), ("harsh", 48.0))
    ]
    drivers = [
        {
            "pair": "paper",
            "compiled_us": 40.0,
            "python_us": 44.0,
            "own_class_us": 80.0,
            "engine_own": "python",
        }
    ]
    plants = [
        {
            "pair": "paper",
            "plant": "RK4",
            "log_every": 1,
            "step_us": 40.0,
            "floor_us": 25.0,
            "ratio": 1.6,
            "realtime_factor": 25.0,
            "seconds": 40.0,
        }
    ]
    batched = [{"k": 1, "per_run_us": 150.0, "vs_single": 1.0}]
    mem = {
        "seconds": 1.0,
        "log_every": 10,
        "samples": 100,
        "log_mb": 0.1,
        "peak_rss_mb": 100.0,
        "growth_mb": 1.0,
    }
    text = report([row], [], real, drivers, plants, batched, [], mem, [])
    assert "| planar_2dof | 2 |" in text and "## Memory" in text
    assert "| paper | harsh | observer | 48.0 | 25.0 | 1.92 | 1.20 |" in text
    assert "worst realism step / ideal step: 1.20 (paper, harsh, observer)" in text
    assert "| paper | 40.0 | 44.0 (x1.10) | 80.0 (x2.00) |" in text
    assert "| paper | RK4 | 1 | 40.0 | 25.0 | 1.60 | 25.0 |" in text
    assert "| 1 | 150.0 | 1.00 |" in text


def test_calls_per_step_count_what_the_loop_calls():
    from iiobs.bench.measure import calls_per_step, floor_us
    from iiobs.scenario import paper_scenario, prepare_run, resolve

    setup = resolve(paper_scenario())
    run = prepare_run(setup, "observer", 1.0)
    calls = calls_per_step(run.tele, run.plan)  # RK4, two 0.5 ms substeps, logging every step
    assert calls["master"] == {
        "aba": 9,
        "frame_jacobian": 8,
        "gravity": 1,
        "crba": 1,
        "frame_position": 0,
        "rnea": 0,
    }
    assert calls["slave"] == calls["master"]
    assert 0 < floor_us(run.tele, run.plan) < 1e4
    dob = prepare_run(setup, "observer_dob", 1.0)
    assert calls_per_step(dob.tele, dob.plan)["master"]["crba"] == 2
    fd = prepare_run(resolve(paper_scenario().with_realism("typical")), "finite_difference", 1.0)
    counts = calls_per_step(fd.tele, fd.plan)["slave"]
    assert counts["aba"] == 8 and counts["rnea"] == 1  # the plant's (the residual reuses one)
