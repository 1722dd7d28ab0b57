"""Generated chains and the benchmark plumbing (timings themselves are not asserted)."""

from __future__ import annotations

import numpy as np
import pytest

import iiobs
from iiobs.bench import report, step_costs
from iiobs.chains import serial_chain_urdf, write_chain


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
        assert (iiobs.robot.BUNDLED_ROBOTS_DIR / f"chain_{n}.urdf").read_text() == serial_chain_urdf(n)


def test_chain_length_is_validated():
    with pytest.raises(iiobs.IiobsError, match="chain length"):
        serial_chain_urdf(0)


def test_bench_measures_and_reports():
    row = step_costs("planar_2dof", [], number=50, repeat=1, teleop_seconds=0.05)
    assert {"aba", "observer", "fd", "teleop", "teleop_default_plant", "teleop_euler"} <= set(row)
    assert all(row[k] > 0 for k in ("aba", "observer", "fd", "teleop"))
    row["cpp_aba"] = None
    text = report([row], [], [], {"seconds": 1.0, "log_every": 10, "samples": 100,
                                  "log_mb": 0.1, "peak_rss_mb": 100.0,
                                  "growth_mb": 1.0}, "C++ n/a",
                  [{"scenario": "paper", "log_every": 1, "realism": "typical", "step_us": 30.0,
                    "ratio": 1.3}])
    assert "| planar_2dof | 2 | n/a |" in text and "## Memory" in text
    assert "| paper | 1 | typical | 30.0 | 1.30 |" in text
