"""The plant against the model: perturbed link inertias, an unmodelled payload, joint friction.

Each moving body i of the model (Pinocchio merges fixed links into their joint's body) has
spatial inertia m_i [[1, -c x], [c x, -c x c x]] + [[0, 0], [0, I_c]]: a mass part and a
rotational part, both positive semi-definite. Scaling the mass by a_i and I_c by b_i, both in
[1 - e, 1 + e], keeps every link physically consistent (positive mass, I_c still satisfying the
triangle inequality) and gives (1 - e) M(q) <= M_plant(q) <= (1 + e) M(q) for every q, since M is
a sum of J_i^T I_i J_i. The centre of mass is kept: moving it would break that bound.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..errors import ModelError
from ..model.friction import FrictionModel
from ..model.robot import Robot
from .config import FrictionSpec, PlantSpec, Realism, stream

#: Radius (m) of the solid sphere a payload is modelled as.
PAYLOAD_RADIUS = 0.03


def arm_mass(robot: Robot) -> float:
    """Total mass (kg) of the moving bodies."""
    return float(sum(robot.model.inertias[j].mass for j in range(1, robot.model.njoints)))


def perturbed_plant(robot: Robot, spec: PlantSpec, rng: np.random.Generator) -> Robot:
    """A copy of ``robot`` with the inertial errors and payload of ``spec`` (drawn from
    ``rng``): the plant to simulate while estimators and controllers keep ``robot``."""
    model = pin.Model(robot.model)
    e = spec.inertia_error
    for j in range(1, model.njoints):
        a, b = rng.uniform(1 - e, 1 + e, 2)
        inertia = model.inertias[j]
        model.inertias[j] = pin.Inertia(
            a * inertia.mass, inertia.lever.copy(), b * inertia.inertia.copy()
        )
    mass = spec.payload_mass or spec.payload_fraction * arm_mass(robot)
    if mass > 0:
        frame = spec.payload_frame or robot.frame
        fid = robot.frame_id(frame)
        f = model.frames[fid]
        payload = pin.Inertia(
            mass, np.array(spec.payload_com), 0.4 * mass * PAYLOAD_RADIUS**2 * np.eye(3)
        )
        model.inertias[f.parentJoint] += f.placement.act(payload)
    plant = Robot(
        model,
        f"{robot.name} (plant)",
        robot.urdf,
        robot.configuration(robot.q_reference),
        frame=robot.frame,
    )
    if not np.all(np.linalg.eigvalsh(plant.mass_matrix(robot.q_reference)) > 0):
        raise ModelError(f"{robot.name}: the perturbed plant's M(q) is not positive definite")
    return plant


def resolve_friction(spec: FrictionSpec, robot: Robot, who: str) -> FrictionModel | None:
    """The :class:`FrictionModel` of ``spec`` for ``robot`` (None when it is zero)."""
    if spec.is_zero:
        return None
    model = FrictionModel.create(
        robot.nv,
        spec.viscous,
        spec.coulomb,
        spec.stiction,
        spec.stribeck_velocity,
        spec.smoothing_velocity,
        who=who,
    )
    if spec.scale == "inertia":
        model = model.scaled(np.diag(robot.mass_matrix(robot.q_reference)))
    return model


def realize(realism: Realism, robot: Robot, role: str) -> tuple[Robot, FrictionModel | None]:
    """The plant simulated in place of ``robot`` (``role``: master or slave, which picks its
    random stream) and its friction."""
    plant = perturbed_plant(robot, realism.plant, stream(realism.seed, f"plant_{role}"))
    return plant, resolve_friction(realism.friction, robot, f"[realism.friction] {role}")
