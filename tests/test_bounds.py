"""Bounds lam1, lam2, c computed from the model, against closed forms and random checks."""

from __future__ import annotations

import json

import numpy as np
import pytest

import iiobs
from conftest import estimated_bounds, random_state, robot
from iiobs.cli import main
from iiobs.model.coriolis import tensor_norm


def brute_force_planar():
    """Closed-form bounds of the paper's arm, by dense grids over q2 and unit x, y."""
    q2 = np.linspace(-np.pi, np.pi, 20001)
    c2 = np.cos(q2)
    a, b, d = 11.5 + 6 * c2, 1.5 + 3 * c2, 1.5  # M = [[a, b], [b, d]]
    mean, rad = (a + d) / 2, np.sqrt(((a - d) / 2) ** 2 + b**2)
    # C(q, x) = h [[x2, x1 + x2], [-x1, 0]] with |h| <= m2 l1 l2 = 3: scan unit x, y.
    t = np.linspace(0, 2 * np.pi, 1441)
    x1, x2 = np.cos(t)[:, None], np.sin(t)[:, None]
    y1, y2 = np.cos(t)[None, :], np.sin(t)[None, :]
    norm = np.hypot(x2 * y1 + (x1 + x2) * y2, x1 * y1)
    return (mean - rad).min(), (mean + rad).max(), 3 * norm.max()


def test_paper_arm_bounds_match_the_closed_form_and_the_paper(planar):
    b = iiobs.estimate_bounds(planar, margin=0.0)
    lam1, lam2, c = brute_force_planar()
    assert b.lam1 == pytest.approx(lam1, rel=1e-6)
    assert b.lam2 == pytest.approx(lam2, rel=1e-6)
    assert b.c == pytest.approx(c, rel=1e-5)
    # the paper's stated values (Section V), 0.3212, 18.68, 4.933 before rounding
    assert b.lam1 == pytest.approx(0.3212, rel=0.01)
    assert b.lam2 == pytest.approx(18.68, rel=0.01)
    assert b.c == pytest.approx(4.933, rel=0.01)
    assert abs(abs(b.search.q_c[1]) - np.pi / 2) < 1e-3  # |sin q2| = 1 maximises Coriolis
    assert b.search.c_unfolding_max >= b.c


def test_margin_scales_the_raw_extremes(planar):
    raw = iiobs.estimate_bounds(planar, margin=0.0)
    safe = iiobs.estimate_bounds(planar, margin=0.1)
    assert safe.lam1 == pytest.approx(0.9 * raw.lam1)
    assert safe.lam2 == pytest.approx(1.1 * raw.lam2)
    assert safe.c == pytest.approx(1.1 * raw.c)
    assert safe.search.lam1_raw == pytest.approx(raw.lam1)


@pytest.mark.parametrize("name", ["ur5", "panda", "kinova"])
def test_estimated_bounds_hold_at_random_states(name, rng):
    r, b = robot(name), estimated_bounds(name)
    for _ in range(300):
        q, x = random_state(r, rng)
        y = rng.standard_normal(r.nv)
        eig = np.linalg.eigvalsh(r.mass_matrix(q))
        assert b.lam1 <= eig[0] and eig[-1] <= b.lam2
        assert np.linalg.norm(r.coriolis_matrix(q, x) @ y) <= b.c * np.linalg.norm(
            x
        ) * np.linalg.norm(y)


def test_tensor_norm_brackets_the_truth(rng):
    T = rng.standard_normal((20, 3, 3, 3))
    lower, x, upper = tensor_norm(T)
    for s in range(20):
        # dense random search can only find values below the true norm
        xs = rng.standard_normal((20000, 3))
        ys = rng.standard_normal((20000, 3))
        xs /= np.linalg.norm(xs, axis=1, keepdims=True)
        ys /= np.linalg.norm(ys, axis=1, keepdims=True)
        sampled = np.linalg.norm(np.einsum("ijk,nj,nk->ni", T[s], ys, xs), axis=1).max()
        assert sampled <= lower[s] * (1 + 1e-9) <= upper[s] * (1 + 1e-9)
        assert np.linalg.norm(x[s]) == pytest.approx(1.0)


def test_bounds_by_hand_and_validation():
    b = iiobs.Bounds(lam1=0.3, lam2=20.0, c=5.0)
    assert b.search is None and b.as_dict() == {"lam1": 0.3, "lam2": 20.0, "c": 5.0}
    for kwargs, match in [
        (dict(lam1=0.0, lam2=20.0, c=5.0), "lam1 must be a positive"),
        (dict(lam1=0.3, lam2=float("nan"), c=5.0), "lam2 must be a positive"),
        (dict(lam1=0.3, lam2=20.0, c=-1.0), "c must be a positive"),
        (dict(lam1=30.0, lam2=20.0, c=5.0), "lam1 = 30.0 exceeds lam2"),
    ]:
        with pytest.raises(iiobs.IiobsError, match=match):
            iiobs.Bounds(**kwargs)
    with pytest.raises(iiobs.IiobsError, match="margin must be a fraction"):
        iiobs.estimate_bounds(robot("planar_2dof"), margin=1.5)


def test_cli_bounds_json(capsys):
    assert main(["bounds", "planar_2dof", "--margin", "0", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["nv"] == 2 and out["lam1"] == pytest.approx(0.3212, rel=0.01)
    assert {"lam2", "c", "samples", "evaluations", "seconds", "q_c"} <= set(out)


def test_cli_bounds_human_and_errors(capsys):
    assert main(["bounds", "planar_2dof"]) == 0
    assert "lam1 = " in capsys.readouterr().out
    assert main(["bounds", "no_such_robot"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown robot 'no_such_robot'" in err[0]
    with pytest.raises(SystemExit) as info:
        main(["bounds", "ur5", "--margin", "x"])
    assert info.value.code == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
