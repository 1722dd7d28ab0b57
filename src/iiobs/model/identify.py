"""Identification of a robot's inertial parameters, joint friction and torque offsets from a
recorded log, physically consistent, and the URDF that carries them.

The model: tau = Y(q, qdot, qddot) pi + b qdot + Fc tanh(qdot / ve) + o, with Y Pinocchio's
joint torque regressor and pi the 10 dynamic parameters of every moving body (mass, first
moment, rotational inertia about the joint frame). qdot and qddot come from a non-causal local
polynomial of the positions. Each body's pi is parametrised by the log-Cholesky factor of its
4 x 4 pseudo-inertia J = [[Sigma, h], [h^T, m]] (Rucker and Wensing, "Smooth parameterization
of rigid-body inertia", IEEE RA-L 2022), as Pinocchio implements it (``LogCholeskyParameters``,
with its analytic Jacobian): J = U U^T with U upper-triangular and its diagonal exponentials,
so every solution has m > 0 and an inertia satisfying the triangle inequality. b, Fc >= 0 are
bounds. Solved with ``scipy.optimize.least_squares``, regularised toward the URDF's pi with a
weight the user sets, fitted on the first part of the log and judged on the held-back rest.
"""

from __future__ import annotations

import math
import re
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy import optimize

from ..errors import ConfigError, LogError, ModelError
from ..logs.trajectory import Trajectory, local_polynomial_derivative
from .friction import FrictionModel
from .robot import Robot

#: Local polynomial for qdot and qddot: degree 2 over +-40 ms (shorter windows differentiate
#: the time stamps' noise twice: docs/logs.md).
HALF_WINDOW_S, DEGREE = 0.04, 2
#: Smoothing velocity (rad/s) of the identified Coulomb term.
SMOOTHING_VELOCITY = 0.02
#: Samples per second used in the fit.
FIT_RATE_HZ = 250.0
#: Length (m) that makes first moments and inertias comparable to masses in the regulariser.
LENGTH_SCALE = 0.1


def pseudo_inertia(pi: np.ndarray) -> np.ndarray:
    """The 4 x 4 pseudo-inertia of Pinocchio's dynamic parameters
    (m, mc_x, mc_y, mc_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz), I about the body origin."""
    return pin.PseudoInertia.FromDynamicParameters(np.asarray(pi, float)).toMatrix()


#: Where Pinocchio's log-Cholesky parameters (alpha, d1, d2, d3, s12, s23, s13, t1, t2, t3) sit
#: in U / exp(alpha), J = U U^T with U upper triangular: (row, column), diagonal ones as logs.
_ENTRIES = ((0, 0), (1, 1), (2, 2), (0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3))


def to_log_cholesky(pi: np.ndarray) -> np.ndarray:
    """Pinocchio's 10 log-Cholesky parameters of a physically consistent body (a degenerate
    one, e.g. a point mass, is nudged inside by 1e-9 of its mass). Pinocchio maps them back
    (:func:`from_log_cholesky`) but not forth: U comes from the Cholesky factor of J with rows
    and columns reversed."""
    J = pseudo_inertia(pi) + 1e-9 * max(pi[0], 1e-9) * np.eye(4)
    try:
        U = np.linalg.cholesky(J[::-1, ::-1])[::-1, ::-1]
    except np.linalg.LinAlgError:
        raise ModelError(
            "a body of the URDF is not physically consistent (its pseudo-inertia "
            "is not positive definite)"
        ) from None
    scale = U[3, 3]
    theta = [math.log(scale)]
    for k, (i, j) in enumerate(_ENTRIES):
        theta.append(math.log(U[i, j] / scale) if k < 3 else U[i, j] / scale)
    return np.array(theta)


def from_log_cholesky(theta: np.ndarray) -> np.ndarray:
    """The dynamic parameters of Pinocchio's log-Cholesky parameters (always consistent)."""
    return pin.LogCholeskyParameters(np.asarray(theta, float)).toDynamicParameters()


def d_from_log_cholesky(theta: np.ndarray) -> np.ndarray:
    """10 x 10 Jacobian of :func:`from_log_cholesky` (Pinocchio's, analytic)."""
    return pin.LogCholeskyParameters(np.asarray(theta, float)).calculateJacobian()


@dataclass
class Identified:
    robot: Robot
    pi: np.ndarray  # (n_bodies, 10)
    friction: FrictionModel
    offset: np.ndarray
    rms_before: np.ndarray  # per joint, held back
    rms_after: np.ndarray
    rms_fit: np.ndarray
    samples_fit: int
    samples_held_back: int
    cost_evaluations: int


def half_window(traj: Trajectory) -> int:
    """The local polynomial's half window in samples (HALF_WINDOW_S at the log's rate)."""
    return max(2, int(round(HALF_WINDOW_S * traj.rate_hz)))


def regressor_data(robot: Robot, traj: Trajectory) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Y stacked (N nv x 10 nb), qdot (N x nv), qddot (N x nv)) from the local polynomial."""
    half = half_window(traj)
    v = local_polynomial_derivative(traj.t, traj.y, half, DEGREE, order=1)
    a = local_polynomial_derivative(traj.t, traj.y, half, DEGREE, order=2)
    m, d = robot.model, robot.data
    Y = np.empty((traj.t.size * robot.nv, 10 * (m.njoints - 1)))
    for k in range(traj.t.size):
        rows = slice(k * robot.nv, (k + 1) * robot.nv)
        Y[rows] = pin.computeJointTorqueRegressor(m, d, robot.configuration(traj.y[k]), v[k], a[k])
    return Y, v, a


def identify(
    robot: Robot,
    traj: Trajectory,
    holdout: float = 0.3,
    regularization: float = 1e-2,
    max_evaluations: int = 300,
    progress: bool = False,
) -> Identified:
    """Identify ``robot``'s moving bodies, friction and torque offsets on ``traj`` (positions
    and measured torques; stale samples already removed), fitting on the first 1 - holdout of
    the samples and reporting the torque RMS per joint on the rest, before and after."""
    if not 0 < holdout < 1:
        raise ConfigError(f"--holdout must be a fraction in (0, 1), got {holdout}")
    if not (math.isfinite(regularization) and regularization >= 0):
        raise ConfigError(f"--regularization must be >= 0, got {regularization}")
    n, nv = traj.t.size, robot.nv
    half = half_window(traj)
    if n < 4 * half + 10:
        raise LogError(
            f"{traj.source}: {n} samples are too few to identify from (the "
            f"derivatives need +-{half} samples)"
        )
    if progress:
        print(f"regressors for {n} samples...", file=sys.stderr, flush=True)
    Y, v, _ = regressor_data(robot, traj)
    tau = traj.u.reshape(-1)
    # the ends of the log have one-sided derivatives: leave them out
    edge = np.zeros(n, bool)
    edge[half : n - half] = True
    split = int(round((1 - holdout) * n))
    # every stride-th sample: at 1 kHz neighbours repeat each other, and the fit is stride times
    # cheaper
    stride = max(1, int(round(traj.rate_hz / FIT_RATE_HZ)))
    fit = np.repeat(edge & (np.arange(n) < split) & (np.arange(n) % stride == 0), nv)
    held = np.repeat(edge & (np.arange(n) >= split), nv)
    nb = robot.model.njoints - 1
    pi0 = np.array([robot.model.inertias[j].toDynamicParameters() for j in range(1, nb + 1)])
    theta0 = np.concatenate([to_log_cholesky(p) for p in pi0])
    # friction columns: per joint b, Fc, o on that joint's rows only
    F = np.zeros((n * nv, 3 * nv))
    for j in range(nv):
        F[j::nv, 3 * j] = v[:, j]
        F[j::nv, 3 * j + 1] = np.tanh(v[:, j] / SMOOTHING_VELOCITY)
        F[j::nv, 3 * j + 2] = 1.0
    Yf, Ff, tf = Y[fit], F[fit], tau[fit]
    scale = np.concatenate(
        [
            np.maximum(p[0], 1e-3) * np.array([1, *[LENGTH_SCALE] * 3, *[LENGTH_SCALE**2] * 6])
            for p in pi0
        ]
    )
    w = math.sqrt(regularization * fit.sum() / nv)

    def params(x):
        return np.concatenate([from_log_cholesky(x[10 * i : 10 * i + 10]) for i in range(nb)])

    def residual(x):
        with np.errstate(over="ignore", invalid="ignore"):  # trf shrinks a step that overflows
            pi = params(x)
            data = Yf @ pi + Ff @ x[10 * nb :] - tf
        return np.concatenate([data, w * (pi - pi0.reshape(-1)) / scale])

    def jacobian(x):
        dpi = np.zeros((10 * nb, 10 * nb))
        for i in range(nb):
            dpi[10 * i : 10 * i + 10, 10 * i : 10 * i + 10] = d_from_log_cholesky(
                x[10 * i : 10 * i + 10]
            )
        top = np.hstack([Yf @ dpi, Ff])
        bottom = np.hstack([w * dpi / scale[:, None], np.zeros((10 * nb, 3 * nv))])
        return np.vstack([top, bottom])

    lower = np.concatenate([np.full(10 * nb, -np.inf), np.tile([0.0, 0.0, -np.inf], nv)])
    x0 = np.concatenate([theta0, np.zeros(3 * nv)])
    x0[10 * nb :] = np.maximum(x0[10 * nb :], lower[10 * nb :])
    if progress:
        print(
            f"least squares: {Yf.shape[0]} rows, {x0.size} parameters...",
            file=sys.stderr,
            flush=True,
        )
    sol = optimize.least_squares(
        residual,
        x0,
        jac=jacobian,
        bounds=(lower, np.inf),
        method="trf",
        x_scale="jac",
        max_nfev=max_evaluations,
        ftol=1e-6,
        xtol=1e-8,
    )
    pi = params(sol.x)
    fr = sol.x[10 * nb :].reshape(nv, 3)

    def rms(pred, mask):
        err = (pred - tau).reshape(n, nv)[mask[::nv]]
        return np.sqrt(np.mean(err**2, axis=0))

    before = Y @ pi0.reshape(-1)
    after = Y @ pi + F @ sol.x[10 * nb :]
    friction = FrictionModel.create(
        nv, viscous=fr[:, 0], coulomb=fr[:, 1], smoothing_velocity=SMOOTHING_VELOCITY
    )
    return Identified(
        robot,
        pi.reshape(nb, 10),
        friction,
        fr[:, 2],
        rms(before, held),
        rms(after, held),
        rms(after, fit),
        int(fit.sum() // nv),
        int(held.sum() // nv),
        int(sol.nfev),
    )


# ---- the URDF ---------------------------------------------------------------------------
def _inertial_xml(pi: np.ndarray, indent: str) -> str:
    if pi[0] > 0:
        inertia = pin.Inertia.FromDynamicParameters(pi)
        mass, c, rot = inertia.mass, inertia.lever, inertia.inertia
    else:  # a merged link: no mass
        mass, c, rot = 0.0, np.zeros(3), np.zeros((3, 3))
    f = lambda x: f"{x:.9g}"  # noqa: E731
    return (
        f"{indent}<inertial>\n"
        f'{indent}  <origin xyz="{f(c[0])} {f(c[1])} {f(c[2])}" rpy="0 0 0"/>\n'
        f'{indent}  <mass value="{f(mass)}"/>\n'
        f'{indent}  <inertia ixx="{f(rot[0, 0])}" ixy="{f(rot[0, 1])}" ixz="{f(rot[0, 2])}" '
        f'iyy="{f(rot[1, 1])}" iyz="{f(rot[1, 2])}" izz="{f(rot[2, 2])}"/>\n'
        f"{indent}</inertial>"
    )


def _replace_inertial(text: str, link: str, pi: np.ndarray, source: Path) -> str:
    pattern = re.compile(r'(<link\b[^>]*\bname\s*=\s*"' + re.escape(link) + r'"[^>]*?)(/?)>')
    match = pattern.search(text)
    if match is None:
        raise ModelError(f'{source}: no <link name="{link}"> to write the identified inertia to')
    start = match.end()
    line_start = text.rfind("\n", 0, match.start()) + 1
    prefix = text[line_start : match.start()]
    indent = prefix[: len(prefix) - len(prefix.lstrip())] + "  "
    if match.group(2) == "/":  # <link name="x"/>: open it
        body = "\n" + _inertial_xml(pi, indent) + "\n" + indent[:-2]
        return text[: match.start()] + match.group(1) + ">" + body + "</link>" + text[match.end() :]
    end = text.find("</link>", start)
    inner = text[start:end]
    block = re.search(r"[ \t]*<inertial\b.*?</inertial>", inner, flags=re.S)
    new = _inertial_xml(pi, indent)
    if block is None:
        inner = "\n" + new + inner
    else:
        inner = inner[: block.start()] + new + inner[block.end() :]
    return text[:start] + inner + text[end:]


def write_urdf(result: Identified, out: Path) -> list[str]:
    """The robot's URDF with only its <inertial> elements changed: each moving joint's child
    link carries its whole identified body, and the links Pinocchio merged into that body
    (fixed or locked children) are set to zero mass, so that the file loaded with the same
    locked joints gives the identified model. Returns the names of the zeroed links."""
    robot = result.robot
    source = Path(robot.urdf)
    text = source.read_text()
    model = robot.model
    children = _child_links(text, source)
    zeroed = []
    for j in range(1, model.njoints):
        joint = model.names[j]
        if joint not in children:
            raise ModelError(f"{source}: joint '{joint}' has no <child link> in the file")
        link = children[joint]
        text = _replace_inertial(text, link, result.pi[j - 1], source)
        for f in model.frames:
            if (
                f.type == pin.FrameType.BODY
                and f.parentJoint == j
                and f.name != link
                and _has_inertial(text, f.name)
            ):
                text = _replace_inertial(text, f.name, _ZERO_POINT, source)
                zeroed.append(f.name)
    out.write_text(text)
    return zeroed


#: What a merged link becomes: no mass (Pinocchio accepts it; the body above holds it all).
_ZERO_POINT = np.zeros(10)


def _has_inertial(text: str, link: str) -> bool:
    match = re.search(r'<link\b[^>]*\bname\s*=\s*"' + re.escape(link) + r'"[^>]*?(/?)>', text)
    if match is None or match.group(1) == "/":
        return False
    return "<inertial" in text[match.end() : text.find("</link>", match.end())]


def _child_links(text: str, source: Path) -> dict[str, str]:
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ModelError(f"{source}: malformed XML ({exc})") from None
    out: dict[str, str] = {}
    for joint in root.iter("joint"):
        child = joint.find("child")
        name, link = joint.get("name"), None if child is None else child.get("link")
        if name is not None and link is not None:
            out[name] = link
    return out
